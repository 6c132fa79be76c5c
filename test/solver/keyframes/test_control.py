"""Keyframe control: the three methods against their equations, the paper's
claim on the default keyframe scene, and a schedule changed mid-run."""
import re

import numpy as np
import pytest
from simhelpers import FLOOR, reached, run_steps, scene

from solver.keyframes import control as ctl
from solver.keyframes.keyframe import Keyframe, KeyframeError
from solver.scene import load_scene
from solver.simulation import Simulation

STAR, TORUS = 'config/meshes/star.stl', 'config/meshes/torus.stl'
BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.06], 'radius': 0.04}]
SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {'lag_time': 0.1, 'response_time': 0.0189824}, 'boundary': FLOOR}


def slime(method='reference', effects=SLIME, **control):
    return Simulation(scene(BALL, effects, alpha=0.2 if 'sph' in effects else None,
                            control={'method': method, **control}))


def star(step, **kw):
    return Keyframe('star', STAR, step=step, position=kw.pop('position', (0.0, 0.0, 0.03)), fit_volume=True, **kw)


def numpy_direct(x, v, dv, targets, speed, dt, beta):
    d = targets - x
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    with np.errstate(divide='ignore', invalid='ignore'):
        scale = np.where(dist > 1e-12, np.minimum(speed / dist, 1.0 / dt), 0.0)
    return beta * (v + dv) + (1 - beta) * scale * d - v


@pytest.mark.parametrize('beta', [0.0, 0.3, 1.0])
def test_direct_and_blend_kernel_match_equations_2_and_3(rng, beta):
    x = rng.normal(size=(500, 3)).astype(np.float32)
    targets = x + rng.normal(scale=0.01, size=x.shape).astype(np.float32)
    targets[:5] = x[:5]  # at the target already: no division by zero
    v = rng.normal(size=x.shape).astype(np.float32)
    dv = rng.normal(size=x.shape).astype(np.float32)
    want = numpy_direct(x, v, dv, targets, 0.5, 0.002, beta)
    ctl._steer_direct(x, v, dv, targets, 0.5, 0.002, beta)
    assert np.allclose(dv, want, atol=1e-4)
    assert np.isfinite(dv).all()


def test_pose_error_and_change_agreement_match_numpy(rng):
    x = rng.normal(size=(300, 3))
    v = rng.normal(size=(300, 3))
    dv = rng.normal(size=(300, 3))
    m = rng.uniform(0.5, 2.0, size=300)
    turn = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    targets = (x - x.mean(0)) @ turn.T + [1, 2, 3]
    out, q, rot = np.zeros((12, 3)), np.array([1.0, 0, 0, 0]), np.empty((3, 3))
    ctl._pose_error(x, v, dv, m, targets, q, rot, out)
    c = (m[:, None] * x).sum(0) / m.sum()
    u = (m[:, None] * (v + dv)).sum(0) / m.sum()
    r = x - c
    assert np.allclose(out[0], c) and np.allclose(out[1], (m[:, None] * targets).sum(0) / m.sum())
    assert np.allclose(out[2], u)
    assert np.allclose(out[3], (m[:, None] * np.cross(r, v + dv - u)).sum(0))
    inertia = (m * (r ** 2).sum(1)).sum() * np.eye(3) - (m[:, None] * r).T @ r
    assert np.allclose(out[7:10], inertia)
    assert np.allclose(out[10], (m[:, None] * dv).sum(0) / m.sum())
    assert out[11, 0] == pytest.approx(np.linalg.norm(r, axis=1).max())  # the body's radius
    assert np.allclose(rot, turn, atol=1e-6)
    sums = np.zeros(3)
    ctl._change_agreement(m, dv, v, sums)
    assert np.allclose(sums, [(m[:, None] * v * dv).sum(), (m[:, None] * v ** 2).sum(), (m[:, None] * dv ** 2).sum()])


@pytest.mark.parametrize('height, warned', [(0.0, True), (0.3, False)])
def test_a_keyframe_posed_partly_behind_a_wall_is_lifted_to_rest_inside_with_a_warning(height, warned):
    """Centred on the floor, half the star is below it: steered there, that half was pressed into the floor
    and piled up, so the segment lifts the keyframe onto the floor and says by how much."""
    sim = slime()
    sim.add_keyframe(star(50, position=(0.0, 0.0, height)))
    events = sim.step().events
    walls = [e for e in events if e.kind == 'warning' and 'behind a wall' in e.reason]
    (started,) = [e for e in events if e.kind == 'keyframe_started']
    assert bool(walls) == warned, [e.reason for e in events]
    floor = sim.control.targets[:, 2].min()
    if warned:
        share = int(re.search(r'(\d+)% of its particles', walls[0].reason).group(1))
        assert 20 < share < 80  # about half of it
        lift = float(re.search(r'moved by \(0, 0, ([-\d.e]+)\) m', walls[0].reason).group(1))
        assert floor == pytest.approx(0.0, abs=1e-9)  # its lowest particle on the floor: the star's half height
        assert started.position[2] == pytest.approx(height + lift, rel=1e-3) and lift > 0.005
    else:
        assert floor > 0.1 and started.position == pytest.approx((0.0, 0.0, height))


def test_a_keyframe_larger_than_the_walls_stays_where_it_is_posed_with_a_warning():
    sim = Simulation(scene(BALL, {**SLIME, 'boundary': {'box': {'min': [-0.02, -0.5, 0.0], 'max': [0.02, 0.5, 1.0]}}},
                           alpha=0.2))
    sim.add_keyframe(star(50, position=(0.0, 0.0, 0.3)))  # the star is wider than the box's 4 cm
    events = sim.step().events
    (warning,) = [e for e in events if e.kind == 'warning' and 'behind a wall' in e.reason]
    assert 'does not fit between the walls' in warning.reason
    (started,) = [e for e in events if e.kind == 'keyframe_started']
    assert started.position == pytest.approx((0.0, 0.0, 0.3))


def test_direct_never_overshoots_reaches_the_target_and_stays():
    sim = slime('direct', effects={'shape_matching': {}}, speed=0.2)  # free space, no gravity
    sim.add_keyframe(star(300, position=(0.05, 0.0, 0.06)))  # 0.6 s: 12 cm at 0.2 m/s, enough
    (started,) = sim.step().events
    assert started.kind == 'keyframe_started' and started.target_time == pytest.approx(0.6)
    assert np.array_equal(started.targets[sim.state.ids], sim.control.targets)  # in step-0 order
    assert started.position == pytest.approx((0.05, 0.0, 0.06))
    last = np.linalg.norm(sim.state.x - sim.control.targets, axis=1)
    assert last.max() < 0.11
    events = []
    for _ in range(349):
        events += sim.step().events
        now = np.linalg.norm(sim.state.x - sim.control.targets, axis=1)
        assert (now <= last + 1e-6).all()  # every particle only ever gets closer
        last = now
    assert reached(events)[0]['rms'] < 1e-6
    assert sim.frame().metrics['rms'] < 1e-6 and np.abs(sim.state.v).max() < 1e-6  # held there, at rest


def keyframe_scene_rms(scene, method, **control):
    from dataclasses import replace

    from solver.schema import Params
    base = load_scene(f'config/scenes/{scene}.yaml')
    sim = Simulation(replace(base, control=Params(base.control, method=method, **control)))
    frame, events = run_steps(sim, round(sim.scene.keyframes[0].time / sim.dt))
    return reached(events)[0], frame.metrics['character_kept']


@pytest.mark.slow
@pytest.mark.parametrize('scene, kept', [('default', 0.8), ('default_explicit', 0.9)])
def test_reference_follows_the_default_keyframe_better_than_blend_at_beta_0_7(scene, kept):
    reference, share_ref = keyframe_scene_rms(scene, 'reference')
    blend, share_blend = keyframe_scene_rms(scene, 'blend', beta=0.7)
    # measured at 1/60 s steps: see the README's paper-experiment table. Character kept at the keyframe: 0.97 on
    # explicit, 0.87 on sweeps (at two substeps each of the control's changes is a larger share of a substep's)
    assert reference['rms_spacings'] < 2.0 and reference['chamfer_spacings'] < 1.0
    assert reference['rms_spacings'] < blend['rms_spacings']
    assert share_ref > kept > 0.5 > share_blend


def test_reference_reaches_the_keyframe_pose_and_shape():
    sim = slime('reference')
    sim.add_keyframe(star(240, position=(0.05, -0.03, 0.03)))
    _, events = run_steps(sim, 240)
    hit = reached(events)[0]
    centroid = (sim.model.mass[:, None] * sim.state.x).sum(0) / sim.model.mass.sum()
    assert np.linalg.norm(centroid - [0.05, -0.03, 0.03]) < sim.model.spacing
    assert hit['step'] == 240 and hit['rms_spacings'] < 1.0


def test_add_replace_and_remove_keyframes_mid_run():
    sim = slime('reference')
    for _ in range(20):
        sim.step()
    sim.add_keyframe(star(200))
    for _ in range(20):
        sim.step()
    assert sim.frame().metrics['keyframe'] == 'star'
    star_targets = sim.control.targets.copy()
    sim.add_keyframe(Keyframe('star', TORUS, step=220, position=(0.0, 0.0, 0.03), fit_volume=True))  # replace
    sim.step()
    assert not np.allclose(sim.control.targets, star_targets)  # now heading for the torus
    assert len(sim.control.schedule) == 1
    sim.remove_keyframe('star')
    sim.step()
    assert sim.control.current is None and sim.effects['shape_matching']._steer == {}
    assert sim.step().is_finite()


def test_bad_keyframes_mid_run_are_refused_and_the_simulation_goes_on():
    sim = slime('reference')
    sim.add_keyframe(star(300))
    for _ in range(50):
        sim.step()
    for bad in (star(50), star(40), Keyframe('x', 'nope.stl', step=400), Keyframe('x', 'README.md', step=400),
                star(400, position=(np.nan, 0.0, 0.0)), star(400, scale=0.0)):
        with pytest.raises(KeyframeError):
            sim.add_keyframe(bad)
    assert [e.keyframe.id for e in sim.control.schedule.ordered()] == ['star']
    assert sim.step().is_finite() and sim.frame().metrics['keyframe'] == 'star'


def test_reference_needs_shape_matching():
    sim = Simulation(scene(BALL, {'gravity': {}, 'sph': {}, 'boundary': FLOOR}))
    with pytest.raises(KeyframeError, match='no effect with a steerable reference'):
        sim.add_keyframe(star(100))
    sim.add_keyframe(star(100, method='direct'))  # direct works without it


def test_keyframes_reached_are_no_longer_ahead_so_a_stream_of_them_never_fills_the_schedule():
    sim = slime('reference')
    for k in range(1, 4):
        sim.add_keyframe(Keyframe(f'k{k}', STAR, step=60 * k, position=(0.0, 0.0, 0.03), fit_volume=True))
    assert sim.keyframes_ahead() == {'k1', 'k2', 'k3'}
    run_steps(sim, 61)
    assert sim.keyframes_ahead() == {'k2', 'k3'} and sim.keyframe_ids() == {'k1', 'k2', 'k3'}
    particles = {e.keyframe.id: e.points for e in sim.control.schedule.ordered()}
    assert particles['k1'] is None and particles['k2'].shape == (sim.model.count, 3)  # the reached one's freed
    run_steps(sim, 120)
    assert sim.keyframes_ahead() == set()  # k3 is held, and reached
    sim.add_keyframe(Keyframe('k4', STAR, step=240, position=(0.0, 0.0, 0.03), fit_volume=True))
    assert sim.keyframes_ahead() == {'k4'}


def test_release_after_the_last_keyframe_hands_the_body_back():
    sim = slime('reference', after_last='release')
    sim.add_keyframe(star(60))
    for _ in range(61):
        sim.step()
    assert sim.control.current is None and sim.effects['shape_matching']._steer == {}
    held = slime('reference', after_last='hold')
    held.add_keyframe(star(60))
    for _ in range(61):
        held.step()
    assert held.effects['shape_matching']._steer[None][1] == 1.0  # the reference stays the keyframe shape


def test_character_kept_is_high_for_reference_only():
    kept = {}
    for method, arrival in (('direct', 'on_time'), ('blend', 'on_time'), ('reference', 'paper'),
                            ('reference', 'on_time')):
        sim = slime(method, beta=0.5, arrival=arrival)
        sim.add_keyframe(star(150))
        frame, _ = run_steps(sim, 150)
        kept[method, arrival] = frame.metrics['character_kept']
    # the realized velocity changes follow equation 1 under reference, not under the others (measured: direct
    # 0.08, blend 0.03, reference 0.95 with equation 4 alone, 0.94 arriving on time, whose 0.2 s window here
    # spans two thirds of the 0.3 s segment; due at 0.2 s, the window all of it, the on-time pose steering keeps
    # its lag a quarter of the time left from the start and arrives at 0.08 spacings, overriding the physics:
    # 0.08 kept, where it arrived 0.33 off keeping 0.78 before issue 42)
    assert kept['reference', 'paper'] > 0.9 and kept['reference', 'on_time'] > 0.7
    assert max(kept['direct', 'on_time'], kept['blend', 'on_time']) < 0.3


def test_a_keyframe_halfway_between_two_steps_is_reached_at_the_earlier_one():
    sim = Simulation(scene(BALL, {'gravity': {}, 'shape_matching': {}, 'boundary': FLOOR}, dt=0.008,
                           control={'method': 'direct'}))
    sim.add_keyframe(Keyframe('half', STAR, time=0.02, position=(0.0, 0.0, 0.03), fit_volume=True))  # step 2.5
    _, events = run_steps(sim, 4)
    assert [(e['keyframe'], e['step']) for e in reached(events)] == [('half', 2)]


def test_the_started_keyframe_says_where_the_mesh_file_itself_lies(tmp_path):
    """A viewer draws the file as stored, turned, scaled by mesh_scale and moved to mesh_position: the keyframe
    particles must lie inside that, for a file whose origin is far from its middle and a fit_volume scale."""
    import trimesh
    mesh = trimesh.load('config/meshes/letter_e.stl')
    mesh.apply_translation([0.3, -0.2, 0.1] - mesh.bounds[0])  # origin well outside the letter
    path = tmp_path / 'far.stl'
    mesh.export(path)
    turn = (np.cos(0.6), 0.3 * np.sin(0.6), 0.0, np.sqrt(0.91) * np.sin(0.6))
    sim = slime('reference')
    sim.add_keyframe(Keyframe('e', str(path), step=50, position=(0.02, -0.01, 0.05), orientation=turn, fit_volume=True))
    (started,) = [e for e in sim.step().events if e.kind == 'keyframe_started']
    shown = trimesh.load(path)
    shown.apply_scale(started.mesh_scale)
    w, x, y, z = turn
    pose = trimesh.transformations.quaternion_matrix([w, x, y, z])
    pose[:3, 3] = started.mesh_position
    shown.apply_transform(pose)
    assert shown.volume == pytest.approx(sim.model.count * sim.model.spacing ** 3, rel=0.05)  # fit_volume's scale
    assert shown.contains(started.targets).mean() > 0.97
    assert np.linalg.norm(shown.center_mass - started.targets.mean(axis=0)) < sim.model.spacing  # a fill of 257


def test_a_started_keyframe_that_stops_being_steered_is_released_once():
    for release in ('remove', 'clear', 'after_last'):
        sim = slime('reference', after_last='release' if release == 'after_last' else 'hold')
        sim.add_keyframe(star(30))
        _, events = run_steps(sim, 10)
        if release == 'remove':
            sim.remove_keyframe('star')
        elif release == 'clear':
            sim.clear_keyframes()
        _, events = run_steps(sim, 30)
        gone = [e for e in events if e.kind == 'keyframe_released']
        assert [e.id for e in gone] == ['star'], release
        assert release.split('_')[0] in gone[0].reason
    sim = slime('reference', after_last='hold')
    sim.add_keyframe(star(30))
    _, events = run_steps(sim, 40)
    assert not [e for e in events if e.kind == 'keyframe_released']  # held: still steered


@pytest.mark.parametrize('lifted', [True, False])
def test_a_capsule_posed_through_the_floor_piles_up_only_when_left_there(monkeypatch, lifted):
    """Steered to a pose half below the floor, the particles meant for that half are pressed into the floor
    (twice their neighbours at rest at this size, 6-12 times at 10k, widening the neighbour tables); lifted
    onto the floor, the body keeps about its neighbours at rest."""
    if not lifted:
        monkeypatch.setattr(ctl, 'shift_inside', lambda points, walls: np.zeros(3))
    sim = slime()
    sim.add_keyframe(Keyframe('capsule', 'config/meshes/capsule.stl', step=100, position=(0.0, 0.0, 0.0),
                              fit_volume=True))
    rest = sim.substep.grid.build(sim.state.x).counts.max()
    most = [sim.step() and sim.substep.grid.counts.max() for _ in range(150)]
    held = np.median(most[100:]) / rest  # at the keyframe and after it
    assert (held < 1.25) if lifted else (held > 1.6), (held, rest)
