"""slime-batch: run a sweep or a data set of scenes on Dask, on this machine or a cluster.

    slime-batch SPEC.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--max-jobs N] [--max-memory M]

The spec's job count comes from its axes first: over --max-jobs it is
refused at once. Every job of the spec (slime_ros/batch/spec.py) is then
checked, with a progress bar, each one's memory estimate against
--max-memory and (on a local cluster) the memory this machine has; then the
jobs not yet finished go to Dask: an embedded distributed.LocalCluster (N
worker processes, default one per core, one thread and one numba thread
each), or with --scheduler the cluster at ADDRESS (`dask scheduler` and
`dask worker --nthreads 1` on other machines, this package installed there;
the spec's meshes must be readable at the same paths there). Each job
writes DIR/<job id>/ (summary.json, trajectory.npz, and the MCAP and rerun
files when the spec asks), atomically; a failed job is recorded in
DIR/<job id>/error.json and the sweep goes on; the same command again skips
finished jobs. At the end DIR/table.csv holds every job's settings and
summary figures. Exit status: 0, or 1 if a job failed or went unstable, 2
for a bad spec."""
import argparse
import csv
import os
import sys

from tqdm import tqdm

from slime_ros.batch import MAX_JOBS

# Nothing here imports numba at module level: a local worker process re-imports the main module (this one, or a
# script that imports it) when it spawns, before its environment (NUMBA_NUM_THREADS=1) is applied.

COLUMNS = ['job', 'seed', 'status', 'particles', 'steps', 'simulated_seconds', 'wall_seconds',
           'simulated_seconds_per_wall_second', 'max_speed', 'final_kinetic_energy', 'error']


def parse_args(argv):
    p = argparse.ArgumentParser(prog='slime-batch', description=__doc__.splitlines()[0])
    p.add_argument('spec', help='batch spec (YAML), e.g. config/batches/dataset.yaml')
    p.add_argument('--out', required=True, help='output directory (one subdirectory per job, and table.csv)')
    p.add_argument('--scheduler', help='address of a running Dask scheduler (default: a local cluster)')
    p.add_argument('--workers', type=int, default=os.cpu_count(), help='local worker processes (default: cores)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--max-jobs', type=int, default=MAX_JOBS,
                   help=f'refuse a spec that makes more jobs than this, before building any (default {MAX_JOBS:,})')
    p.add_argument('--max-memory', type=_memory,
                   help="refuse a spec with a job whose estimated memory is over this (e.g. 8G; default: the "
                        "memory this machine has available, for a local cluster; none for --scheduler's)")
    args = p.parse_args(argv)
    if args.workers < 1:
        p.error('--workers must be at least 1')
    if args.max_jobs < 1:
        p.error('--max-jobs must be at least 1')
    return args


def _memory(text):
    from slime_ros.offline.runner import memory_argument  # here, not at the top: it imports numba
    return memory_argument(text)


def row(record):
    """A table row from a job's summary or error record: its settings as columns, then the figures."""
    out = {key: record.get(key) for key in COLUMNS}
    out.update({f'set {k}': v for k, v in record.get('settings', {}).items()})
    for hit in record.get('keyframes', {}).get('reached', []):
        out[f"rms_spacings {hit['keyframe']}"] = hit['rms_spacings']
    return out


def write_table(path, records):
    """table.csv, written to a temporary file and renamed into place."""
    rows = [row(r) for r in records]
    columns = list(dict.fromkeys(k for r in rows for k in r))
    tmp = f'{path}.tmp'
    with open(tmp, 'w', newline='', encoding='utf-8') as f:
        w = csv.DictWriter(f, columns)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def client_for(scheduler, workers):
    """(client, cluster): the cluster at `scheduler`, or a local one of `workers` processes with one thread
    and one numba thread each (cluster None for a remote one; close both when done). The local workers get
    their environment (NUMBA_NUM_THREADS=1 and distributed's usual pre-spawn variables) through `env`, never
    through this process's: a changed NUMBA_NUM_THREADS here breaks every later numba compile in it."""
    import dask
    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler), None
    env = {**{k: str(v) for k, v in (dask.config.get('distributed.nanny.pre-spawn-environ') or {}).items()},
           'NUMBA_NUM_THREADS': '1'}
    with dask.config.set({'distributed.nanny.pre-spawn-environ': {}}):  # it would be set in this process
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               env=env)
    return Client(cluster), cluster


def run_batch(jobs, options, out, client, progress=True):
    """Submit the jobs not finished, wait for all; returns every job's record in the spec's order."""
    from distributed import as_completed

    from slime_ros.batch.job import clean_temporaries, finished, read, record_failure, run_job
    os.makedirs(out, exist_ok=True)
    todo = [job for job in jobs if not finished(out, job.id)]
    futures = {client.submit(run_job, job, os.path.abspath(out), options, key=f'slime-{job.id}', pure=False): job
               for job in todo}
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc='jobs', unit='job', disable=not progress)
    for future in as_completed(futures):
        try:
            record = future.result()
        except Exception as exc:  # the task itself was lost (e.g. its workers kept dying): recorded here
            record = record_failure(out, futures[future], exc)
        bar.update(1)
        if record.get('status') != 'ok':
            bar.write(f"job {record['job']} {record['status']}: {record.get('error') or 'see its summary'}")
    bar.close()
    clean_temporaries(out, [job.id for job in jobs])  # every attempt is over: what killed ones left goes
    return [read(out, job.id) for job in jobs]


def main(argv=None):
    from slime_ros.batch.spec import SpecError, load_spec
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from slime_ros.offline.progress_bars import Bars
    local = not args.scheduler
    memory = (args.max_memory, local) if local or args.max_memory else None
    try:
        jobs, options = load_spec(args.spec, args.max_jobs, memory, Bars(not args.no_progress))
    except (SpecError, OSError) as exc:
        print(f'slime-batch: {exc}', file=sys.stderr)
        return 2
    client, cluster = client_for(args.scheduler, args.workers)
    try:
        records = run_batch(jobs, options, args.out, client, progress=not args.no_progress)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_table(os.path.join(args.out, 'table.csv'), records)
    bad = [r for r in records if r.get('status') != 'ok']
    print(f'slime-batch: {len(records) - len(bad)} of {len(records)} jobs ok; table: '
          f"{os.path.join(args.out, 'table.csv')}")
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
