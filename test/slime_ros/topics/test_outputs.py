"""publish_rate: which frames carry a cloud, whatever the step (StepOutputs.cloud_due); status lines of events."""
import json

import numpy as np
import pytest

from slime_ros.topics.outputs import StepOutputs
from solver.frame import Frame, KeyframeReached


def clouds(rate, dt, seconds):
    outputs = StepOutputs(publish_rate=rate)
    points = np.zeros((2, 3), np.float32)
    steps = []
    for k in range(1, round(seconds / dt) + 1):
        frame = Frame(k, k * dt, points, points, {'speed': np.zeros(2, np.float32), 'body': np.zeros(2, np.uint32)})
        keys = [key for key, _ in outputs.messages(frame, outputs.cloud_due(frame))]
        assert 'clock' in keys and 'kinetic_energy' in keys  # every frame
        if 'points' in keys:
            steps.append(k)
    return steps


def test_rate_zero_is_every_step_and_a_rate_above_the_step_rate_too():
    assert clouds(0.0, 0.002, 0.1) == list(range(1, 51))
    assert clouds(1000.0, 0.002, 0.1) == list(range(1, 51))


@pytest.mark.parametrize('rate, dt', [(25.0, 1 / 60), (100.0, 0.002), (7.0, 0.0166667)])
def test_a_rate_gives_that_many_clouds_a_second_evenly(rate, dt):
    steps = clouds(rate, dt, 3.0)
    assert abs(len(steps) - 3.0 * rate) <= 1
    gaps = np.diff(steps) * dt
    assert gaps.min() >= 1 / rate - dt - 1e-9 and gaps.max() <= 1 / rate + dt + 1e-9


def test_an_event_that_names_its_own_step_keeps_it_in_its_status_line():
    # a keyframe is reached at the step of its target time, which can lie before the frame that reports it
    outputs = StepOutputs(publish_rate=0.0)
    points = np.zeros((2, 3), np.float32)
    hit = KeyframeReached('star', 20, 0.04, 0.0075, 0.5, 0.008, 0.55)
    frame = Frame(21, 0.042, points, points, {'speed': np.zeros(2, np.float32), 'body': np.zeros(2, np.uint32)},
                  events=(hit,))
    lines = [json.loads(msg.data) for key, msg in outputs.messages(frame) if key == 'status']
    assert [line['event'] for line in lines] == ['keyframe_reached']
    assert lines[0]['step'] == 20 and lines[0]['time'] == 0.04 and lines[0]['keyframe'] == 'star'
