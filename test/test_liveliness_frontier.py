"""scripts/liveliness_frontier.py: the shape family's worst on time per case and dial beside the paper's variants,
in its table and figure, read from the family.csv scripts/shape_family.py writes."""
import os
import subprocess
import sys

import pytest

sys.path[:0] = [os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), d) for d in ('scripts',
                                                                                                        'bench')]
import liveliness_frontier  # noqa: E402
import table  # noqa: E402


def family_csv(folder):
    rows = [('box 4:1 standing', 'alone', 0.0, 0.12, ''), ('box 1:4 lying', 'alone', 0.0, 0.07, ''),
            ('box 4:1 standing', 'second', 0.0, 2.5, 'yes'), ('box 1:4 lying', 'second', 0.0, 0.14, ''),
            ('box 1:4 lying', 'alone', 0.5, 0.2, '')]
    path = os.path.join(folder, 'family.csv')
    table.write_csv([dict(shape=s, case=c, after=0.1, due=0.3, liveliness=d, start=0, rms=r, late=late)
                     for s, c, d, r, late in rows], path, echo=False)
    return path


def test_the_familys_rows_are_the_worst_on_time_per_case_and_dial(tmp_path):
    rows = liveliness_frontier.family_rows(family_csv(str(tmp_path)))
    assert [(r['case'], r['liveliness'], r['rms_worst']) for r in rows] == [
        ('alone', 0.0, 0.12), ('second', 0.0, 0.14), ('alone', 0.5, 0.2)]
    assert rows[1]['variant'] == 'family second: worst on time of 2, 1 late'
    assert liveliness_frontier.family_rows(str(tmp_path / 'none.csv')) == []


@pytest.mark.slow
def test_the_quick_frontier_shows_the_family_beside_the_star(tmp_path):
    family_csv(str(tmp_path))
    out = subprocess.run([sys.executable, 'scripts/liveliness_frontier.py', '--quick', '--dials', '0', '0.5',
                          '--out', str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert '| family alone: worst on time of 1, 0 late | 0.5 | 0.200 |' in out.stdout
    assert '| star | 0.5 |' in out.stdout
    assert os.path.getsize(tmp_path / 'frontier.png') > 10000
