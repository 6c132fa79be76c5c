"""The material in seconds: old per-step keys are refused with their replacement, the lagged reference is
interpolated in time, and the drop scene file gives the same slime with only time.dt changed."""
from dataclasses import replace

import numpy as np
import pytest

from solver.effects.shape_matching import History
from solver.rates import share_of_rate, share_of_time, time_of_share
from solver.scene import load_scene, scene_from_dict
from solver.schema import Params, SceneError
from solver.simulation import Simulation

BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.1], 'radius': 0.03}]


@pytest.mark.parametrize('block, words', [
    ({'shape_matching': {'stiffness': 0.1}}, ['effects.shape_matching.stiffness', 'response_time (s): 0.0189824',
                                              'dt = 0.002']),
    ({'shape_matching': {'lag': 50}}, ['lag_time (s): 0.1 keeps lag: 50']),
    ({'shape_matching': {'damping': 1.0}, 'sph': {}}, ['damping_time (s): 0.000994']),  # at the weight 0.8
    ({'shape_matching': {'cluster_refresh': 5}}, ['refresh_time (s): 0.01']),
    ({'sph': {'viscosity': 0.1}}, ['effects.sph.viscosity', 'viscosity_rate (1/s): 52.6803']),
])
def test_an_old_per_step_key_names_the_new_one_and_the_value_that_keeps_the_material(block, words):
    data = {'spacing': 0.01, 'bodies': BALL, 'time': {'dt': 0.002}, 'effects': block,
            **({'alpha': 0.2} if len(block) == 2 else {})}
    with pytest.raises(SceneError) as err:
        scene_from_dict(data)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_the_old_pose_gain_is_refused_too():
    data = {'spacing': 0.01, 'bodies': BALL, 'time': {'dt': 0.004}, 'effects': {'gravity': {}},
            'control': {'pose_gain': 0.1}}
    with pytest.raises(SceneError, match=r'control.pose_gain: .* control.pose_time \(s\): 0.0379649'):
        scene_from_dict(data)


def test_the_converted_value_is_the_old_material_at_that_step():
    assert share_of_time(0.002, time_of_share(0.1, 0.002)) == pytest.approx(0.1, rel=1e-12)
    assert share_of_time(0.001, 0.0) == 1.0
    assert share_of_rate(0.002, 52.6803) == pytest.approx(0.1, rel=1e-5)
    # two substeps of h close what one of 2 h does: the same material at any step
    assert 1 - (1 - share_of_time(0.001, 0.02)) ** 2 == pytest.approx(share_of_time(0.002, 0.02), rel=1e-12)


def test_the_lagged_reference_is_the_shape_lag_time_before_interpolated_between_stored_steps(rng):
    rest = rng.normal(size=(7, 3)).astype(np.float32)
    path = [rest + 0.01 * k for k in range(400)]  # x at the start of step k
    for lag_steps in (50.0, 2.5, 0.4, 130.0):    # whole, fractional, under a step, over the 64 kept shapes
        history = History(rest, lag_steps)
        for step in range(300):
            history.record(step, path[step])
            back = step - lag_steps
            if back <= 0:
                expected = rest if back <= -history.every else None
            else:
                lo = int(np.floor(back / history.every)) * history.every
                w = (back - lo) / history.every
                expected = (1 - w) * path[lo] + w * path[lo + history.every]
            if expected is not None:
                assert np.allclose(history.at(step), expected, atol=1e-5), (lag_steps, step)
        assert history.slots <= 66 and history.shapes.shape[0] == history.slots


DROP = load_scene('config/scenes/drop.yaml')


def heights(dt, seconds=1.2):
    """(squash, spring-back, settle = mean over the last 0.3 s) of the drop scene at output step dt."""
    sim = Simulation(replace(DROP, time=Params(DROP.time, dt=dt)))
    h = [float(np.ptp(sim.step().positions[:, 2])) for _ in range(int(round(seconds / dt)))]
    low = int(np.argmin(h))
    return np.array([h[low], max(h[low:]), np.mean(h[-int(round(0.3 / dt)):])])


@pytest.mark.slow
def test_the_drop_scene_with_only_dt_changed_is_the_same_slime():
    """Measured against the 1 ms run: 2 ms within 3.0%, 8 ms within 4.9%, 16.7 ms within 4.5%."""
    fine = heights(0.001)
    assert np.abs(heights(0.002) / fine - 1).max() < 0.05
    for dt in (0.008, 1 / 60):
        assert np.abs(heights(dt) / fine - 1).max() < 0.10, dt
