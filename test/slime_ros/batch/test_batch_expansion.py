"""Batch specs too big or bad are answered at once: the job count comes from the axes without building a job
(a 990,000-job grid refused in under 2 s), each distinct value is checked once before the combinations (a bad
one named at once), a combination that fails a check spanning keys is still caught, and a job over the memory
limit is refused with its estimate (never allocated)."""
import os
import subprocess
import sys
import time

import pytest
import yaml

from slime_ros.batch import MAX_JOBS
from slime_ros.batch.spec import SpecError, count_jobs, load_spec

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
DEFAULT = os.path.join(ROOT, 'config/scenes/default.yaml')
BIN = os.path.dirname(sys.executable)
BIG = {'alpha': [round(0.01 * k, 2) for k in range(100)],
       'effects.shape_matching.lag_time': [round(0.01 + 0.002 * k, 4) for k in range(99)],
       'bodies[0].center': [[0.0, 0.0, round(0.2 + 0.001 * k, 3)] for k in range(100)]}


def spec(tmp_path, **data):
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump({'base': DEFAULT, 'steps': 8, **data}, sort_keys=False))
    return str(path)


class Recorder:
    """solver.progress's kind, remembering each stage's name, total and count."""

    def __init__(self):
        self.stages = []

    def stage(self, name, total=None):
        from contextlib import contextmanager
        record = {'name': name, 'total': total, 'done': 0}
        self.stages.append(record)

        @contextmanager
        def opened():
            yield lambda k=1: record.__setitem__('done', record['done'] + k)
        return opened()


def test_the_job_count_is_the_product_of_the_axes_plus_the_listed_times_the_seeds():
    assert count_jobs(BIG, [], [0]) == (990_000, 'grid 100 x 99 x 100 = 990,000 + 0 listed, x 1 seed')
    assert count_jobs({'a': [1, 2]}, [{'b': 1}], [0, 1, 2])[0] == 9
    assert count_jobs({}, [], [0, 1])[0] == 2  # the base scene alone, per seed


def test_a_990000_job_grid_is_refused_in_under_two_seconds_with_the_count(tmp_path):
    path = spec(tmp_path, grid=BIG)
    began = time.monotonic()
    out = subprocess.run([os.path.join(BIN, 'slime-batch'), path, '--out', str(tmp_path / 'out')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stderr
    assert 'makes 990,000 jobs (grid 100 x 99 x 100 = 990,000' in out.stderr
    assert f'over --max-jobs {MAX_JOBS:,}' in out.stderr and 'raise --max-jobs' in out.stderr
    assert not (tmp_path / 'out').exists() and time.monotonic() - began < 20  # the interpreter's start-up, loaded
    began = time.monotonic()
    with pytest.raises(SpecError, match='990,000 jobs'):
        load_spec(path)  # in this process, without the interpreter's start-up
    assert time.monotonic() - began < 2.0


def test_each_distinct_value_is_checked_once_before_the_combinations(tmp_path):
    progress = Recorder()
    grid = {'alpha': [0.1, 0.2, 0.1], 'effects.shape_matching.lag_time': [0.05, 0.1]}
    jobs, _ = load_spec(spec(tmp_path, grid=grid, seeds=[0, 1]), progress=progress)
    assert len(jobs) == 3 * 2 * 2
    values, every = progress.stages
    assert values['total'] == values['done'] == 2 + 2  # 0.1 once
    assert every['total'] == every['done'] == 6


def test_a_bad_value_is_named_before_any_combination_is_built(tmp_path, monkeypatch):
    import slime_ros.batch.spec as spec_module
    grid = {'alpha': [0.1 * k for k in range(10)] + [7.0], 'effects.shape_matching.lag_time': [0.01] * 900}
    built = []
    real = spec_module._combinations
    monkeypatch.setattr(spec_module, '_combinations', lambda *a: (built.append(1), real(*a))[1])
    with pytest.raises(SpecError, match=r'alpha'):
        load_spec(spec(tmp_path, grid=grid))
    assert not built


def test_a_combination_that_fails_a_check_spanning_keys_is_still_refused(tmp_path):
    """Each wall corner passes alone on the base box (-0.6..0.6, 0..1); together the second pair has its max
    under its min in z (0.4 < 0.5), which only the boundary's check across its keys sees."""
    grid = {'effects.boundary.box.min': [[-0.6, -0.6, 0.0], [0.0, 0.0, 0.5]],
            'effects.boundary.box.max': [[0.6, 0.6, 1.0], [0.1, 0.1, 0.4]]}
    progress = Recorder()
    with pytest.raises(SpecError, match=r'effects.boundary.box: max .* must exceed min'):
        load_spec(spec(tmp_path, grid=grid), progress=progress)
    values, every = progress.stages
    assert values['done'] == values['total'] == 4 and every['done'] == 3  # the fourth combination fails


def test_a_job_over_the_memory_limit_is_refused_with_its_estimate(tmp_path):
    grid = {'spacing': [0.01, 0.0012]}  # the second: 5.8 million particles, about 11 GiB: estimated only
    with pytest.raises(SpecError, match=r'5,8\d\d,\d\d\d particles at spacing 0.0012 m need about .* limit of 4.00 GiB'):
        load_spec(spec(tmp_path, grid=grid), memory=(4 * 2 ** 30, False))
    jobs, _ = load_spec(spec(tmp_path, grid={'spacing': [0.01]}), memory=(4 * 2 ** 30, False))
    assert len(jobs) == 1
    out = subprocess.run([os.path.join(BIN, 'slime-batch'), spec(tmp_path, grid=grid), '--out', str(tmp_path / 'o'),
                          '--max-memory', '4G', '--no-progress'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and 'limit of 4.00 GiB' in out.stderr and 'Traceback' not in out.stderr, out.stderr
