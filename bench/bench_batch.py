"""slime-batch's throughput on this machine: jobs per minute with 1 and 2 local workers, and what a job costs
beyond its own run (cluster start, scheduling, building the simulation, writing its files).

    .venv/bin/python bench/bench_batch.py [--spec config/batches/dataset.yaml] [--workers 1 2]

Each setting runs the whole spec into a fresh directory through slime-batch's own runner (run_batch on
client_for's local cluster). Per job, its run is what its summary measured (the JIT warm-up plus the stepping
wall time); the overhead is the batch's wall time x workers / jobs minus that mean. Prints the table and writes
bench/results/batch.csv."""
import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import table  # noqa: E402

from slime_ros.batch.cli import client_for, run_batch  # noqa: E402  (imports no numba: see slime_ros/batch/cli.py)


def measure(spec, workers):
    from slime_ros.batch.spec import load_spec
    jobs, options = load_spec(spec)
    out = tempfile.mkdtemp(prefix='bench-batch-')
    try:
        start = time.perf_counter()
        client, cluster = client_for(None, workers)
        started = time.perf_counter() - start
        try:
            records = run_batch(jobs, options, out, client, progress=False)
        finally:
            client.close()
            cluster.close()
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)
    own = [r['wall_seconds'] + r['warm_up_seconds'] + r['prepare_seconds'] for r in records if r.get('status') == 'ok']
    run = statistics.mean(own)
    return {'workers': workers, 'jobs': len(jobs), 'ok': len(own), 'wall_s': wall, 'cluster_start_s': started,
            'jobs_per_minute': 60.0 * len(jobs) / wall, 'run_s_per_job': run,
            'overhead_s_per_job': wall * workers / len(jobs) - run}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--spec', default=os.path.join(ROOT, 'config/batches/dataset.yaml'))
    p.add_argument('--workers', type=int, nargs='+', default=[1, 2])
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/batch.csv'))
    args = p.parse_args(argv)
    rows = [measure(args.spec, w) for w in args.workers]
    print(f"{'workers':>8s} {'jobs':>5s} {'wall s':>8s} {'jobs/min':>9s} {'run s/job':>10s} {'overhead s/job':>15s}")
    for r in rows:
        print(f"{r['workers']:8d} {r['jobs']:5d} {r['wall_s']:8.1f} {r['jobs_per_minute']:9.2f} "
              f"{r['run_s_per_job']:10.2f} {r['overhead_s_per_job']:15.2f}")
    table.write_csv(rows, args.csv)
    return rows


if __name__ == '__main__':
    main()
