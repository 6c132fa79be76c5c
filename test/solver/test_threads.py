"""The thread Tuner keeps whichever count makes the faster steps and follows a load that comes and goes."""
import numba
import pytest

from solver.threads import RECHECK, Tuner


def drive(tuner, cost, steps):
    """Take `steps` steps whose cost per substep is cost(threads); returns the counts chosen."""
    chosen = []
    for _ in range(steps):
        count = tuner.choose()
        chosen.append(count)
        tuner.record(cost(count) * 10, substeps=10)
    return chosen


@pytest.fixture
def restore_threads():
    before = numba.get_num_threads()
    yield
    numba.set_num_threads(before)


def test_it_keeps_the_faster_count_and_measures_both_only_now_and_then(restore_threads):
    tuner = Tuner(most=2, every=50, trials=4)
    quiet = {1: 1.05, 2: 1.0}.get  # two threads a little faster: trials cheap enough to repeat every 50
    chosen = drive(tuner, quiet, 1 + 8 + 50 + 8 + 1)
    assert chosen[:9] == [2, 1, 2, 2, 1, 2, 1, 1, 2]  # the first step, then both measured in Thue-Morse order
    assert chosen[9:59] == [2] * 50 and chosen[59:67] == chosen[1:9]  # and again after every 50
    assert chosen[-1] == 2 and numba.get_num_threads() == 2 and tuner.used == {1: 8, 2: 60}


def test_a_load_that_comes_and_goes_is_followed_within_every_steps(restore_threads):
    tuner = Tuner(most=2, every=20, trials=2)
    drive(tuner, {1: 1.1, 2: 1.0}.get, 30)
    assert tuner.best == 2
    busy = drive(tuner, {1: 1.1, 2: 1.2}.get, 25)  # a busy process arrives: two threads now slower
    assert tuner.best == 1 and busy[-1] == 1
    drive(tuner, {1: 1.1, 2: 1.0}.get, 25)  # and leaves
    assert tuner.best == 2


def test_a_forced_count_is_used_but_not_measured(restore_threads):
    tuner = Tuner(most=2, every=100, trials=1)
    drive(tuner, {1: 2.0, 2: 1.0}.get, 2)  # the first step, and one thread measured
    assert tuner.choose(forced=2) == 2 and numba.get_num_threads() == 2
    tuner.record(1000.0)  # a slow step at a forced count is not a measurement of that count
    drive(tuner, {1: 2.0, 2: 1.0}.get, 1)  # two threads measured
    assert tuner.best == 2 and tuner.used == {1: 1, 2: 3}


def test_one_core_has_nothing_to_choose(restore_threads):
    tuner = Tuner(most=1)
    assert set(drive(tuner, lambda c: 1.0, 10)) == {1}


def test_a_run_whose_steps_grow_dearer_is_still_judged_fairly(restore_threads):
    """A step's cost changes as the body falls and lands: with both counts measured in turn, one thread
    measured early (cheap steps) does not beat two threads measured later."""
    tuner = Tuner(most=2, every=100, trials=4)
    tuner.choose()
    tuner.record(1000.0)  # the first step is not measured (it may pair a keyframe)
    for step in range(8):
        count = tuner.choose()
        phase = 1.0 + step  # each step dearer than the last, by far more than a real run's
        tuner.record(phase * {1: 1.0, 2: 0.8}[count])
    assert tuner.best == 2


def test_a_load_that_doubles_the_kept_counts_cost_is_measured_again_at_once(restore_threads):
    tuner = Tuner(most=2, every=1000, trials=2)
    drive(tuner, {1: 2.0, 2: 1.0}.get, 10)
    assert tuner.best == 2
    busy = drive(tuner, {1: 2.0, 2: 5.0}.get, 12)  # long before `every` steps
    assert tuner.best == 1 and busy[-3:] == [1, 1, 1]


def test_a_far_slower_count_is_tried_less_often(restore_threads):
    """Trials of a count 8 times slower would cost 2 x 7 / 100 = 14% at one measurement per 100 steps: they
    come at most every 2 x 7 / 0.02 = 700 steps instead (2%), once the start's check is done."""
    tuner = Tuner(most=2, every=100, trials=2)
    start = 1 + 4 + RECHECK + 4
    chosen = drive(tuner, {1: 1.0, 2: 8.0}.get, start + 700 + 4)
    assert chosen[start:start + 700] == [1] * 700 and chosen[start + 700:] == [1, 2, 2, 1]


def test_one_thread_kept_at_the_start_is_measured_again_soon_and_all_again_win_after_a_transient(restore_threads):
    """Two threads slowed during the first trials only (a start-up transient beside them): one thread is kept
    for RECHECK steps, then both are measured again and two win; a start that keeps all threads has no
    early check."""
    tuner = Tuner(most=2, every=100, trials=2)
    transient = drive(tuner, {1: 1.0, 2: 3.0}.get, 1 + 4)
    assert transient[1:] == [1, 2, 2, 1] and tuner.best == 1
    after = drive(tuner, {1: 1.0, 2: 0.6}.get, RECHECK + 4 + 100)
    assert after[:RECHECK] == [1] * RECHECK and after[RECHECK:RECHECK + 4] == [1, 2, 2, 1]
    assert tuner.best == 2 and after[RECHECK + 4:] == [2] * 100
    quiet = Tuner(most=2, every=100, trials=2)
    assert drive(quiet, {1: 1.0, 2: 0.6}.get, 1 + 4 + 100)[5:] == [2] * 100
