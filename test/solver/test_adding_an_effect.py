"""docs/solver.md's recipe for a new effect, followed from outside the package: a uniform drag, registered from
this module, validated as a scene block, run by the simulation, and measured against its exact decay."""
import sys

import numpy as np
import pytest
from numba import njit, prange
from simhelpers import scene

from solver import effects
from solver.effects.base import EffectBase
from solver.schema import Field, SceneError, Section
from solver.simulation import Simulation

PARAMS = Section('uniform drag: dv = -rate v h', {
    'rate': Field('float', 'share of the velocity removed per second, 1/s', 5.0, low=0.0, high=1000.0),
})


@njit(cache=True, parallel=True)
def _add_drag(v, rate, h, weight, dv):
    for i in prange(v.shape[0]):
        for k in range(3):
            dv[i, k] -= weight * rate * h * v[i, k]


class Effect(EffectBase):
    def __init__(self, params, model, weight, dt):
        self.rate, self.weight = params.rate, weight

    def add_velocity(self, state, substep, dv):
        _add_drag(state.v, self.rate, substep.h, self.weight, dv)


@pytest.fixture
def drag():
    effects.register('drag', sys.modules[__name__])
    yield
    del effects.REGISTRY['drag']


BOX = [{'shape': 'box', 'size': [0.03, 0.03, 0.03], 'velocity': [1.0, -0.5, 0.25]}]


def test_a_registered_effect_runs_and_decays_the_velocity_exactly(drag):
    sim = Simulation(scene(BOX, {'drag': {'rate': 20.0}}, dt=0.002))
    frames = [sim.step() for _ in range(50)]
    expected = np.array([1.0, -0.5, 0.25]) * (1.0 - 20.0 * 0.002) ** 50  # explicit: (1 - rate h)^n
    assert np.allclose(frames[-1].velocities, expected, rtol=1e-5)
    assert sim.effect_names() == ['drag'] and sim.seconds['drag'] > 0.0


def test_its_block_is_validated_like_any_other(drag):
    with pytest.raises(SceneError, match=r'effects\.drag\.rat: unknown key; valid keys here: rate'):
        scene(BOX, {'drag': {'rat': 1.0}})
    with pytest.raises(SceneError, match='out of range'):
        scene(BOX, {'drag': {'rate': -1.0}})


def test_unknown_effects_list_the_registered_ones(drag):
    with pytest.raises(SceneError, match='valid effects: gravity, sph, shape_matching, boundary, colliders, drag'):
        scene(BOX, {'dreg': {}})


def test_registering_a_module_without_its_parts_or_a_taken_name_is_refused(drag):
    with pytest.raises(ValueError, match='registered already'):
        effects.register('sph', sys.modules[__name__])
    with pytest.raises(ValueError, match='PARAMS and Effect'):
        effects.register('nothing', np)


def test_its_declared_cost_is_what_the_estimate_counts(drag, monkeypatch):
    """footprint.estimate adds each built effect's own step_us (per particle and substep), nothing by name."""
    from solver import footprint
    plain = footprint.estimate(scene(BOX, {'gravity': {}}, dt=0.002))
    with_drag = footprint.estimate(scene(BOX, {'gravity': {}, 'drag': {}}, dt=0.002))
    assert with_drag.ms_per_step == pytest.approx(plain.ms_per_step)  # it declares nothing: free
    monkeypatch.setattr(Effect, 'step_us', 2.5)
    costed = footprint.estimate(scene(BOX, {'gravity': {}, 'drag': {}}, dt=0.002))
    assert costed.ms_per_step - plain.ms_per_step == pytest.approx(plain.particles * plain.substeps * 2.5e-3)
