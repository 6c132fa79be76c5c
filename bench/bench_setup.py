"""What setting up a run costs, one source tree against another in the same run: the default scene at about
`count` particles, each measurement in its own process, the trees taken in turns (these machines drift by
30% over minutes), quiet and beside one busy process (`yes > /dev/null`). Per run: sampling the body, the
build (Simulation(scene): the body, the keyframe's mesh fill), the JIT warm-up (kernels cached: a first,
untimed run per tree fills each tree's cache), the keyframe's fill alone (mesh_fill.sample_exact), the
pairing alone (correspondence.correspond of the ball onto the star), the first step and the median later
step; and a digest of the positions after the steps, so that two trees that step alike say so.

    .venv/bin/python bench/bench_setup.py [--trees OLD_CHECKOUT .] [--count 100000] [--repeats 3]
                                          [--steps 4] [--loads quiet busy] [--csv bench/results/setup.csv]

An old tree is a checkout of another commit (git worktree add /tmp/old REV); the tree's own solver is
imported (PYTHONPATH), the scene and meshes are this one's. Prints medians by tree and load, the ratio of
each tree's median to the first tree's, and writes every run to the CSV."""
import argparse
import hashlib
import math
import json
import os
import statistics
import subprocess
import sys
import tempfile
from dataclasses import replace

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [HERE]

import table  # noqa: E402
from busy import beside  # noqa: E402
from bench_footprint import scene_at  # noqa: E402  (the default scene at about `count` particles)

WARM_UP_SPACING = 0.01  # the default scene's: where any tree's warm-up works
MEASURES = ('sample_body', 'build', 'warm_up', 'fill_keyframe', 'correspond', 'first_step', 'step')


def measure(scene_path, steps):
    """One run's seconds by measure (imports the solver found first on the path: the tree under test)."""
    import time

    import numpy as np
    import trimesh

    from solver import bodies
    from solver.keyframes.keyframe import KeyframeError
    from solver.keyframes.correspondence import correspond
    from solver.keyframes.mesh_fill import sample_exact
    from solver.scene import load_scene
    from solver.simulation import Simulation

    import solver
    scene = load_scene(scene_path)
    out = {'source': os.path.dirname(os.path.abspath(solver.__file__))}

    def timed(name, call):
        start = time.perf_counter()
        value = call()
        out[name] = time.perf_counter() - start
        return value

    ball = timed('sample_body', lambda: bodies.sample(scene.bodies[0], scene.spacing, scene.base_dir))
    sim = timed('build', lambda: Simulation(scene))
    try:
        timed('warm_up', sim.warm_up)
    except KeyframeError:  # a tree whose warm-up kept full-size keyframes on its tiny copy (before 5524624)
        out['warm_up'] = float('nan')  # told as 'failed'; the kernels loaded at the default's spacing instead
        Simulation(replace(load_scene(scene_path), spacing=WARM_UP_SPACING)).warm_up()
    star = trimesh.load(scene.keyframes[0].mesh, force='mesh')
    target, _ = timed('fill_keyframe', lambda: sample_exact(star, len(ball)))
    timed('correspond', lambda: correspond(ball, target))
    frame = timed('first_step', sim.step)
    later = []
    for _ in range(steps - 1):
        frame = timed('step', sim.step)
        later.append(out['step'])
    out['step'] = statistics.median(later) if later else float('nan')
    out['particles'] = sim.model.count
    out['digest'] = hashlib.sha1(np.ascontiguousarray(frame.positions).tobytes()).hexdigest()[:12]
    return out


def child(tree, scene, steps):
    """measure() in a process that imports `tree`'s solver."""
    env = {**os.environ, 'PYTHONPATH': os.path.abspath(tree)}
    run = subprocess.run([sys.executable, os.path.abspath(__file__), '--one', scene, '--steps', str(steps)],
                         cwd=os.path.abspath(tree), env=env, capture_output=True, text=True)
    if run.returncode:
        raise SystemExit(f'{tree}: the measurement failed:\n{run.stderr}')
    out = json.loads(run.stdout.strip().splitlines()[-1])
    source = out.pop('source')
    if os.path.dirname(source) != os.path.abspath(tree):
        raise SystemExit(f"{tree}: the measurement imported the solver of {source}, not this tree's")
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--trees', nargs='+', default=[ROOT], help='source trees to compare (the first is the base)')
    p.add_argument('--count', type=int, default=100_000)
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--steps', type=int, default=4)
    p.add_argument('--loads', nargs='+', choices=('quiet', 'busy'), default=['quiet', 'busy'])
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench', 'results', 'setup.csv'))
    p.add_argument('--one', help=argparse.SUPPRESS)  # child process: measure this scene once
    args = p.parse_args(argv)
    if args.one:
        sys.path.insert(0, os.getcwd())  # the tree under test (child's cwd), before the root bench_step put first
        print(json.dumps(measure(args.one, args.steps)))
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        scene = scene_at(args.count, folder)
        for tree in args.trees:
            child(tree, scene, 1)  # untimed: fills the tree's numba cache
        for load in args.loads:
            with beside(load):
                for repeat in range(args.repeats):
                    for tree in args.trees:
                        rows.append({'tree': tree, 'load': load, 'repeat': repeat, **child(tree, scene, args.steps)})
    table.write_csv(rows, args.csv)
    report(rows, args.trees, args.loads)
    return 0


def report(rows, trees, loads):
    """Medians (s) by tree and load, each tree's ratio to the first's, and the digests seen."""
    base = trees[0]
    print(f"{'load':6s} {'tree':40s} " + ' '.join(f'{m:>13s}' for m in MEASURES) + '  digest')
    for load in loads:
        medians = {}
        for tree in trees:
            mine = [r for r in rows if r['tree'] == tree and r['load'] == load]
            medians[tree] = {m: _median([r[m] for r in mine]) for m in MEASURES}
            digests = ','.join(sorted({r['digest'] for r in mine}))
            print(f'{load:6s} {tree[-40:]:40s} ' + ' '.join(_cell(medians[tree][m], '.4f') for m in MEASURES)
                  + f'  {digests}')
        for tree in trees[1:]:
            print(f'{load:6s} {"ratio " + tree[-34:]:40s} '
                  + ' '.join(_cell(medians[tree][m] / medians[base][m], '.3f') for m in MEASURES))


def _median(values):
    """The median of the runs that measured it (NaN: every run failed it)."""
    kept = [v for v in values if not math.isnan(v)]
    return statistics.median(kept) if kept else float('nan')


def _cell(value, form):
    return f'{"failed":>13s}' if math.isnan(value) else f'{value:13{form}}'


if __name__ == '__main__':
    sys.exit(main())
