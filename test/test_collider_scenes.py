"""The collider example scenes (config/scenes/push_sphere, gripper_lift, spatula_scoop, plate_weigh): they load,
step under both integrators, and the gripper and the spatula do what their comments say, from starts shifted by
a fraction of a spacing so that the bounds are not one run's luck (scripts/collider_figures.py prints the
figures)."""
from dataclasses import replace

import numpy as np
import pytest
import yaml

from solver.scene import load_scene, scene_from_dict
from solver.schema import Params
from solver.simulation import Simulation

SCENES = ['push_sphere', 'gripper_lift', 'spatula_scoop', 'plate_weigh']
REFERENCE = load_scene('config/scenes/default_explicit.yaml').time
SHIFTS = [(0.0, 0.0, 0.0), (0.003, 0.0, 0.0), (-0.002, 0.004, 0.002), (0.0045, -0.003, 0.001)]  # m; spacing 0.01


def path(name):
    return f'config/scenes/{name}.yaml'


def simulation(name, integrator, shift=(0.0, 0.0, 0.0)):
    """The scene with its body moved by `shift`, on this integrator (explicit: the explicit reference's substep
    limits, as test/stability/conftest.py switches a sweeps scene)."""
    data = yaml.safe_load(open(path(name)))
    for body in data['bodies']:
        body['center'] = list(np.add(body['center'], shift))
    scene = scene_from_dict(data, source=path(name), base_dir='config/scenes')
    if integrator == 'explicit':
        scene = replace(scene, time=Params(scene.time, integrator='explicit', substeps=REFERENCE.substeps,
                                           adaptive=REFERENCE.adaptive))
    return Simulation(scene)


def run_to_end(sim):
    for _ in range(sim.scene.time.steps):
        frame = sim.step()
    return frame


def on_blade(frame):
    """Share of the particles over the spatula (at most a spacing past its edges) and above its top face."""
    blade = next(r for r in frame.reports['colliders'] if r.name == 'spatula')
    assert np.allclose(blade.orientation, [1.0, 0.0, 0.0, 0.0])  # levelled: its frame is the world's, moved
    p = frame.positions - np.array(blade.position)
    over = (np.abs(p[:, 0]) <= 0.11 + 0.01) & (np.abs(p[:, 1]) <= 0.1 + 0.01)
    return float((over & (p[:, 2] >= 0.0015 - 1e-4)).mean())


@pytest.mark.parametrize('name', SCENES)
def test_the_scene_loads_and_validates(name):
    scene = load_scene(path(name))
    assert scene.effects['colliders'].shapes and scene.time.integrator == 'sweeps'


@pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
@pytest.mark.parametrize('name', SCENES)
def test_the_scene_steps_finite(name, integrator):
    sim = simulation(name, integrator)
    for _ in range(3):
        frame = sim.step()
    assert frame.is_finite() and all(np.isfinite(r.force).all() for r in frame.reports['colliders'])


@pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
@pytest.mark.parametrize('shift', SHIFTS, ids=str)
def test_the_gripper_lifts_the_whole_ball_off_the_floor(integrator, shift):
    sim = simulation('gripper_lift', integrator, shift)
    frame = run_to_end(sim)
    fingers = frame.reports['colliders']
    assert all(abs(f.position[2] - 0.144) < 1e-9 for f in fingers)  # lifted 10 cm
    assert frame.positions[:, 2].min() > 0.04  # every particle 4 cm up (measured 0.082 explicit, 0.065 sweeps)
    carried = -sum(f.force[2] for f in fingers) / (float(sim.state.mass.sum()) * 9.81)
    assert 0.8 < carried < 1.2  # the fingers hold its weight (measured 0.998-1.003)


@pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
@pytest.mark.parametrize('shift', SHIFTS, ids=str)
def test_the_spatula_scoops_the_blob_off_the_ground(integrator, shift):
    frame = run_to_end(simulation('spatula_scoop', integrator, shift))
    assert frame.positions[:, 2].min() > 0.02  # off the ground (measured 0.049 explicit, 0.037-0.048 sweeps)
    assert on_blade(frame) > 0.9               # on the blade (measured 1.0 explicit, 0.967-0.990 sweeps)
