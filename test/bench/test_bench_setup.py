"""bench/bench_setup.py end to end at a small size, comparing this tree with itself: every measure taken in
each run, the particles those of the spacing asked, and the same digest of the stepped positions from both
(separate processes stepping the same code alike is what lets the digest tell two trees apart)."""
import csv
import importlib.util
import os
import subprocess
import sys

import pytest

SPEC = importlib.util.spec_from_file_location('bench_setup', os.path.join('bench', 'bench_setup.py'))
bench_setup = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(bench_setup)


@pytest.mark.slow
def test_the_benchmark_measures_every_stage_and_a_tree_steps_like_itself(tmp_path):
    out = tmp_path / 'setup.csv'
    run = subprocess.run([sys.executable, 'bench/bench_setup.py', '--trees', '.', '.', '--count', '2000',
                          '--repeats', '1', '--steps', '3', '--loads', 'quiet', '--csv', str(out)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 2 and {r['load'] for r in rows} == {'quiet'}
    assert all(float(r[m]) > 0 for r in rows for m in bench_setup.MEASURES)
    assert all(abs(int(r['particles']) - 2000) < 400 for r in rows)
    assert rows[0]['digest'] == rows[1]['digest'] and len(rows[0]['digest']) == 12
    assert 'ratio' in run.stdout
