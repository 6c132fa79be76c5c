"""Whole-simulation claims, each measured: free fall, only named effects run,
fluid spreads while elastic keeps its shape, fast pulls tear, contact merges,
and reordering particles changes nothing but memory layout."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from simhelpers import FLOOR, scene, simulate

from solver.metrics import aspect_ratio, connected_components
from solver import blend
from solver.effects import classes
from solver.simulation import Simulation

BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.1], 'radius': 0.05}]
BOTH = pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
FREE_FALL = r'''
import json, sys
import numpy as np
from solver.scene import scene_from_dict
from solver.simulation import Simulation
sim = Simulation(scene_from_dict({'spacing': 0.01, 'time': {'dt': 0.001},
    'bodies': [{'shape': 'box', 'center': [0, 0, 1], 'size': [0.05, 0.05, 0.05]}],
    'effects': {'gravity': {'g': [0, 0, -9.81]}}}))
z0 = sim.state.x[:, 2].copy()
for _ in range(500):
    frame = sim.step()
imported = sorted(m for m in sys.modules if m in ('solver.effects.sph', 'solver.effects.shape_matching',
                   'solver.keyframes.control', 'solver.keyframes.correspondence', 'solver.keyframes.mesh_fill'))
from solver.effects import sph, shape_matching
from solver import neighbors
compiled = {name: len(f.signatures) for mod in (sph, shape_matching, neighbors)
            for name, f in vars(mod).items() if hasattr(f, 'signatures')}
print(json.dumps({'imported': imported, 'compiled': compiled, 'time': frame.time,
                  'drop': float(np.mean(z0 - frame.positions[:, 2])),
                  'spread': float(np.ptp(z0 - frame.positions[:, 2]))}))
'''


def test_gravity_only_scene_falls_as_g_t2_over_2_and_compiles_no_sph_shape_matching_or_keyframes():
    out = subprocess.run([sys.executable, '-c', FREE_FALL], capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert result['imported'] == []
    assert result['compiled'] and all(n == 0 for n in result['compiled'].values())
    t, dt, g = result['time'], 0.001, 9.81
    assert t == pytest.approx(0.5)
    # symplectic Euler falls g dt^2 n (n + 1) / 2: g t^2 / 2 plus g t dt / 2
    assert result['drop'] == pytest.approx(g * t * t / 2, abs=g * t * dt / 2 + 1e-6)
    assert result['drop'] == pytest.approx(g * t * t / 2 + g * t * dt / 2, rel=1e-5)
    assert result['spread'] < 1e-6


def test_blend_weights_are_equation_1_and_zero_weight_effects_are_not_built():
    s = scene(BALL, {'gravity': {}, 'sph': {}, 'shape_matching': {}}, alpha=0.3)
    assert blend.weights(s.alpha, classes(s.effects)) == {'gravity': 1.0, 'sph': 0.3, 'shape_matching': pytest.approx(0.7)}
    assert list(Simulation(scene(BALL, {'sph': {}, 'shape_matching': {}}, alpha=1.0)).effects) == ['sph']
    fluid_only = Simulation(scene(BALL, {'sph': {}}))
    assert fluid_only.effects['sph'].weight == 1.0


def drop(alpha, reference, integrator):
    shape_matching = {'reference': reference, 'response_time': 0.00288539}
    effects = {'gravity': {}, 'sph': {}, 'shape_matching': shape_matching, 'boundary': FLOOR}
    sim, frame = simulate(BALL, effects, steps=300, alpha=alpha,  # 0.6 s: fallen 5 cm and settled
                          time={'integrator': integrator})
    return aspect_ratio(frame.positions), frame


@BOTH
def test_fluid_drop_spreads_while_elastic_drop_keeps_its_aspect_ratio(integrator):
    fluid, f1 = drop(1.0, 'lagged', integrator)
    elastic, f0 = drop(0.0, 'rest', integrator)
    assert f1.is_finite() and f0.is_finite()
    # measured: fluid about 140 (a one-particle puddle), elastic about 1.1 (the ball was 1.0)
    assert fluid > 20.0
    assert 0.85 < elastic < 1.3


def pull_apart(speed, integrator):
    """The default slime material (alpha 0.2, lag 0.1 s, response 20 ms, tear_stretch 1.5) as a bar."""
    sim = Simulation(scene([{'shape': 'box', 'size': [0.12, 0.04, 0.04]}], {'sph': {}, 'shape_matching': {}},
                           alpha=0.2, time={'integrator': integrator}))
    left = sim.state.x[:, 0] < 0
    sim.state.v[left, 0] = -speed
    sim.state.v[~left, 0] = speed
    for _ in range(300):
        frame = sim.step()
    return connected_components(frame.positions, 1.8 * 0.01)[1], float(frame.fields['speed'].max())


@BOTH
def test_fast_pull_tears_the_body_and_slow_ones_do_not(integrator):
    fast, fast_speed = pull_apart(3.0, integrator)
    assert len(fast) >= 2 and fast[1] > 0.3 * fast.sum()  # two real pieces, not a few strays
    assert fast_speed < 3.0  # torn links let go: no snap-back faster than the pull
    for speed in (1.0, 0.05):
        pieces, _ = pull_apart(speed, integrator)
        assert len(pieces) == 1


def two_blobs_pushed_together(reference, integrator):
    bodies = [{'shape': 'sphere', 'center': [-0.045, 0, 0], 'radius': 0.03, 'velocity': [0.2, 0, 0]},
              {'shape': 'sphere', 'center': [0.045, 0, 0], 'radius': 0.03, 'velocity': [-0.2, 0, 0]}]
    sim = Simulation(scene(bodies, {'sph': {}, 'shape_matching': {'reference': reference}}, alpha=0.5,
                           time={'integrator': integrator}))
    for _ in range(500):  # 1 s, most of it in contact
        frame = sim.step()
    clusters, body = sim.effects['shape_matching'].clusters, sim.model.body
    cross = sum(int((body[clusters.neighbors_of(i)] != body[i]).sum()) for i in range(sim.model.count))
    return connected_components(frame.positions, 1.8 * 0.01)[1], cross


@BOTH
def test_blobs_kept_in_contact_merge_into_one_body(integrator):
    sizes, cross = two_blobs_pushed_together('lagged', integrator)
    assert len(sizes) == 1
    assert cross > 50  # clusters now span both blobs: they move as one elastic body
    sizes_rest, cross_rest = two_blobs_pushed_together('rest', integrator)
    assert cross_rest == 0  # without the lagged reference they never link


@BOTH
def test_reordering_particles_changes_no_result(integrator):
    effects = {'gravity': {}, 'sph': {}, 'shape_matching': {}, 'boundary': FLOOR}
    time = {'integrator': integrator}
    _, plain = simulate(BALL, effects, steps=40, alpha=0.5, reorder_every=0, time=time)
    sim, sorted_ = simulate(BALL, effects, steps=40, alpha=0.5, reorder_every=3, time=time)
    assert not np.array_equal(sim.state.ids, np.arange(sim.model.count))  # it did reorder
    assert np.abs(plain.positions - sorted_.positions).max() < 1e-5
    assert np.array_equal(plain.fields['body'], sorted_.fields['body'])


def test_cfl_cap_limits_speed_to_cfl_spacing_over_dt():
    bodies = [{'shape': 'box', 'size': [0.03, 0.03, 0.03], 'velocity': [50.0, 0, 0]}]
    free = Simulation(scene(bodies, {'gravity': {}}, dt=0.001))
    assert free.step().fields['speed'].max() > 49.0
    capped = Simulation(scene(bodies, {'gravity': {}}, dt=0.001, cfl=0.5))
    frame = capped.step()
    assert frame.fields['speed'].max() == pytest.approx(0.5 * 0.01 / 0.001, rel=1e-5)
    assert frame.capped == capped.model.count


def test_warm_up_compiles_on_a_tiny_copy_and_leaves_the_simulation_untouched():
    sim = Simulation(scene(BALL, {'gravity': {}, 'sph': {}, 'shape_matching': {}, 'boundary': FLOOR}, alpha=0.5))
    x0 = sim.state.x.copy()
    seconds = sim.warm_up()
    assert seconds > 0 and sim.state.step == 0 and np.array_equal(sim.state.x, x0)


def test_warm_up_of_a_fine_scene_with_a_keyframe_fits_the_keyframe_to_its_tiny_copy():
    """At 4 mm the default ball holds 150k particles: its star is 4000 times the tiny copy's 27, over
    control.max_volume_ratio, and the warm-up refused the scene before the copy took it at its own volume."""
    from dataclasses import replace

    from solver.keyframes.keyframe import Keyframe
    from solver.scene import load_scene
    base = load_scene('config/scenes/default.yaml')
    star = Keyframe(id='star', mesh='config/meshes/star.stl', time=0.5)  # 0.01 m^3: the ball's volume
    ball = type(base.bodies[0])(base.bodies[0], radius=0.02)  # a small ball keeps the test quick
    sim = Simulation(replace(base, spacing=0.004, bodies=[ball], keyframes=[star], control=None))
    assert len(sim.control.schedule.ordered()) == 1 and sim.warm_up() > 0


@BOTH
def test_default_slime_squashes_springs_part_way_back_and_keeps_the_rest(integrator):
    """The product's claim, on the drop scene's material (the default slime) with a smaller ball (16 cm)."""
    from dataclasses import replace

    from solver.scene import load_scene
    from solver.schema import Params
    base = load_scene('config/scenes/drop.yaml')
    sim = Simulation(replace(base, bodies=[type(base.bodies[0])(base.bodies[0], radius=0.08)],
                             time=Params(base.time, integrator=integrator)))
    h0 = float(np.ptp(sim.state.x[:, 2]))
    heights = []
    for _ in range(400):  # 0.8 s: falls 9 cm, hits, rebounds, settles
        heights.append(float(np.ptp(sim.step().positions[:, 2])))
    low = int(np.argmin(heights))
    assert heights[low] < 0.4 * h0                       # squashed on impact (measured 0.22 h0)
    assert max(heights[low:]) > 2.0 * heights[low]       # springs back (measured 3.7x the squash)
    assert heights[low] < heights[-1] < 0.6 * h0         # but keeps part of the deformation (0.38 h0)


def test_alpha_and_control_change_while_running_and_bad_values_are_refused():
    sim = Simulation(scene(BALL, {'gravity': {}, 'sph': {}, 'shape_matching': {}, 'boundary': FLOOR}, alpha=0.2))
    sim.step()
    sim.set_alpha(0.7)
    assert sim.effects['sph'].weight == 0.7 and sim.effects['shape_matching'].weight == pytest.approx(0.3)
    with pytest.raises(ValueError, match=r'\[0, 1\]'):
        sim.set_alpha(1.5)
    fluid = Simulation(scene(BALL, {'sph': {}, 'shape_matching': {}}, alpha=1.0))  # shape matching never built
    with pytest.raises(ValueError, match=r'both a viscous \(sph\) and an elastic \(shape_matching\)'):
        fluid.set_alpha(0.5)
    sim.set_control(method='blend', beta=0.6)
    assert sim.scene.control.method == 'blend' and sim.scene.control.beta == 0.6
    from solver.schema import SceneError
    with pytest.raises(SceneError, match='beta'):
        sim.set_control(beta=2.0)


def test_a_scene_whose_adaptive_substeps_allow_a_higher_cfl_is_warned_only_beyond_it():
    fast = [{'shape': 'box', 'size': [0.03, 0.03, 0.03], 'velocity': [10.0, 0, 0]}]
    allowed = Simulation(scene(fast, {'gravity': {}}, time={'adaptive': {'cfl': 1.0}}))
    frame = allowed.step()
    assert frame.substeps == 2 and frame.cfl_number == pytest.approx(1.0, rel=1e-3) and not frame.events
    capped = Simulation(scene(fast, {'gravity': {}}, time={'adaptive': {'cfl': 1.0, 'max_substeps': 1}}))
    warnings = [e for e in capped.step().events if e.kind == 'warning']
    assert len(warnings) == 1 and 'CFL number 2.00 > 1: particles move over 1 spacings' in warnings[0].reason


def test_adaptive_force_and_sound_limits_set_to_null_are_off():
    ball = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.1], 'radius': 0.03}]
    effects = {'gravity': {}, 'sph': {'sound_speed': 3.0}, 'boundary': FLOOR}

    def needed(**limits):
        sim = Simulation(scene(ball, effects, dt=0.0166667, time={'adaptive': {'cfl': 1.0, 'max_substeps': 64,
                                                                             **limits}}))
        sim._max_accel[0] = 1e3  # m/s^2: an impact's
        return sim.substeps_needed(0.0)
    support, c = Simulation(scene(ball, effects)).effects['sph'].support, 3.0
    assert needed(force=None) == math.ceil(0.0166667 / (0.4 * support / c))  # the sound limit alone
    assert needed(sound=None) == math.ceil(0.0166667 / (0.25 * math.sqrt(0.01 / 1e3)))  # the force limit alone
    assert needed(force=None, sound=None) == 1


def test_a_cfl_number_rising_over_half_is_one_warning_each_time_it_rises():
    sim = Simulation(scene([{'shape': 'box', 'size': [0.03, 0.03, 0.03], 'velocity': [10.0, 0, 0]}], {'gravity': {}}))
    frames = [sim.step() for _ in range(5)]
    warnings = [e for f in frames for e in f.events if e.kind == 'warning']
    assert len(warnings) == 1 and frames[0].events == (warnings[0],)
    assert 'CFL number 2.00 > 0.5' in warnings[0].reason and frames[0].cfl_number == pytest.approx(2.0, rel=1e-4)
    sim.state.v[:] = 0.0
    assert not sim.step().events  # fell below
    sim.state.v[:] = [10.0, 0, 0]
    assert [e.kind for e in sim.step().events] == ['warning']  # and rose again


def test_sweeps_keep_a_slime_ball_in_free_fall_rigid_and_falling_as_the_explicit_step_does():
    """The rigid motion is what the sweeps never damp: a slime ball (sph and shape matching) falling with no wall in
    reach, 2 substeps of 8.3 ms, falls exactly as symplectic Euler does and keeps its shape."""
    effects = {'gravity': {}, 'sph': {}, 'shape_matching': {}}
    sim = Simulation(scene(BALL, effects, dt=1 / 60, alpha=0.2, time={'integrator': 'sweeps', 'substeps': 2}))
    x0 = sim.state.x.astype(np.float64)
    for _ in range(30):
        frame = sim.step()
    n, h, g = 60, 1 / 120, 9.81
    drop = x0[:, 2] - frame.positions[:, 2]
    assert np.mean(drop) == pytest.approx(g * h * h * n * (n + 1) / 2, rel=1e-4)  # 1.25 m in 0.5 s
    shape = frame.positions - frame.positions.mean(axis=0) - (x0 - x0.mean(axis=0))
    assert np.abs(shape).max() < 1e-4  # m: 1% of a spacing


def test_a_frame_holds_the_state_in_step0_order_and_its_kinetic_energy(rng):
    """The frame's one-pass kernel against numpy: each particle's position, velocity and speed at its step-0
    index, and 1/2 sum m v^2 in float64, after steps that reordered the particles."""
    sim = Simulation(scene([{'shape': 'sphere', 'center': [0.0, 0.0, 0.05], 'radius': 0.02}],
                           {'gravity': {}, 'sph': {}, 'boundary': FLOOR}))
    for _ in range(5):
        sim.step()
    state = sim.state
    state.v[:] = rng.normal(size=state.v.shape)
    frame = sim.frame()
    assert not np.array_equal(state.ids, np.arange(len(state.ids)))  # reordered by cell
    x, v = np.empty_like(state.x), np.empty_like(state.v)
    x[state.ids], v[state.ids] = state.x, state.v
    assert np.array_equal(frame.positions, x) and np.array_equal(frame.velocities, v)
    assert np.allclose(frame.fields['speed'], np.linalg.norm(v.astype(np.float64), axis=1), rtol=1e-6)
    want = 0.5 * (state.mass.astype(np.float64) * (state.v.astype(np.float64) ** 2).sum(axis=1)).sum()
    assert frame.kinetic_energy == pytest.approx(want, rel=1e-12)


@BOTH
def test_prepare_pairs_a_keyframe_due_from_the_start_ahead_of_the_first_step_and_changes_no_frame(
        integrator, monkeypatch):
    """sim_node and slime-sim take the first step's set-up (the reorder, the first keyframe's pairing) before
    their clock starts: the pairing runs in prepare(), none in the steps, and the frames and events are those
    of a run that did not call it."""
    from simhelpers import keyframed_ball
    from solver.keyframes import control
    from solver.scene import scene_from_dict

    calls = []
    pair = control.correspond
    monkeypatch.setattr(control, 'correspond', lambda *a, **k: calls.append(1) or pair(*a, **k))
    data = keyframed_ball(12)
    data['time']['integrator'] = integrator
    runs = {}
    for prepared in (False, True):
        sim = Simulation(scene_from_dict(data, source='<test>'))
        calls.clear()
        if prepared:
            assert sim.prepare() > 0.0 and len(calls) == 1 and sim.control.current is not None
            assert sim.prepare() == 0.0 and len(calls) == 1  # once
        calls.clear()
        frames = [sim.step() for _ in range(12)]
        runs[prepared] = frames, len(calls)
    (plain, paired_in_step), (ahead, paired_after) = runs[False], runs[True]
    assert paired_in_step == 1 and paired_after == 0
    for a, b in zip(plain, ahead):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
        assert [e.fields() for e in a.events] == [e.fields() for e in b.events]
    assert any(e.kind == 'keyframe_started' for e in ahead[0].events)


def _frames(sim, steps):
    return [(f.positions.copy(), f.velocities.copy()) for f in (sim.step() for _ in range(steps))]


@pytest.mark.parametrize('name', ['default.yaml', 'plate_weigh.yaml', 'merge.yaml'])
def test_a_reset_run_is_bit_identical_to_a_fresh_start_whatever_the_episode_before_did(name):
    """keep_start() after prepare(), an episode changed by hand (a collider moved, the blend changed, a keyframe
    removed, the state stepped on), reset(): the frames are a fresh Simulation's, bit for bit, at one thread."""
    import numba
    from solver.scene import load_scene
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        scene = load_scene(f'config/scenes/{name}')
        fresh = Simulation(scene)
        fresh.prepare()
        expected = _frames(fresh, 12)
        sim = Simulation(scene)
        sim.prepare()
        sim.keep_start()
        _frames(sim, 7)
        if sim.colliders is not None:
            pose = sim.colliders.pose[0]
            sim.colliders.command_pose(sim.colliders.names()[0], pose[:3] + (0.0, 0.0, 0.02), pose[3:7])
        sim.set_alpha(0.9)
        sim.clear_keyframes()
        _frames(sim, 3)
        timed = sim.seconds['integrate']
        sim.reset()
        assert sim.state.step == 0 and sim.state.time == 0.0
        again = _frames(sim, 12)
    finally:
        numba.set_num_threads(threads)
    for (x0, v0), (x1, v1) in zip(expected, again):
        assert np.array_equal(x0, x1) and np.array_equal(v0, v1)
    assert sim.seconds['integrate'] > timed > 0.0  # the timing table adds up across the reset


def test_reset_shares_the_runs_surroundings_and_needs_a_kept_start():
    sim = Simulation(scene(BALL, {'gravity': {}}))
    with pytest.raises(RuntimeError, match='keep_start'):
        sim.reset()
    service = lambda source, target, principal: None  # noqa: E731: a stand-in for the mesh worker's pair()
    sim.control_pairing(service)
    sim.keep_start()
    progress = sim.progress
    sim.step()
    sim.reset()
    assert sim.progress is progress and sim._pairing is service
    assert sim.state.step == 0 and np.array_equal(sim.state.x, sim.model.rest_positions)
