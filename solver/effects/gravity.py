"""Gravity: a uniform acceleration, added to both the SPH and the shape-matching
velocity in equation 1, so its weight is always one."""
import numpy as np
from numba import njit, prange

from .base import EffectBase
from ..schema import Field, Section

PARAMS = Section('uniform acceleration', {
    'g': Field('vec3', 'acceleration, m/s^2', (0.0, 0.0, -9.81), low=-1000.0, high=1000.0),
})


@njit(cache=True, parallel=True)
def _add_acceleration(g, dt, dv):
    for i in prange(dv.shape[0]):
        for k in range(3):
            dv[i, k] += g[k] * dt


class Effect(EffectBase):
    step_us = 0.003  # bench/bench_footprint.py (footprint.py says how)

    def __init__(self, params, model, weight, dt):
        self.g = np.asarray(params.g, dtype=np.float64) * weight

    def add_velocity(self, state, substep, dv):
        _add_acceleration(self.g, substep.h, dv)
