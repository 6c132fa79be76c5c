"""When the step waits for a keyframe's job in the mesh worker (solver.keyframes.deadline)."""
from solver.keyframes.deadline import FLOOR, SHARE, due

DT = 0.002


def test_a_job_is_due_once_under_half_the_time_it_was_sent_ahead_is_left():
    asked, target = 1.0, 2.0  # sent a simulated second ahead
    assert not due(target, asked, 1.0, DT)
    assert not due(target, asked, target - SHARE * 1.0 - DT, DT)
    assert due(target, asked, target - SHARE * 1.0 + DT, DT)
    assert due(target, asked, target, DT)


def test_the_last_step_before_the_target_always_waits_however_soon_the_keyframe_was_due():
    for ahead in (DT, 2 * DT, 10 * DT, 1.0):
        assert due(1.0 + ahead, 1.0, 1.0 + ahead - DT, DT)  # one step left
        assert due(1.0 + ahead, 1.0, 1.0 + ahead - 0.5 * FLOOR * DT, DT)
    assert not due(3.0, 1.0, 1.0 + 3 * DT, DT)
