"""bench/bench_batch.py on a tiny spec: every job runs, and the per-job overhead is the batch's wall time per
worker-slot minus the job's own run."""
import importlib.util
import os

import pytest
import yaml

SPEC = importlib.util.spec_from_file_location('bench_batch', os.path.join('bench', 'bench_batch.py'))
bench_batch = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(bench_batch)


def test_measure_runs_every_job_and_splits_its_time(tmp_path):
    spec = tmp_path / 'tiny.yaml'
    spec.write_text(yaml.safe_dump({'base': os.path.abspath('config/scenes/drop.yaml'), 'steps': 5,
                                    'grid': {'bodies[0].radius': [0.03, 0.04]}}))
    row = bench_batch.measure(str(spec), 2)
    assert row['jobs'] == row['ok'] == 2 and row['workers'] == 2
    assert row['jobs_per_minute'] == pytest.approx(60 * 2 / row['wall_s'])
    assert row['overhead_s_per_job'] == pytest.approx(row['wall_s'] * 2 / 2 - row['run_s_per_job'])
    assert 0 < row['cluster_start_s'] < row['wall_s'] and row['run_s_per_job'] > 0
