"""bench/bench_footprint.py end to end at small sizes: its runs' estimates within 20% of the peak RSS the
kernel measured (its exit status), and the CSV holding every run."""
import csv
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_the_benchmark_holds_the_estimate_within_20_percent_at_small_sizes(tmp_path):
    out = tmp_path / 'footprint.csv'
    run = subprocess.run([sys.executable, 'bench/bench_footprint.py', '--counts', '3000', '20000', '--steps', '1',
                          '--csv', str(out)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = list(csv.DictReader(out.open()))
    runs = [r for r in rows if r.get('estimate_over_peak')]
    assert [r['run'] for r in runs] == ['default, 3,000', 'default, 20,000']
    assert all(abs(float(r['estimate_over_peak']) - 1.0) <= 0.2 for r in runs)
    assert int(runs[1]['particles']) > 5 * int(runs[0]['particles'])
