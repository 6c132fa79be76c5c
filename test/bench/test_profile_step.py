"""The step profile: it times every kernel the default scene's step runs, and its rows add up."""
import csv
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', '..', 'bench'))
import profile_step  # noqa: E402


def test_the_profile_lists_each_kernel_of_the_step_and_adds_up(tmp_path):
    out = tmp_path / 'profile.csv'
    rows = profile_step.main(['--particles', '600', '--untimed', '3', '--repeats', '2', '--csv', str(out)])
    names = [r['kernel'] for r in rows]
    for part in ('neighbors: query', 'sph density', 'sph forces', 'sm clusters: query', 'sm solve clusters',
                 'sm goal velocity', 'keyframe control', 'integrate', 'boundary', 'health check'):
        assert part in names
    *kernels, total = rows
    assert total['kernel'] == 'total'
    assert total['ms_per_step'] == pytest.approx(sum(r['ms_per_step'] for r in kernels))
    assert all(r['ms_per_call'] > 0 for r in kernels)
    refresh = next(r for r in rows if r['kernel'] == 'sm clusters: query')['calls_per_step']
    assert refresh == pytest.approx(1 / 5)  # the default scene rebuilds clusters every 5 steps
    with open(out) as f:
        assert [r['kernel'] for r in csv.DictReader(f)] == names
