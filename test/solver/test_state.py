"""The State: one declaration per kept array, and reordering, saving and restoring treat them all alike;
the Model stays as it was built."""
import numpy as np
import pytest
from simhelpers import FLOOR, scene

from solver.simulation import Simulation
from solver.state import Kept

BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.06], 'radius': 0.03}]
SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {}, 'boundary': FLOOR}


def slime():
    sim = Simulation(scene(BALL, SLIME, alpha=0.3))
    for _ in range(5):
        sim.step()
    return sim


def test_every_array_an_effect_keeps_is_declared_once():
    sim = slime()
    assert {'x', 'v', 'ids', 'mass', 'body', 'material', 'shape_matching.history', 'shape_matching.quats',
            'shape_matching.last_quats', 'max_acceleration'} == set(sim.state.kept)
    with pytest.raises(ValueError, match='declared twice'):
        sim.state.declare(Kept('x', sim.state.x))
    with pytest.raises(ValueError, match='not one per particle'):
        sim.state.declare(Kept('short', np.zeros(3)))


def test_reorder_permutes_every_per_particle_array_along_its_axis(rng):
    sim = slime()
    before = {name: k.array.copy() for name, k in sim.state.kept.items()}
    order = rng.permutation(sim.model.count)
    sim.reorder(order)
    for name, kept in sim.state.kept.items():
        expected = before[name] if kept.axis is None else np.take(before[name], order, axis=kept.axis)
        assert np.array_equal(kept.array, expected), name


def test_restore_brings_back_every_rolled_back_array_and_the_clock(rng):
    sim = slime()
    sim.state.save()
    saved = {name: k.array.copy() for name, k in sim.state.kept.items() if k.rolled_back}
    clock = (sim.state.step, sim.state.time)
    sim.state.v[:] = np.cross([0.0, 0.0, 20.0], sim.state.x - sim.state.x.mean(axis=0))  # a spin turns the clusters
    for _ in range(3):
        sim.step_unchecked()  # step() would save its own start
    assert not np.array_equal(sim.state.x, saved['x'])
    assert not np.array_equal(sim.state.kept['shape_matching.quats'].array, saved['shape_matching.quats'])
    sim.state.restore()
    for name, array in saved.items():
        assert np.array_equal(sim.state.kept[name].array, array), name
    assert (sim.state.step, sim.state.time) == clock


def test_a_rolled_back_step_taken_again_is_the_step_never_failed():
    a, b = slime(), slime()
    b.state.save()
    b.step()        # taken, then sent back as the health check would
    b._restore()
    fa, fb = a.step(), b.step()
    assert np.array_equal(fa.positions, fb.positions) and np.array_equal(fa.velocities, fb.velocities)


def test_the_model_is_read_only_and_unchanged_by_reordering():
    sim = Simulation(scene(BALL, SLIME, alpha=0.3, reorder_every=1))
    rest = sim.model.rest_positions.copy()
    for _ in range(5):
        sim.step()
    assert not np.array_equal(sim.state.ids, np.arange(sim.model.count))
    assert np.array_equal(sim.model.rest_positions, rest) and np.array_equal(sim.model.ids, np.arange(sim.model.count))
    with pytest.raises(ValueError, match='read-only'):
        sim.model.mass[0] = 1.0
