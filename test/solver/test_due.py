"""Due: the frames a rate of simulated time falls on, whatever the step."""
import numpy as np
import pytest

from solver.due import Due


@pytest.mark.parametrize('rate,dt', [(10.0, 1 / 60), (7.0, 1 / 60), (60.0, 1 / 60), (3.0, 0.004), (25.0, 0.01)])
def test_due_falls_once_in_each_period_of_simulated_time(rate, dt):
    due = Due(rate)
    steps = [k for k in range(1, round(2.0 / dt) + 1) if due(k * dt)]
    assert abs(len(steps) - 2.0 * rate) <= 1  # over 2 s
    period = 1.0 / (rate * dt)  # steps between two: the period, rounded either way
    assert set(np.diff(steps[1:])) <= {int(np.floor(period + 1e-9)), int(np.ceil(period - 1e-9))}  # the first
    # is the period's start the run began in, step 1
    assert not Due(0.0)(0.5)
