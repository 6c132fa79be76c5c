"""Helpers for the tests: small scenes built in code, so each test states the
physics it sets up."""
import copy

import numpy as np

from solver.scene import scene_from_dict
from solver.simulation import Simulation

FLOOR = {'box': {'min': [-1.0, -1.0, 0.0], 'max': [1.0, 1.0, 2.0]}, 'friction': 0.3, 'restitution': 0.0}


def scene(bodies, effects, dt=0.002, spacing=0.01, cfl=None, **top):
    data = {'spacing': spacing, 'bodies': copy.deepcopy(bodies), 'time': {'dt': dt, 'cfl': cfl},
            'effects': copy.deepcopy(effects), **top}
    return scene_from_dict(data, source='<test>')


def simulate(bodies, effects, steps, **kw):
    sim = Simulation(scene(bodies, effects, **kw))
    frame = sim.frame()
    for _ in range(steps):
        frame = sim.step()
    return sim, frame


def best_fit_rms(a, b):
    """RMS distance between point sets a and b (paired by index) after the best
    rigid alignment of b onto a (Kabsch), to measure shape apart from pose."""
    a = a - a.mean(axis=0)
    b = b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    r = u @ np.diag([1.0, 1.0, d]) @ vt
    return float(np.sqrt(np.mean(np.sum((b @ r - a) ** 2, axis=1))))
