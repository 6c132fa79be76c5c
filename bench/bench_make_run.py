"""`make run`, one source tree against another in the same run: the Makefile's own `run` target (sim_node on
the default scene, its 42 steps as fast as possible, publishing, MCAP and rerun, the surface and the depth
camera), each tree's node in turn (these machines drift by 30% over minutes), quiet and beside one busy
process (`yes > /dev/null`). Per run, from the node's summary: simulated s per wall s (what `make run`
prints), the solver's, the views' and the output's seconds, the first step's set-up taken before the clock
(null for a tree without it), the time to the first cloud and the steps by thread count.

    .venv/bin/python bench/bench_make_run.py [--trees OLD_CHECKOUT .] [--repeats 5] [--loads quiet busy]
                                             [--csv bench/results/make_run.csv]

An old tree is a checkout of another commit (git worktree add /tmp/old REV) sharing this tree's .venv: its
own packages are imported (PYTHONPATH), its scene and camera are its own. A first, untimed run per tree
fills its numba cache. Prints medians by tree and load and each tree's ratio to the first tree's."""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [HERE]

import table  # noqa: E402
from busy import beside  # noqa: E402

MEASURES = ('simulated_seconds_per_wall_second', 'step_seconds', 'views_seconds', 'output_seconds',
            'wall_seconds', 'first_cloud_seconds')


def make_run(tree):
    """One `make run` of `tree` (its packages, scene and camera) in a fresh output folder; its summary's row."""
    tree = os.path.abspath(tree)
    with tempfile.TemporaryDirectory() as out:
        run = subprocess.run(['make', '-C', ROOT, 'run', f'OUT={out}', f'SCENE={tree}/config/scenes/default.yaml',
                              f'CAMERA={tree}/config/cameras/front.yaml'],
                             env={**os.environ, 'PYTHONPATH': tree}, capture_output=True, text=True)
        if run.returncode:
            raise SystemExit(f'{tree}: make run failed:\n{run.stdout[-2000:]}\n{run.stderr[-2000:]}')
        summary = json.load(open(os.path.join(out, 'summary.json'), encoding='utf-8'))
    return {**{m: summary[m] for m in MEASURES}, 'prepare_seconds': summary.get('prepare_seconds'),
            'steps_by_thread_count': json.dumps(summary['steps_by_thread_count'], sort_keys=True)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--trees', nargs='+', default=[ROOT], help='source trees to compare (the first is the base)')
    p.add_argument('--repeats', type=int, default=5)
    p.add_argument('--loads', nargs='+', choices=('quiet', 'busy'), default=['quiet', 'busy'])
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench', 'results', 'make_run.csv'))
    args = p.parse_args(argv)
    for tree in args.trees:
        make_run(tree)  # untimed: fills the tree's numba cache
    rows = []
    for load in args.loads:
        with beside(load):
            for repeat in range(args.repeats):
                for tree in args.trees:
                    rows.append({'tree': tree, 'load': load, 'repeat': repeat, **make_run(tree)})
    table.write_csv(rows, args.csv)
    report(rows, args.trees, args.loads)
    return 0


def report(rows, trees, loads):
    """Medians by tree and load, each tree's ratio to the first's."""
    names = ('sim s/wall s', 'solver s', 'views s', 'output s', 'wall s', 'first cloud s')
    print(f"{'load':6s} {'tree':32s} " + ' '.join(f'{n:>13s}' for n in names))
    for load in loads:
        medians = {tree: {m: statistics.median(r[m] for r in rows if r['tree'] == tree and r['load'] == load)
                          for m in MEASURES} for tree in trees}
        for tree in trees:
            print(f'{load:6s} {tree[-32:]:32s} ' + ' '.join(f'{medians[tree][m]:13.3f}' for m in MEASURES))
        for tree in trees[1:]:
            print(f'{load:6s} {"ratio " + tree[-26:]:32s} '
                  + ' '.join(f'{medians[tree][m] / medians[trees[0]][m]:13.3f}' for m in MEASURES))


if __name__ == '__main__':
    sys.exit(main())
