"""What several materials cost in time: each example scene of two materials (config/scenes/ball_on_puddle,
layers, pour_on_block) against the same scene in one material (every body's `material` key dropped: the
same particles, the scene's own material; its motion is another), and against the scene's own keys given
to each body as a material of its own ('alike': materials are told apart by name, so this is the
several-material code on about the one-material motion, and its ratio is the code's own cost), and the
default scene (one
material) against the code before materials (a git worktree of --old), in turns in one run, each in its own
process on one thread (quiet machine: nothing else timing).

    .venv/bin/python bench/bench_materials.py [--old 556c1ef] [--rounds 5] [--scenes layers ...] [--csv PATH]

Prints ms per step and per substep (median over the rounds of each run's median; time.adaptive may take
other substeps in one material) and the ratio of the two-material run to the one-material one, writes
bench/results/materials.csv, and checks that the default scene's frames are the old code's, bit for bit
(SHA-1 of the positions of every step)."""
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

SCENES = ('ball_on_puddle', 'layers', 'pour_on_block')

# one run: a scene as shipped ('shipped'), with no body naming a material ('one'), or each body of an inline material
# of the scene's own keys ('alike'); every step timed, substeps counted
RUN = r'''
import hashlib, json, os, sys, time
import numba, yaml
numba.set_num_threads(1)
from solver.scene import scene_from_dict
from solver.simulation import Simulation
path, mode = sys.argv[1], sys.argv[2]
with open(path, encoding='utf-8') as f:
    data = yaml.safe_load(f)
if mode != 'shipped':
    data.pop('materials', None)
    for body in data['bodies'] + [s['body'] for s in data.get('spawns', []) if 'body' in s]:
        body.pop('material', None)
        if mode == 'alike':
            body['material'] = {}
sim = Simulation(scene_from_dict(data, source=path, base_dir=os.path.dirname(os.path.abspath(path))))
sim.warm_up()
digest, times, substeps = hashlib.sha1(), [], []
for _ in range(data['time'].get('steps', 60)):
    start = time.perf_counter()
    frame = sim.step()
    times.append(time.perf_counter() - start)
    substeps.append(frame.substeps)
    digest.update(sim.state.in_step0_order(sim.state.x).tobytes())
print(json.dumps({'times': times[1:], 'substeps': substeps[1:], 'sha1': digest.hexdigest()[:12],
                  'particles': sim.state.count}))
'''


def one(tree, scene, mode):
    out = subprocess.run([sys.executable, '-c', RUN, f'config/scenes/{scene}.yaml', mode], cwd=tree,
                         capture_output=True, text=True, env={**os.environ, 'PYTHONPATH': tree})
    if out.returncode:
        raise SystemExit(f'the run of {scene} ({mode}) in {tree} failed:\n{out.stderr}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def summary(results):
    """Median over the rounds of each run's median step (ms), and of its ms per substep."""
    step = statistics.median(statistics.median(r['times']) for r in results) * 1e3
    per = statistics.median(statistics.median(t / s for t, s in zip(r['times'], r['substeps'])) for r in results)
    return step, per * 1e3, statistics.mean(results[0]['substeps'])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--old', default='556c1ef', help='the commit before materials')
    p.add_argument('--rounds', type=int, default=5)
    p.add_argument('--scenes', nargs='+', default=SCENES, choices=SCENES, help='the example scenes timed')
    p.add_argument('--csv', default=os.path.join(HERE, 'results', 'materials.csv'),
                   help='where the table goes (e.g. results/materials_busy.csv beside `yes > /dev/null`)')
    args = p.parse_args(argv)
    with old_tree(ROOT, args.old) as old:
        cases = [('default, old code', old, 'default', 'shipped'), ('default', ROOT, 'default', 'shipped')]
        cases += [(f'{s}, {label}', ROOT, s, mode) for s in args.scenes
                  for label, mode in (('two', 'shipped'), ('one', 'one'), ('alike', 'alike'))]
        runs = in_turns(cases, one, args.rounds)
    rows = []
    for name, results in runs.items():
        step, per, substeps = summary(results)
        pair = name.rsplit(', ', 1)[0] + ', one' if name.endswith((', two', ', alike')) else \
            'default, old code' if name == 'default' else None
        row = {'run': name, 'particles': results[0]['particles'], 'ms per step': step, 'substeps': substeps,
               'ms per substep': per}
        row.update({'step ratio': '', 'substep ratio': ''})  # the one-material runs: the base of a ratio
        if pair is not None:
            base_step, base_per, _ = summary(runs[pair])
            row.update({'step ratio': step / base_step, 'substep ratio': per / base_per})
        rows.append({**row, 'sha1 of frames': results[0]['sha1'], 'rounds': len(results)})
    table.write(rows, args.csv)
    return same_frames(rows, 'the default scene')


if __name__ == '__main__':
    sys.exit(main())
