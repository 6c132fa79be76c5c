"""Convergence: the same scene file at any output step, and the error falling with the substep.

    .venv/bin/python bench/convergence.py [--quick] [--out docs/convergence]

Runs config/scenes/drop.yaml (1.2 s) and config/scenes/default.yaml (to its
keyframe) with only time.dt changed (0.5, 1, 2, 4, 8, 16.7, 33 ms) and at
1, 2 and 4 times the substeps time.adaptive chooses (time.substeps = k and
its limits divided by k). Each run is compared with the finest (0.5 ms,
4x): the drop's squash (lowest height), spring-back (highest after it) and
settle (mean height over the last 0.3 s) as relative errors, the final
shape's Chamfer distance in spacings, and the keyframe RMS in spacings.
Writes OUT/convergence.csv and OUT/convergence.png, prints the table and the
observed order (log-log slope of the error against the mean substep, over
each dt's 1x, 2x, 4x). --quick: a 4 cm ball, 0.5 s, dt 1, 2, 4 ms (the
test). A benchmark, not a test: wall times are from a shared machine."""
import argparse
import os
import sys
import time
from dataclasses import replace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import table  # noqa: E402  (bench/table.py, however this file is loaded)

DTS = (0.0005, 0.001, 0.002, 0.004, 0.008, 0.0166667, 0.0333333)
REFINE = (1, 2, 4)
FINEST = (0.0005, 4)
MEASURES = ('squash', 'spring_back', 'settle', 'shape_chamfer', 'keyframe_rms')


def at_step(scene, dt, k):
    """The scene with output step dt and k times the substeps its time.adaptive would choose."""
    from solver.schema import Params
    a = scene.time.adaptive
    adaptive = Params(a, cfl=a.cfl / k, force=a.force / k, sound=a.sound / k, max_substeps=a.max_substeps * k)
    return replace(scene, time=Params(scene.time, dt=dt, substeps=k, adaptive=adaptive))


def drop(scene, seconds):
    """Heights over the run (squash, spring-back, settle), the final shape, substeps taken, wall seconds."""
    from solver.simulation import Simulation
    sim = Simulation(scene)
    heights, substeps = [], 0
    start = time.perf_counter()
    for _ in range(int(round(seconds / sim.dt))):
        frame = sim.step()
        heights.append(float(np.ptp(frame.positions[:, 2])))
        substeps += frame.substeps
    wall = time.perf_counter() - start
    low = int(np.argmin(heights))
    late = max(1, int(round(0.3 / sim.dt)))
    return ({'squash': heights[low], 'spring_back': max(heights[low:]), 'settle': float(np.mean(heights[-late:]))},
            frame.positions, seconds / substeps, wall)


def keyframe_rms(scene):
    """The keyframe RMS (spacings) at the first keyframe's time."""
    from solver.simulation import Simulation
    sim = Simulation(scene)
    for _ in range(int(round(scene.keyframes[0].target_time(sim.dt) / sim.dt))):
        for event in sim.step().events:
            if event.kind == 'keyframe_reached':
                return event.rms_spacings
    raise RuntimeError('the keyframe was not reached')


def scenes(quick):
    from solver.scene import load_scene
    from solver.schema import Params
    dropped = load_scene(os.path.join(ROOT, 'config/scenes/drop.yaml'))
    keyed = load_scene(os.path.join(ROOT, 'config/scenes/default.yaml'))
    if quick:
        small = Params(dropped.bodies[0], radius=0.04, center=(0.0, 0.0, 0.1))
        dropped = replace(dropped, bodies=[small])
        keyed = replace(keyed, bodies=[small], keyframes=[replace(keyed.keyframes[0], fit_volume=True, time=0.2,
                                                                  position=(0.0, 0.0, 0.02))])
    return dropped, keyed


def measure(dropped, keyed, dt, k, seconds):
    heights, shape, h, wall = drop(at_step(dropped, dt, k), seconds)
    return {'dt_ms': 1e3 * dt, 'refine': k, 'mean_substep_ms': 1e3 * h, **heights,
            'keyframe_rms': keyframe_rms(at_step(keyed, dt, k)), 'drop_wall_s': wall}, shape


def errors(rows, shapes, spacing):
    """Each row's error against the finest run (relative for heights, spacings for the shape and the RMS)."""
    from solver.metrics import chamfer
    best = next(i for i, r in enumerate(rows) if (r['dt_ms'], r['refine']) == (1e3 * FINEST[0], FINEST[1]))
    ref, ref_shape = rows[best], shapes[best]
    for row, shape in zip(rows, shapes):
        for key in ('squash', 'spring_back', 'settle'):
            row[f'{key}_error'] = abs(row[key] - ref[key]) / ref[key]
        row['shape_chamfer_error'] = chamfer(shape, ref_shape) / spacing
        row['keyframe_rms_error'] = abs(row['keyframe_rms'] - ref['keyframe_rms'])
    return best


def order(rows, dt_ms, key):
    """The log-log slope of an error against the mean substep over one dt's refinements (None if any is 0)."""
    sel = [r for r in rows if r['dt_ms'] == dt_ms and (r['dt_ms'], r['refine']) != (1e3 * FINEST[0], FINEST[1])]
    e = np.array([r[f'{key}_error'] for r in sel])
    if len(sel) < 2 or not (e > 0).all():
        return None
    return float(np.polyfit(np.log([r['mean_substep_ms'] for r in sel]), np.log(e), 1)[0])


def plot(rows, out):
    plt = table.pyplot()
    fig, axes = plt.subplots(1, len(MEASURES), figsize=(4 * len(MEASURES), 3.6))
    for ax, key in zip(axes, MEASURES):
        for k in REFINE:
            sel = [r for r in rows if r['refine'] == k and r[f'{key}_error'] > 0]
            ax.loglog([r['mean_substep_ms'] for r in sel], [r[f'{key}_error'] for r in sel], 'o-', label=f'{k}x substeps')
        h = np.array(sorted(r['mean_substep_ms'] for r in rows))
        ax.loglog(h, np.median([r[f'{key}_error'] for r in rows if r[f'{key}_error'] > 0]) * h / np.median(h), 'k:',
                  label='first order')
        ax.set(title=key.replace('_', ' '), xlabel='mean substep, ms', ylabel='error against the finest run')
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'convergence.png'), dpi=90)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='a small ball, dt 1, 2, 4 ms (for the test)')
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/convergence'))
    args = p.parse_args(argv)
    dropped, keyed = scenes(args.quick)
    dts = (0.0005, 0.001, 0.002, 0.004) if args.quick else DTS
    seconds = 0.5 if args.quick else 1.2
    rows, shapes = [], []
    for dt in dts:
        for k in REFINE:
            if dt == FINEST[0] and k != FINEST[1]:
                continue
            row, shape = measure(dropped, keyed, dt, k, seconds)
            rows.append(row)
            shapes.append(shape)
            print(f"dt {row['dt_ms']:6.2f} ms x{k}: substep {row['mean_substep_ms']:.3f} ms, squash "
                  f"{100 * row['squash']:.2f} cm, spring-back {100 * row['spring_back']:.2f} cm, settle "
                  f"{100 * row['settle']:.2f} cm, keyframe RMS {row['keyframe_rms']:.3f}, {row['drop_wall_s']:.1f} s",
                  flush=True)
    errors(rows, shapes, dropped.spacing)
    table.write_csv(rows, os.path.join(args.out, 'convergence.csv'), echo=False)
    plot(rows, args.out)
    print(f"{'dt ms':>7}" + ''.join(f'{m + " order":>22}' for m in MEASURES))
    for dt_ms in sorted({r['dt_ms'] for r in rows}):
        orders = [order(rows, dt_ms, m) for m in MEASURES]
        print(f'{dt_ms:7.2f}' + ''.join(f'{o:22.2f}' if o is not None else f'{"-":>22}' for o in orders))
    print(f'csv and figure: {args.out}')
    return rows


if __name__ == '__main__':
    main()
