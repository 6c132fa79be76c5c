"""Thread count and OpenMP spinning, on a quiet machine and beside one busy process.

    .venv/bin/python bench/bench_threads.py [--sizes 1000 2500 10000] [--steps 150] [--csv bench/results/threads.csv]

The default scene's ball resized to each count runs --steps output steps in
a fresh process per setting (libgomp reads its settings when it loads):
one thread; two as libgomp has them (waiting threads spin); two spinning
less (GOMP_SPINCOUNT=3000); two sleeping at once (OMP_WAIT_POLICY=PASSIVE);
and solver/threads.py's Tuner, which measures one and two threads as it
goes and keeps the faster (its trial steps included). Each
setting runs quiet and again beside `yes > /dev/null`, started by this
script. The figure is wall time over all substeps taken, in ms, so settings
compare on the same work. A benchmark, not a test: compare within one run."""
import argparse
import json
import os
import subprocess
import sys

import table
from bench_step import ROOT

SETTINGS = {  # name -> (environment, tuned)
    '1 thread': ({'NUMBA_NUM_THREADS': '1'}, False),
    '2 threads': ({'NUMBA_NUM_THREADS': '2'}, False),
    '2 threads, GOMP_SPINCOUNT=3000': ({'NUMBA_NUM_THREADS': '2', 'GOMP_SPINCOUNT': '3000'}, False),
    '2 threads, OMP_WAIT_POLICY=PASSIVE': ({'NUMBA_NUM_THREADS': '2', 'OMP_WAIT_POLICY': 'PASSIVE'}, False),
    'Tuner (sim_node, slime-sim)': ({'NUMBA_NUM_THREADS': '2'}, True),
}


def child(particles, steps, tuned):
    """Run in a fresh process: ms per substep over `steps` steps of slime-sim's loop, after three untimed ones
    (the first pairs the keyframe in the step)."""
    from bench_step import resized
    from slime_ros.offline.runner import run
    sim = resized(os.path.join(ROOT, 'config/scenes/default.yaml'), particles)
    sim.warm_up()
    for _ in range(3):
        sim.step()
    summary, _, _ = run(sim, steps, save_every=steps, progress=False, tune_threads=tuned)
    substeps = summary['substeps']['mean'] * summary['steps']
    print(json.dumps({'ms_per_substep': 1e3 * summary['wall_seconds'] / substeps,
                      'used': summary['steps_by_thread_count'] if tuned else None}))


def measure(particles, steps, setting):
    env, tuned = SETTINGS[setting]
    env = {**{k: v for k, v in os.environ.items() if k not in ('GOMP_SPINCOUNT', 'OMP_WAIT_POLICY')}, **env}
    out = subprocess.run([sys.executable, __file__, '--one', str(particles), '--steps', str(steps)]
                         + (['--tuned'] if tuned else []), env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--sizes', type=int, nargs='+', default=[1000, 2500, 10000])
    p.add_argument('--steps', type=int, default=150)
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/threads.csv'))
    p.add_argument('--one', type=int, help=argparse.SUPPRESS)
    p.add_argument('--tuned', action='store_true', help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:
        return child(args.one, args.steps, args.tuned)
    rows = []
    for load in ('quiet', 'busy'):
        busy = subprocess.Popen(['yes'], stdout=subprocess.DEVNULL) if load == 'busy' else None
        try:
            for n in args.sizes:
                for setting in SETTINGS:
                    got = measure(n, args.steps, setting)
                    rows.append({'load': load, 'particles': n, 'setting': setting,
                                 'ms_per_substep': got['ms_per_substep'],
                                 'steps_at_1_thread': (got['used'] or {}).get('1', '')})
                    print(f"{load:6s}{n:8d}  {setting:36s}{got['ms_per_substep']:8.3f} ms/substep", flush=True)
        finally:
            if busy:
                busy.kill()
                busy.wait()
    table.write_csv(rows, args.csv)
    return rows


if __name__ == '__main__':
    main()
