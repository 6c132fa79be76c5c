"""bench/bench_make_run.py end to end, this tree against itself: each run is the Makefile's `make run`, its
summary's figures in the CSV (the first step's set-up taken before the clock in this tree), and the busy
load a `yes` process that lives exactly as long as its block."""
import csv
import os
import subprocess
import sys

import pytest

sys.path.insert(0, os.path.abspath('bench'))
from busy import beside  # noqa: E402


def children_named(name):
    """Our living child processes running `name` (from /proc: no procps needed)."""
    found = []
    for entry in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{entry}/stat', encoding='utf-8') as f:
                stat = f.read()
        except (FileNotFoundError, ProcessLookupError):  # it ended while we looked
            continue
        comm, rest = stat[stat.index('(') + 1:stat.rindex(')')], stat[stat.rindex(')') + 2:].split()
        if comm == name and int(rest[1]) == os.getpid() and rest[0] != 'Z':
            found.append(entry)
    return found


def test_the_busy_load_is_one_yes_for_the_block_and_none_after_it():
    with beside('quiet'):
        assert children_named('yes') == []
    with beside('busy'):
        assert len(children_named('yes')) == 1
    assert children_named('yes') == []


@pytest.mark.slow
def test_the_benchmark_times_make_run_in_turns_from_its_summary(tmp_path):
    out = tmp_path / 'make_run.csv'
    run = subprocess.run([sys.executable, 'bench/bench_make_run.py', '--trees', '.', '.', '--repeats', '1',
                          '--loads', 'quiet', '--csv', str(out)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 2 and {r['load'] for r in rows} == {'quiet'}
    for r in rows:
        assert 0.0 < float(r['simulated_seconds_per_wall_second']) < 10.0
        assert float(r['step_seconds']) > 0 and float(r['views_seconds']) > 0 and float(r['output_seconds']) > 0
        assert float(r['prepare_seconds']) > 0  # this tree pairs the star before the clock
        assert float(r['wall_seconds']) > float(r['step_seconds'])
    assert 'ratio' in run.stdout
