"""What addressing a keyframe to a body costs: the step of a scene steered as every particle (its keyframes
without a body) against the same scene with each keyframe given its body (the members gathered, steered
compact and scattered back each substep), steps alternating between the two runs so that the machine's drift
falls on both alike.

    .venv/bin/python bench/bench_steering.py [--scene config/scenes/default.yaml] [--steps 40] [--busy]

A scene of one body (default: the shipped default, 10k particles): the same physics both ways (the frames
agree to float rounding), so the difference is the gathering alone. Prints medians of each run's step (ms) and
their ratio (by body / every particle), and writes bench/results/steering.csv (steering_busy.csv beside `yes > /dev/null`)."""
import argparse
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT, HERE]

from table import write  # noqa: E402

from solver.scene import load_scene  # noqa: E402
from solver.simulation import Simulation  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config', 'scenes', 'default.yaml'))
    p.add_argument('--steps', type=int, default=40)
    p.add_argument('--busy', action='store_true', help='beside one busy process (yes > /dev/null)')
    args = p.parse_args(argv)
    scene = load_scene(args.scene)
    if not scene.keyframes or len(scene.bodies) != 1:
        p.error(f'{args.scene}: give a scene of one body with keyframes (the two ways steer the same particles)')
    runs = {'every particle': replace(scene, keyframes=[replace(kf, body=None) for kf in scene.keyframes]),
            'by body': replace(scene, keyframes=[replace(kf, body=0) for kf in scene.keyframes])}
    sims = {name: Simulation(s) for name, s in runs.items()}
    for sim in sims.values():
        sim.warm_up()
        sim.prepare()
    busy = subprocess.Popen(['yes'], stdout=subprocess.DEVNULL) if args.busy else None
    times = {name: [] for name in sims}
    try:
        for _ in range(args.steps):
            for name, sim in sims.items():
                t0 = time.perf_counter()
                sim.step()
                times[name].append(1e3 * (time.perf_counter() - t0))
    finally:
        if busy is not None:
            busy.kill()
    rows = [{'run': name, 'particles': sims[name].model.count, 'steps': args.steps,
             'median_ms': statistics.median(t), 'keyframes_s': sims[name].seconds.get('keyframes', 0.0),
             'rms_spacings': sims[name].frame().metrics.get('rms_spacings', float('nan'))}
            for name, t in times.items()]
    rows.append({'run': 'ratio', 'median_ms': rows[1]['median_ms'] / rows[0]['median_ms'],
                     'keyframes_s': rows[1]['keyframes_s'] / rows[0]['keyframes_s']})
    name = 'steering_busy.csv' if args.busy else 'steering.csv'
    write(rows, os.path.join(HERE, 'results', name))


if __name__ == '__main__':
    main()
