"""Property-based: every scene key with a `tested` range in the schema is drawn
from that range (docs/scenes.md's "tested stable" column is the same data), and a
short keyframed run must stay finite, inside its box and with bounded energy.

The one coupling the ranges cannot state per key: with SPH, a time step
longer than the kernel support over the sound speed (c dt > H) is run with
time.adaptive, as docs/scenes.md tells users to. Failures found while choosing
the ranges are kept below as @example regression cases."""
import os

import numpy as np
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from solver.effects import boundary, shape_matching, sph
from solver.keyframes.keyframe import CONTROL, METHODS
from solver.metrics import kinetic_energy
from solver.scene import TIME, TOP, scene_from_dict
from solver.simulation import Simulation

STAR = os.path.abspath('config/meshes/star.stl')
SECTIONS = {'top': TOP.keys, 'time': TIME.keys, 'adaptive': TIME.keys['adaptive'].keys, 'sph': sph.PARAMS.keys,
            'shape_matching': shape_matching.PARAMS.keys, 'boundary': boundary.PARAMS.keys, 'control': CONTROL.keys}
TESTED = {(section, key): spec for section, keys in SECTIONS.items() for key, spec in keys.items()
          if getattr(spec, 'tested', None) is not None}


def strategy(spec):
    lo, hi = spec.tested
    return st.integers(int(lo), int(hi)) if spec.kind == 'int' else st.floats(lo, hi)


PARAMS = st.fixed_dictionaries({f'{s}.{k}': strategy(spec) for (s, k), spec in TESTED.items()})
REGRESSION = {  # c dt / H = 3.7 at a fixed step: blew up at step 11 before the adaptive rule (others: defaults)
    'top.alpha': 0.3676, 'top.spacing': 0.0073, 'top.density': 1919.5, 'time.dt': 0.0044, 'adaptive.cfl': 0.4,
    'sph.kernel_radius': 1.6, 'sph.sound_speed': 9.7435, 'sph.viscosity_rate': 93.65,
    'shape_matching.response_time': 0.00745, 'shape_matching.cluster_radius': 1.6457,
    'shape_matching.damping_time': 0.0029, 'shape_matching.lag_time': 0.7656, 'shape_matching.tear_stretch': 2.8906,
    'shape_matching.refresh_time': 0.0, 'shape_matching.rotation_iterations': 8, 'boundary.friction': 1.503,
    'boundary.restitution': 0.7131, 'control.speed': 7.7051, 'control.beta': 0.8638,
    'control.pose_time': 0.006843}  # the per-step values converted at dt = 0.0044 (weight 0.632)


def build(p, method):
    block = {s: {k: p[f'{s}.{k}'] for (sec, k) in TESTED if sec == s and f'{s}.{k}' in p} for s in SECTIONS}
    sound = p['sph.sound_speed'] * p['time.dt'] / (p['sph.kernel_radius'] * p['top.spacing'])
    time = {'dt': p['time.dt'], **({'adaptive': block['adaptive']} if sound > 1.0 else {})}
    data = {**block['top'], 'time': time,
            'bodies': [{'shape': 'sphere', 'center': [0, 0, 0.06], 'radius': 0.03}],
            'effects': {'gravity': {}, 'sph': block['sph'], 'shape_matching': block['shape_matching'],
                        'boundary': {'box': {'min': [-0.2, -0.2, 0], 'max': [0.2, 0.2, 0.3]}, **block['boundary']}},
            'keyframes': [{'id': 'star', 'mesh': STAR, 'time': 0.06, 'fit_volume': True, 'position': [0, 0, 0.03]}],
            'control': {**block['control'], 'method': method}}
    return Simulation(scene_from_dict(data))


def test_every_tested_range_lies_inside_the_accepted_range():
    assert len(TESTED) >= 15
    for (section, key), spec in TESTED.items():
        lo, hi = spec.tested
        assert lo <= hi and (spec.low is None or lo >= spec.low) and (spec.high is None or hi <= spec.high), key


@settings(max_examples=40, deadline=None, derandomize=True)
@example(p=REGRESSION, method='blend')
@given(p=PARAMS, method=st.sampled_from(METHODS))
def test_random_parameters_in_the_tested_ranges_stay_finite_inside_and_bounded(p, method):
    assume(not (method == 'reference' and p['top.alpha'] == 1.0))  # no shape matching to steer: refused, tested
    sim = build(p, method)
    mass = float(sim.model.mass.sum())
    budget = mass * 9.81 * 0.09 + 0.5 * mass * p['control.speed'] ** 2  # the drop, plus the steering speed
    top = 0.0
    for _ in range(int(round(0.08 / sim.dt))):
        frame = sim.step()  # raises UnstableError on a non-finite, too fast or escaped particle
        top = max(top, kinetic_energy(sim.model.mass, sim.state.v))
    assert np.isfinite(frame.positions).all()
    assert (frame.positions >= [-0.2 - 1e-6, -0.2 - 1e-6, -1e-6]).all()
    assert (frame.positions <= [0.2 + 1e-6, 0.2 + 1e-6, 0.3 + 1e-6]).all()
    assert top < 2.0 * budget
