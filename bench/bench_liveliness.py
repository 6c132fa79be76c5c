"""What control.liveliness costs in time: the default scene (10k particles, the star at 0.5 s) for 0.7 s, the
code before the dial (a git worktree of --old) against this tree at liveliness 0 and at the default scene's
0.5, in turns in one run, each in its own process on one thread (quiet machine: nothing else timing).

    .venv/bin/python bench/bench_liveliness.py [--old f270247] [--rounds 3] [--csv PATH]

Prints ms per step (median over the rounds of each run's median step), substeps per step, ms per substep
and the keyframe control's own ms per step (the solver's 'keyframes' lap), writes
bench/results/liveliness.csv, and checks that liveliness 0's frames are the old code's, bit for bit (SHA-1 of
the positions of every step)."""
import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import table  # noqa: E402
from old_tree import in_turns, old_tree, same_frames  # noqa: E402

# one run: the default scene, the dial set if asked (the old code has no such key), every step timed and hashed
RUN = r'''
import hashlib, json, sys, time
import numba
numba.set_num_threads(1)
from dataclasses import replace
from solver.scene import load_scene
from solver.schema import Params
from solver.simulation import Simulation
scene = load_scene('config/scenes/default.yaml')
if sys.argv[1] != 'old':
    scene = replace(scene, control=Params(scene.control, liveliness=float(sys.argv[1])))
sim = Simulation(scene)
sim.warm_up()
control = sim.seconds['keyframes']
digest, times, substeps = hashlib.sha1(), [], []
for _ in range(scene.time.steps):
    start = time.perf_counter()
    frame = sim.step()
    times.append(time.perf_counter() - start)
    substeps.append(frame.substeps)
    digest.update(sim.state.in_step0_order(sim.state.x).tobytes())
control = 1e3 * (sim.seconds['keyframes'] - control) / len(times)
print(json.dumps({'times': times[1:], 'substeps': substeps, 'sha1': digest.hexdigest()[:12], 'control_ms': control}))
'''


def one(tree, dial):
    out = subprocess.run([sys.executable, '-c', RUN, dial], cwd=tree, capture_output=True, text=True,
                         env={**os.environ, 'PYTHONPATH': tree})
    if out.returncode:
        raise SystemExit(f'the run in {tree} at {dial} failed:\n{out.stderr}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--old', default='f270247', help='the commit before the dial')
    p.add_argument('--rounds', type=int, default=3)
    p.add_argument('--csv', default=os.path.join(HERE, 'results', 'liveliness.csv'),
                   help='where the table goes (e.g. results/liveliness_busy.csv beside `yes > /dev/null`)')
    args = p.parse_args(argv)
    with old_tree(ROOT, args.old) as old:
        runs = in_turns([('old code', old, 'old'), ('dial 0', ROOT, '0.0'), ('dial 0.5', ROOT, '0.5')], one,
                        args.rounds)
    base = statistics.median(statistics.median(r['times']) for r in runs['old code'])
    rows = []
    for name, results in runs.items():
        ms = statistics.median(statistics.median(r['times']) for r in results) * 1e3
        substeps = statistics.mean(results[0]['substeps'])
        rows.append({'run': name, 'ms per step': ms, 'ratio to old': ms / (base * 1e3), 'substeps per step': substeps,
                     'ms per substep': ms / substeps,
                     'control ms per step': statistics.median(r['control_ms'] for r in results),
                     'sha1 of frames': results[0]['sha1'], 'rounds': len(results)})
    table.write(rows, args.csv)
    return same_frames(rows, 'liveliness 0')


if __name__ == '__main__':
    sys.exit(main())
