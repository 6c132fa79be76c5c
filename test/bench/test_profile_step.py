"""The step profile times every kernel a real step calls, as often as the step calls it.

Every @njit kernel of the solver's modules is wrapped with a call counter
(after the warm-up, so the compiled kernels calling each other are not
touched); ten real steps give how often a step calls each, and one call of
each profile row, weighted by the row's calls per step, must give the same
counts. A kernel added to the step but not to the profile, or a wrong
calls-per-step, fails here."""
import collections
import importlib
import os
import sys

import pytest
from numba.core.registry import CPUDispatcher

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', '..', 'bench'))
import profile_step  # noqa: E402
from bench_step import resized  # noqa: E402

MODULES = ['solver.simulation', 'solver.neighbors', 'solver.health', 'solver.metrics', 'solver.rotation',
           'solver.effects.gravity', 'solver.effects.sph', 'solver.effects.shape_matching',
           'solver.effects.boundary', 'solver.keyframes.control', 'solver.keyframes.bounds']


def count_kernel_calls(monkeypatch):
    calls = collections.Counter()
    for name in MODULES:
        module = importlib.import_module(name)
        for attr, value in list(vars(module).items()):
            if isinstance(value, CPUDispatcher):  # its own kernels and the ones it imports by name
                def counted(*args, _f=value, _key=f'{value.py_func.__module__}.{value.py_func.__name__}'):
                    calls[_key] += 1
                    return _f(*args)
                monkeypatch.setattr(module, attr, counted)
    return calls


@pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
def test_the_profile_rows_call_each_kernel_as_often_as_a_step_does(monkeypatch, integrator):
    sim = resized(None, 600, integrator)  # each integrator's default scene
    for _ in range(3):  # compiled, and past the first step's pairing
        sim.step()
    steps = 10  # one Chamfer (chamfer_every 10); clusters rebuilt every step (refresh_time 10 ms < 1/60 s)
    assert all(k % sim.scene.reorder_every for k in range(sim.state.step, sim.state.step + steps))  # no reorder
    calls = count_kernel_calls(monkeypatch)
    substeps = sum(sim.step().substeps for _ in range(steps)) / steps
    measured = {k: n / steps for k, n in calls.items()}
    expected = collections.Counter()
    for name, per_step, call in profile_step.kernels(sim, substeps):
        calls.clear()
        call()
        for kernel, n in calls.items():
            expected[kernel] += n * per_step
    assert set(measured) == set(expected)
    for kernel, rate in measured.items():
        if kernel == 'solver.neighbors._query':  # also run again when a table grows (doubling, rarely)
            assert expected[kernel] <= rate <= expected[kernel] + 2 / steps, kernel
        else:
            assert expected[kernel] == pytest.approx(rate), kernel


def test_the_profile_table_and_csv_list_the_same_rows(tmp_path):
    out = tmp_path / 'profile.csv'
    rows = profile_step.main(['--particles', '600', '--untimed', '3', '--repeats', '2', '--csv', str(out)])
    import csv
    with open(out) as f:
        assert [r['kernel'] for r in csv.DictReader(f)] == [r['kernel'] for r in rows]
    assert rows[-1]['kernel'] == 'total' and all(r['ms_per_call'] > 0 for r in rows)
