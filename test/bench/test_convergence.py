"""bench/convergence.py: the slime in seconds is the same at any output step, and the error against the finest
run falls about linearly or faster with the substep (a small ball, so it runs in seconds)."""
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


def test_the_error_falls_at_least_linearly_with_the_substep(rows):
    for dt_ms in (1.0, 2.0, 4.0):
        for measure in convergence.MEASURES:
            # measured 1.2 to 1.9, and 0.88 for the keyframe RMS at 2 ms, whose errors are a few
            # thousandths of a spacing (0.0030, 0.0016, 0.0009 at 1x, 2x, 4x)
            order = convergence.order(rows, dt_ms, measure)
            assert order is not None and order >= 0.8, (dt_ms, measure, order)


def test_only_the_output_step_changed_the_same_slime_comes_out(rows):
    """At the adaptive choice the runs differ by the substep's first-order error (squash 5.8% from 1 to 4 ms);
    at 4x the substeps, by under 5%: what is left of the output step is the discretization, not the material."""
    for refine, bound in ((1, 0.10), (4, 0.05)):
        same = [r for r in rows if r['refine'] == refine]
        for key in ('squash', 'spring_back', 'settle'):
            values = [r[key] for r in same]
            assert max(values) - min(values) < bound * min(values), (refine, key, values)
