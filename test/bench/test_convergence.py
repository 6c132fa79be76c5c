"""bench/convergence.py: the slime in seconds is the same at any output step, the error against the finest
run falls about linearly or faster with the substep, under both integrators, and the sweeps integrator is the
closer of the two at a given substep (a small ball, so it runs in seconds)."""
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', '..', 'bench'))
import convergence  # noqa: E402


@pytest.fixture(scope='module')
def rows(tmp_path_factory):
    out = tmp_path_factory.mktemp('convergence')
    rows = convergence.main(['--quick', '--out', str(out)])
    assert (out / 'convergence.csv').stat().st_size > 0 and (out / 'convergence.png').stat().st_size > 0
    return rows


RESOLVED = 0.01  # spacings: a keyframe RMS error under this at every refinement is converged, its order noise


def test_the_error_falls_at_least_linearly_with_the_substep(rows):
    for dt_ms in (1.0, 2.0, 4.0):
        for measure in convergence.MEASURES:
            # measured 1.2 to 1.5; the keyframe RMS 0.75 to 1.27, whose errors since issue 42 fitted the
            # steering's lag to the time left are 0.002 to 0.006 spacings (a few hundredths before, order 1.1-1.5)
            order = convergence.order(rows, dt_ms, measure)
            errors = [r['keyframe_rms_error'] for r in rows if r['integrator'] == 'explicit' and r['dt_ms'] == dt_ms]
            converged = measure == 'keyframe_rms' and max(errors) < RESOLVED
            assert converged or (order is not None and order >= 0.8), (dt_ms, measure, order, errors)
    for measure in ('squash', 'spring_back', 'settle', 'shape_chamfer'):
        # sweeps at 4 ms, over substeps of 4, 2 and 1 ms: measured 1.3 to 1.9
        order = convergence.order(rows, 4.0, measure, 'sweeps')
        assert order is not None and order >= 0.8, (measure, order)


def test_sweeps_at_a_substep_are_closer_to_the_converged_slime_than_explicit_at_a_shorter_one(rows):
    """Sweeps at 1 ms substeps against explicit at the adaptive choice (1 to 1.7 ms): squash measured 0.5% off
    against 9-14%; at 4 ms, 7% against the explicit 1.7 ms's 14%."""
    explicit = [r for r in rows if r['integrator'] == 'explicit' and r['refine'] == 1]
    sweeps = [r for r in rows if r['integrator'] == 'sweeps']
    for key in ('squash', 'settle', 'shape_chamfer'):
        finest = min(sweeps, key=lambda r: r['mean_substep_ms'])
        assert finest[f'{key}_error'] < 0.5 * min(r[f'{key}_error'] for r in explicit), key
        coarsest = max(sweeps, key=lambda r: r['mean_substep_ms'])
        assert coarsest['mean_substep_ms'] > 2 * max(r['mean_substep_ms'] for r in explicit)
        assert coarsest[f'{key}_error'] < max(r[f'{key}_error'] for r in explicit), key


def test_only_the_output_step_changed_the_same_slime_comes_out(rows):
    """At the adaptive choice the runs differ by the substep's first-order error (squash 5.8% from 1 to 4 ms);
    at 4x the substeps, by under 5%: what is left of the output step is the discretization, not the material."""
    for refine, bound in ((1, 0.10), (4, 0.05)):
        same = [r for r in rows if r['integrator'] == 'explicit' and r['refine'] == refine]
        for key in ('squash', 'spring_back', 'settle'):
            values = [r[key] for r in same]
            assert max(values) - min(values) < bound * min(values), (refine, key, values)
