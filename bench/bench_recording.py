"""What recording costs per step: MCAP (zstd, lz4, none) and rerun, at several particle counts.

    .venv/bin/python bench/bench_recording.py [--sizes 10000 50000] [--steps 40] [--skip 150]
                                              [--csv bench/results/recording.csv]

For each size the drop scene is resized (as in bench_step.py), run --skip
steps untimed (so the ball has landed and spread, and its data compresses as
a real run's does), stepped --steps times (the median solver step is the
yardstick), and the same frames are then recorded by each recorder alone. Building and serializing the
messages is what sim_node pays to publish at all, so it is reported apart
from the recording itself. Recording costs are means over all steps, not
medians: compression runs once per chunk (every few steps), and rerun
encodes on its own threads until the final flush, which is included. A
benchmark, not a test: compare figures from one run only."""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import table  # noqa: E402  (bench/ is the script's directory)
from bench_step import resized  # noqa: E402

RECORDERS = ('mcap_zstd', 'mcap_lz4', 'mcap_none', 'rerun')


def record_all(sim, frames, kind, path):
    """Seconds spent recording `frames` with one recorder, and the file's size."""
    from slime_ros.logs.run_log import RunLog, serialized
    from slime_ros.topics.outputs import StepOutputs
    outputs = StepOutputs()
    messages = [serialized(outputs, f) for f in frames]
    radius = 0.5 * sim.model.spacing
    if kind == 'rerun':
        log = RunLog(rrd=path, radius=radius)
    else:
        log = RunLog(mcap=path, compression=kind.split('_')[1], radius=radius)
    start = time.perf_counter()
    for frame, step in zip(frames, messages):
        if kind == 'rerun':
            log.rerun_frame(frame)
        else:
            for key, kind_name, data in step:
                log.record(key, kind_name, data, frame.time)
    log.finish()
    return time.perf_counter() - start, os.path.getsize(path)


def publish_cost(sim, frames):
    """Seconds to build and serialize every frame's messages (paid to publish, recorded or not)."""
    from slime_ros.logs.run_log import serialized
    from slime_ros.topics.outputs import StepOutputs
    outputs = StepOutputs()
    start = time.perf_counter()
    for f in frames:
        serialized(outputs, f)
    return time.perf_counter() - start


def measure(particles, steps, skip, scene, tmp):
    sim = resized(scene, particles)
    sim.warm_up()
    for _ in range(skip):
        sim.step_unchecked()
    frames, step_s = [], []
    for _ in range(steps):
        t = time.perf_counter()
        frames.append(sim.step())
        step_s.append(time.perf_counter() - t)
    solver_ms = 1e3 * float(np.median(step_s))
    row = {'particles': sim.model.count, 'solver_step_ms': solver_ms,
           'publish_ms': 1e3 * publish_cost(sim, frames) / steps}
    for kind in RECORDERS:
        seconds, size = record_all(sim, frames, kind, os.path.join(tmp, f'{kind}_{particles}.' +
                                                                     ('rrd' if kind == 'rerun' else 'mcap')))
        row[f'{kind}_ms'] = 1e3 * seconds / steps
        row[f'{kind}_pct_of_step'] = 100.0 * row[f'{kind}_ms'] / solver_ms
        row[f'{kind}_kb_per_step'] = size / steps / 1024
    return row


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config/scenes/drop.yaml'))
    p.add_argument('--sizes', type=int, nargs='+', default=[10000, 50000])
    p.add_argument('--steps', type=int, default=40)
    p.add_argument('--skip', type=int, default=150, help='untimed steps first (default 150)')
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/recording.csv'))
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(n, args.steps, args.skip, args.scene, tmp) for n in args.sizes]
    table.write(rows, args.csv, width=26)


if __name__ == '__main__':
    main()
