"""Arrival on time (control.arrival: on_time): the shape steering against numpy, its momentum balance,
its gains, and the arrival and the hold it buys on a body that falls onto a floor."""
import numpy as np
import pytest
from simhelpers import FLOOR, reached, run_steps, scene

from solver.keyframes import arrival as arr
from solver.keyframes import control as ctl
from solver.keyframes.keyframe import Keyframe
from solver.rotation import rotation_matrix
from solver.scene import scene_from_dict
from solver.schema import Params
from solver.simulation import Simulation

STAR = 'config/meshes/star.stl'
BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.1], 'radius': 0.04}]
SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {'lag_time': 0.1, 'response_time': 0.0189824},
         'boundary': FLOOR}


def numpy_steer_shape(x, v, dv, targets, c, ct, rot, u, omega, k_pos, k_vel, k_near=0.0, near=0.0):
    goal = c + (targets - ct) @ rot  # rot^T (t - ct), row by row
    rigid = u + np.cross(omega, x - c)
    k = k_pos
    if near > 0.0:
        k = (k_near + (k_pos - k_near) * np.minimum(1.0, np.linalg.norm(goal - x, axis=1) / near))[:, None]
    return dv + k * (goal - x) - k_vel * (v + dv - rigid)


@pytest.mark.parametrize('k_near, near', [(0.0, 0.0), (0.2, 1.5)])
def test_steer_shape_matches_numpy(rng, k_near, near):
    x, v, dv, targets = (rng.normal(size=(400, 3)) for _ in range(4))
    c, ct, u, omega = (rng.normal(size=3) for _ in range(4))
    q = rng.normal(size=4)
    rot = rotation_matrix(q / np.linalg.norm(q))
    want = numpy_steer_shape(x, v, dv.copy(), targets, c, ct, rot, u, omega, 0.7, 0.3, k_near, near)
    arr.steer_shape(x, v, dv, targets, c, ct, rot, u, omega, 0.7, 0.3, k_near, near)
    assert np.allclose(dv, want, atol=1e-12)
    if near:  # some particles nearer than `near`, some farther: both gains are tried
        distance = np.linalg.norm(c + (targets - ct) @ rot - x, axis=1)
        assert (distance < near).any() and (distance > near).any()


def fitted_body(rng, n=500):
    """A body, its velocities and a change, targets turned and moved from it, and the pose _pose_error finds."""
    m = rng.uniform(0.5, 2.0, size=n)
    x = rng.normal(size=(n, 3)) * [0.1, 0.05, 0.02]
    v = rng.normal(size=(n, 3))
    dv0 = rng.normal(scale=0.1, size=(n, 3))
    turn = np.array([0.9, 0.1, 0.3, -0.2])
    targets = (x + rng.normal(scale=0.02, size=x.shape)) @ rotation_matrix(turn / np.linalg.norm(turn)).T + [1, 0, 0]
    pose, q, rot = np.zeros((12, 3)), np.array([1.0, 0, 0, 0]), np.empty((3, 3))
    for _ in range(4):  # warm-started, as every substep is: a turn this large converges over a few calls
        ctl._pose_error(x, v, dv0, m, targets, q, rot, pose)
    return m, x, v, dv0, targets, pose, rot, np.linalg.solve(pose[7:10], pose[3])


def momentum_of(m, x, centre, change):
    """(|sum m change|, |sum m r x change|) over the scales the change has: ~0 when it neither pushes nor turns."""
    scale = (m[:, None] * np.abs(change)).sum()
    r = x - centre
    return (np.linalg.norm((m[:, None] * change).sum(0)) / scale,
            np.linalg.norm((m[:, None] * np.cross(r, change)).sum(0)) / (scale * np.abs(r).max()))


def test_steer_shape_on_the_bodys_own_fit_changes_no_momentum(rng):
    """With the centroid, rotation and rigid velocity _pose_error finds, the pull sums to zero in linear and
    angular momentum: it deforms the body and leaves its flight to the pose steering."""
    m, x, v, dv0, targets, pose, rot, omega = fitted_body(rng)
    dv = dv0.copy()
    arr.steer_shape(x, v, dv, targets, pose[0], pose[1], rot, pose[2], omega, 40.0, 0.6, 0.0, 0.0)
    assert np.abs(dv - dv0).max() > 0.1  # it does steer
    linear, angular = momentum_of(m, x, pose[0], dv - dv0)
    assert linear < 1e-9 and angular < 1e-6


def test_gated_gains_push_the_body_and_push_back_takes_exactly_that_off(rng):
    """A gain that depends on each particle's distance (liveliness's `near`) no longer sums to zero; net_change
    against numpy, and the rigid velocity push_back gives (added as the control adds it) leaves none."""
    m, x, v, dv0, targets, pose, rot, omega = fitted_body(rng)
    dv = dv0.copy()
    arr.steer_shape(x, v, dv, targets, pose[0], pose[1], rot, pose[2], omega, 40.0, 0.6, 10.0, 0.02)
    assert min(momentum_of(m, x, pose[0], dv - dv0)) > 1e-4  # it pushes and turns
    push = np.zeros((2, 3))
    arr.net_change(m, x, pose[0], dv0, dv, push)
    change = m[:, None] * (dv - dv0)
    assert np.allclose(push, [change.sum(0), np.cross(x - pose[0], dv - dv0).T @ m], atol=1e-12)
    du, dw = arr.push_back(m, x, pose[0], pose[7:10], dv0, dv, push)
    ctl._add_rigid_velocity(x, pose[0], du, dw, dv)
    linear, angular = momentum_of(m, x, pose[0], dv - dv0)
    assert linear < 1e-9 and angular < 1e-6


@pytest.mark.parametrize('remaining, want', [(0.5, 0.0), (0.2, 0.0), (0.1, 0.25), (0.05, 0.5625), (0.0, 1.0),
                                             (-1.0, 1.0)])
def test_the_ramp_rises_as_the_square_of_the_time_in_the_window(remaining, want):
    a = arr.Arrival(Params(sim_params(), arrival_window=0.2), 0.01)
    assert a.ramp(remaining) == pytest.approx(want)


def test_approach_gains_aim_at_rest_and_the_hold_spring_is_bounded_by_the_substep():
    a = arr.Arrival(Params(sim_params(), arrival_window=0.2, shape_time=0.01, hold_period=0.28,
                           hold_damping=0.02), 0.01)
    h = 0.002
    k_pos, k_vel, k_near, near = a.shape_gains(h, 0.05, 0.05, a.ramp(0.05), 0.0)
    pull = (1 - np.exp(-h / 0.01)) * 0.5625
    assert k_vel == pytest.approx(pull) and k_pos == pytest.approx(pull * 2 / 0.05)
    assert near == 0.0  # liveliness 0: every particle arrives at rest
    omega = 2 * np.pi / 0.28
    k_pos, k_vel, _, near = a.shape_gains(h, 0.0, 0.02, 1.0, 0.0)  # held
    assert k_pos == pytest.approx(h * omega ** 2) and k_vel == pytest.approx(1 - np.exp(-h * 2 * 0.02 * omega))
    assert near == 0.0
    k_pos, *_ = a.shape_gains(0.5, -1.0, 1.0, 1.0, 0.0)  # a substep too long for the spring: it is softened to h omega = 1
    assert k_pos == pytest.approx(1 / 0.5)


def test_the_gains_aim_the_farthest_particle_at_twice_the_speed_bound_at_most():
    """Twice: the bound then holds it at its speed until it is near enough to slow down evenly to rest (a
    keyframe near the bounds on time); a particle half as far at the bound itself; with time enough, as the time
    asks."""
    a = arr.Arrival(Params(sim_params(), arrival_window=0.2, shape_time=0.01, hold_period=0.28,
                           hold_damping=0.02), 0.01)
    h, reach, speed = 0.002, 0.3, 3.0  # 0.3 m to go at 3 m/s: 0.1 s at the least, 0.2 s arriving at rest
    k_pos, k_vel, _, _ = a.shape_gains(h, 0.05, 0.05, 1.0, reach / speed)
    assert k_pos / k_vel * reach == pytest.approx(2.0 * speed)  # the aimed velocity of the farthest particle
    assert k_pos / k_vel * 0.5 * reach == pytest.approx(speed)  # a particle half as far
    k_pos, k_vel, _, _ = a.shape_gains(h, 0.5, 0.5, 1.0, reach / speed)  # time enough: 2 e / aim
    assert k_pos / k_vel == pytest.approx(2.0 / 0.5)
    k_pos, *_ = a.shape_gains(h, 0.0, 0.02, 1.0, reach / speed)  # held from 0.3 m away: omega reach = speed
    assert np.sqrt(k_pos / h) * reach == pytest.approx(speed)


def sim_params():
    return scene(BALL, SLIME, alpha=0.2, control={'method': 'reference'}).control


def ball(arrival):
    """The default scene's material and steps, a small ball: the star at 0.5 s, output step 30."""
    sim = Simulation(scene_from_dict({'spacing': 0.01, 'alpha': 0.2, 'bodies': BALL, 'effects': SLIME,
                                      'time': {'dt': 1 / 60, 'adaptive': {'max_substeps': 64}},
                                      'control': {'method': 'reference', 'arrival': arrival}}, source='<test>'))
    sim.add_keyframe(Keyframe('star', STAR, time=0.5, position=(0.0, 0.0, 0.02), fit_volume=True))
    return sim


def test_on_time_reaches_the_keyframe_at_its_step_where_equation_4_trails_it():
    rms = {}
    for arrival in ('on_time', 'paper'):
        sim = ball(arrival)
        _, events = run_steps(sim, 30)
        hit = reached(events)[0]
        assert hit['step'] == 30
        rms[arrival] = hit['rms_spacings']
    assert rms['on_time'] < 0.25 < rms['paper']
    assert rms['on_time'] < 0.5 * rms['paper']


def test_hold_keeps_the_shape_and_the_pose_for_a_second_under_gravity():
    sim = ball('on_time')
    run_steps(sim, 30)
    worst, low = 0.0, 0.0
    for _ in range(60):  # 1 s
        frame = sim.step()
        worst = max(worst, frame.metrics['rms_spacings'])
        centroid = (sim.model.mass[:, None] * sim.state.x).sum(0) / sim.model.mass.sum()
        low = min(low, (centroid[2] - sim.control.targets[:, 2].mean()) / sim.model.spacing)
    assert worst < 0.25 and low > -0.1  # no sag: gravity's pull on the centroid is taken off
    paper = ball('paper')
    run_steps(paper, 30)
    sag = []
    for _ in range(60):
        paper.step()
        centroid = (paper.model.mass[:, None] * paper.state.x).sum(0) / paper.model.mass.sum()
        sag.append((centroid[2] - paper.control.targets[:, 2].mean()) / paper.model.spacing)
    assert np.mean(sag[-20:]) < -0.2  # equation 4's hold sags: the pose steering is a spring against gravity
