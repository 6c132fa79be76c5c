"""Rigid colliders in a running simulation: what the slime pushes back with, momentum, friction, adhesion,
commanded poses, and the scene's checks. Each physical claim runs under both integrators."""
import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from simhelpers import scene

from solver.effects.colliders import ColliderError
from solver.schema import SceneError
from solver.simulation import Simulation

DT, G = 1 / 60, 9.81
SLIME = {'gravity': {}, 'sph': {'sound_speed': 3.0, 'viscosity_rate': 52.6803},
         'shape_matching': {'response_time': 0.0189824, 'cluster_radius': 1.8, 'lag_time': 0.1, 'refresh_time': 0.01}}
TIMES = {'explicit': {'adaptive': {'cfl': 0.4}},
         'sweeps': {'integrator': 'sweeps', 'substeps': 2, 'adaptive': {'cfl': 1.0, 'force': None, 'sound': None}}}
FLOOR = {'box': {'min': [-0.5, -0.5, 0.0], 'max': [0.5, 0.5, 1.0]}, 'friction': 0.3}
BLOB = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.075], 'radius': 0.062}]  # 1.02 kg
PLATE = {'name': 'plate', 'shape': 'box', 'size': [0.4, 0.4, 0.02], 'position': [0.0, 0.0, -0.01]}


def build(integrator, shapes, bodies=BLOB, floor=False, alpha=0.2, material=SLIME, **colliders):
    effects = {**material, 'colliders': {'shapes': shapes, **colliders}}
    if floor:
        effects['boundary'] = FLOOR
    return Simulation(scene(bodies, effects, dt=DT, alpha=alpha, time=TIMES[integrator]))


@pytest.fixture(params=['explicit', 'sweeps'])
def integrator(request):
    return request.param


def test_a_blob_resting_on_a_plate_weighs_its_mass(integrator):
    sim = build(integrator, [PLATE])
    weight = float(sim.state.mass.sum()) * G
    forces = np.array([sim.step().reports['colliders'][0].force for _ in range(90)])
    settled = forces[-30:].mean(axis=0)  # the last 0.5 s
    assert abs(-settled[2] / weight - 1.0) < 0.02  # measured 0.3% (explicit), 0.01% (sweeps)
    assert np.abs(settled[:2]).max() < 1e-3 * weight


def test_the_body_gains_exactly_what_gravity_and_the_colliders_give(integrator):
    sim = build(integrator, [PLATE, {'name': 'pusher', 'shape': 'sphere', 'radius': 0.03, 'friction': 0.8,
                                     'path': [{'time': 0.0, 'position': [-0.15, 0.0, 0.04]},
                                              {'time': 1.0, 'position': [0.15, 0.0, 0.04]}]}])
    mass = sim.state.mass.astype(np.float64)
    worst = 0.0
    for _ in range(60):
        before = mass @ sim.state.v.astype(np.float64)
        frame = sim.step()
        gained = mass @ sim.state.v.astype(np.float64) - before
        given = sum(-np.array(r.force) * DT for r in frame.reports['colliders'])
        worst = max(worst, np.abs(gained - given - mass.sum() * np.array([0.0, 0.0, -G]) * DT).max())
    assert worst < 1e-5 * mass.sum() * G * DT  # float32 velocities: measured 4e-8 of the weight's impulse


@pytest.mark.parametrize('mu', [0.2, 0.5])
def test_a_block_sliding_on_a_plane_slows_at_mu_g(integrator, mu):
    sim = build(integrator, [{'name': 'ground', 'shape': 'plane', 'friction': mu}], alpha=0.0,
                bodies=[{'shape': 'box', 'center': [0.0, 0.0, 0.02], 'size': [0.06, 0.06, 0.04],
                         'velocity': [1.5, 0.0, 0.0]}])
    speeds = [sim.step().velocities[:, 0].mean() for _ in range(16)]
    slowing = (speeds[5] - speeds[15]) / (10 * DT)
    assert abs(slowing / (mu * G) - 1.0) < 0.1  # measured 0.97-0.98


STICKY = {**SLIME, 'shape_matching': {**SLIME['shape_matching'], 'lag_time': 3.0, 'response_time': 0.008}}


@pytest.mark.parametrize('adhesion', [0.0, 3000.0])
def test_a_sticky_plate_pressed_on_a_ball_lifts_it_off_the_floor(integrator, adhesion):
    down, up = 0.054, 0.154  # the plate's centre: its face 0.6 of the ball's settled height, then 10 cm higher
    path = [{'time': 0.0, 'position': [0.0, 0.0, 0.3]}, {'time': 0.4, 'position': [0.0, 0.0, 0.3]},
            {'time': 0.6, 'position': [0.0, 0.0, down]}, {'time': 0.8, 'position': [0.0, 0.0, down]},
            {'time': 1.8, 'position': [0.0, 0.0, up]}]
    sim = build(integrator, [{'name': 'plate', 'shape': 'box', 'size': [0.2, 0.2, 0.02], 'adhesion': adhesion,
                              'path': path}], bodies=[{'shape': 'sphere', 'center': [0, 0, 0.05], 'radius': 0.05}],
                floor=True, material=STICKY)
    for _ in range(120):
        frame = sim.step()
    lowest = float(frame.positions[:, 2].min())
    pull = -frame.reports['colliders'][0].force[2] / (float(sim.state.mass.sum()) * G)
    if adhesion:
        assert lowest > 0.03 and 0.8 < pull < 1.2  # all of it hangs, the plate carries its weight (measured 1.03, 1.01)
    else:
        assert lowest < 1e-3 and pull == 0.0


def test_a_mesh_plate_holds_like_the_box_it_is(tmp_path, integrator):
    path = tmp_path / 'plate.stl'
    trimesh.creation.box(extents=PLATE['size']).export(path)
    sim = build(integrator, [{'name': 'plate', 'shape': 'mesh', 'mesh': str(path), 'position': PLATE['position']}])
    weight = float(sim.state.mass.sum()) * G
    frames = [sim.step() for _ in range(60)]
    assert min(f.positions[:, 2].min() for f in frames) > -0.1 * 0.01  # never 0.1 spacing into the top face
    assert max(f.reports['colliders'][0].penetration for f in frames) < 0.1 * 0.01
    assert abs(-np.mean([f.reports['colliders'][0].force[2] for f in frames[-20:]]) / weight - 1.0) < 0.05


# -- commanded poses ------------------------------------------------------------------------------
def _commandable():
    return build('sweeps', [PLATE, {'name': 'hand', 'shape': 'sphere', 'radius': 0.02, 'position': [0.3, 0, 0.3]}],
                 bodies=[{'shape': 'box', 'center': [0, 0, 0.03], 'size': [0.03, 0.03, 0.03]}])


def test_a_commanded_pose_is_reached_in_one_step_at_the_speed_it_implies():
    sim = _commandable()
    sim.colliders.command_pose('hand', [0.3, 0.0, 0.27], [1.0, 0.0, 0.0, 0.0])
    hand = sim.step().reports['colliders'][1]
    assert np.allclose(hand.position, [0.3, 0.0, 0.27]) and np.allclose(hand.linear, [0.0, 0.0, -0.03 / DT])
    still = sim.step().reports['colliders'][1]  # a pose is a destination: reached, it stays there
    assert np.allclose(still.position, hand.position) and np.allclose(still.linear, 0.0)


def test_a_commanded_twist_moves_the_collider_until_replaced():
    sim = _commandable()
    sim.colliders.command_twist('hand', [0.0, 0.6, 0.0], [0.0, 0.0, 2.0])
    for _ in range(10):
        hand = sim.step().reports['colliders'][1]
    assert np.allclose(hand.position, [0.3, 0.1, 0.3]) and np.allclose(hand.angular, [0.0, 0.0, 2.0])
    assert np.allclose(hand.orientation, [math.cos(10 * DT), 0.0, 0.0, math.sin(10 * DT)])
    sim.colliders.command_twist('hand', [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert np.allclose(sim.step().reports['colliders'][1].position, hand.position)


@pytest.mark.parametrize('call,args,reason', [
    ('command_pose', ('hand', [0.3, float('nan'), 0.3], [1, 0, 0, 0]), 'not three finite numbers'),
    ('command_pose', ('hand', [0.3, 0.0, 0.3], [0, 0, 0, 0]), 'not a rotation'),
    ('command_pose', ('hand', [0.9, 0.0, 0.3], [1, 0, 0, 0]), r'0\.600 m from where it is, over max_jump = 0\.2'),
    ('command_pose', ('foot', [0.3, 0.0, 0.3], [1, 0, 0, 0]), "no collider 'foot'; the scene has plate, hand"),
    ('command_twist', ('hand', [0.0, 0.0, math.inf], [0, 0, 0]), 'not six finite numbers'),
    ('command_twist', ('hand', [20.0, 0.0, 0.0], [0, 0, 0]), 'moves it over max_jump'),
    ('command_twist', ('hand', [0.0, 0.0, 0.0], [0, 30.0, 0]), 'turn at 30 rad/s, over command_turn_rate = 20'),
])
def test_a_bad_command_is_refused_and_changes_nothing(call, args, reason):
    sim = _commandable()
    sim.colliders.command_twist('hand', [0.0, 0.0, -0.3], [0.0, 0.0, 0.0])
    with pytest.raises(ColliderError, match=reason):
        getattr(sim.colliders, call)(*args)
    assert np.allclose(sim.step().reports['colliders'][1].linear, [0.0, 0.0, -0.3])  # the last good command holds


def test_a_collider_on_a_path_takes_no_commands():
    plate = {k: v for k, v in PLATE.items() if k != 'position'}
    sim = build('sweeps', [{**plate, 'path': [{'time': 0.0, 'position': [0, 0, -0.01]}]}])
    with pytest.raises(ColliderError, match='follows its path from the scene'):
        sim.colliders.command_pose('plate', [0, 0, 0], [1, 0, 0, 0])


def test_a_step_taken_back_takes_the_colliders_back_too():
    sim = _commandable()
    sim.colliders.command_twist('hand', [0.0, 0.0, -0.6], [0.0, 0.0, 0.0])
    sim.step()
    sim.state.save()
    sim.step()
    sim._restore()
    assert np.allclose(sim.step().reports['colliders'][1].position, [0.3, 0.0, 0.3 - 2 * 0.6 * DT])


def test_a_pose_reached_in_a_step_taken_back_is_reached_again():
    sim = _commandable()
    sim.step()
    sim.state.save()
    sim.colliders.command_pose('hand', [0.3, 0.0, 0.28], [1.0, 0.0, 0.0, 0.0])
    assert np.allclose(sim.step().reports['colliders'][1].position, [0.3, 0.0, 0.28])
    sim._restore()
    again = sim.step().reports['colliders'][1]
    assert np.allclose(again.position, [0.3, 0.0, 0.28]) and np.allclose(again.linear, [0.0, 0.0, -0.02 / DT])


# -- the scene's checks ---------------------------------------------------------------------------
@pytest.mark.parametrize('shape,reason', [
    ({'name': 'a', 'shape': 'box'}, r'shapes\[0\]\.size: a box needs size'),
    ({'name': 'left hand', 'shape': 'plane'}, 'topics are named after it'),
    ({'name': 'a', 'shape': 'box', 'size': [1, 1, 1], 'radius': 0.1}, 'a box does not take radius'),
    ({'name': 'a', 'shape': 'capsule', 'radius': 0.1}, 'a capsule needs radius, length'),
    ({'name': 'a', 'shape': 'cone'}, "'cone' is not one of: sphere, box, capsule, cylinder, plane, mesh"),
    ({'name': 'a', 'shape': 'plane', 'frction': 1.0}, 'frction: unknown key; valid keys here: name, shape'),
    ({'name': 'a', 'shape': 'mesh', 'mesh': 'nowhere.stl'}, "'nowhere.stl' does not exist"),
    ({'name': 'a', 'shape': 'plane', 'orientation': [0, 0, 0, 0]}, 'is not a rotation'),
    ({'name': 'a', 'shape': 'plane', 'path': [{'time': 1.0, 'position': [0, 0, 0]},
                                             {'time': 1.0, 'position': [0, 0, 1]}]}, 'must increase strictly'),
    ({'name': 'a', 'shape': 'sphere', 'radius': 0.1, 'scale': 2.0}, 'only a mesh takes a scale'),
    ({'name': 'a', 'shape': 'plane', 'position': [0, 0, 1], 'path': [{'time': 0.0, 'position': [0, 0, 0]}]},
     'a collider with a path starts at its first pose; drop position and orientation'),
])
def test_a_bad_collider_is_refused_naming_the_key(shape, reason):
    with pytest.raises(SceneError, match=reason):
        build('sweeps', [shape])


def test_collider_names_are_unique_and_the_list_is_not_empty():
    with pytest.raises(SceneError, match='a is used twice'):
        build('sweeps', [{'name': 'a', 'shape': 'plane'}, {'name': 'a', 'shape': 'plane'}])
    with pytest.raises(SceneError, match='give at least one collider'):
        build('sweeps', [])


def test_a_scene_without_colliders_imports_none_of_them():
    code = ('import sys\nfrom solver.simulation import Simulation\n'
            "sim = Simulation.from_file('config/scenes/default.yaml')\nsim.step()\n"
            "print(sim.colliders, sorted(m for m in sys.modules if 'collider' in m))\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == 'None []'


def test_a_commanded_pose_further_than_a_step_is_approached_at_command_speed():
    sim = _commandable()
    sim.colliders.command_pose('hand', [0.3, 0.0, 0.15], [0.0, 0.0, 0.0, 1.0])  # 0.15 m down, half a turn
    track = [sim.step().reports['colliders'][1] for _ in range(12)]
    speeds = [np.linalg.norm(r.linear) for r in track]
    turns = [np.linalg.norm(r.angular) for r in track]
    assert max(speeds) <= 2.0 + 1e-9 and max(turns) <= 20.0 + 1e-9  # the defaults
    arrived = next(k for k, r in enumerate(track) if np.allclose(r.position, [0.3, 0.0, 0.15]))
    assert arrived == math.ceil(math.pi / (20.0 * DT)) - 1  # the half turn takes longest: 10 steps
    assert np.allclose(np.abs(track[-1].orientation), [0.0, 0.0, 0.0, 1.0]) and speeds[-1] == 0.0
