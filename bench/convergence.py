"""Convergence: the same scene file at any output step, the error falling with the substep, and what each
integrator's accuracy costs in time.

    .venv/bin/python bench/convergence.py [--quick] [--out docs/convergence]

Runs config/scenes/drop.yaml (1.2 s) and config/scenes/default_explicit.yaml (the keyframed default slime
with the explicit reference's control gains for both integrators, so that the keyframe column compares the
integrators alone; to its keyframe) with only the time stepping changed, under both integrators:
explicit at time.dt 0.5, 1, 2, 4, 8, 16.7 and 33 ms and at 1, 2 and 4 times
the substeps time.adaptive chooses (time.substeps = k and its limits divided
by k); sweeps (time.sweeps as the scene has it) at dt 1, 8, 16.7 and 33 ms
with fixed substeps of at most 8.3, 4.2 and 2.1 ms (1x, 2x, 4x). Each run is
compared with the finest explicit one (0.5 ms, 4x), the converged slime: the
drop's squash (lowest height), spring-back (highest after it) and settle
(mean height over the last 0.3 s) as relative errors, the final shape's
Chamfer distance in spacings, and the keyframe RMS in spacings. Writes
OUT/convergence.csv and OUT/convergence.png (each error against the mean
substep, and against the drop's wall seconds per simulated second), prints
the table and the observed order (log-log slope of the error against the
mean substep, over each dt's 1x, 2x, 4x, per integrator). --quick: a 4 cm
ball, 0.5 s, dt 1, 2, 4 ms, sweeps substeps of at most 4, 2 and 1 ms (the
test). A benchmark, not a test: wall times are from a shared machine."""
import argparse
import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import table  # noqa: E402  (bench/table.py, however this file is loaded)
from bench_step import SWEEP_SUBSTEP, under  # noqa: E402

DTS = (0.0005, 0.001, 0.002, 0.004, 0.008, 0.0166667, 0.0333333)
REFINE = (1, 2, 4)
FINEST = (0.0005, 4)  # explicit
SWEEP_DTS = (0.001, 0.008, 0.0166667, 0.0333333)
MEASURES = ('squash', 'spring_back', 'settle', 'shape_chamfer', 'keyframe_rms')


def at_step(scene, dt, k, integrator='explicit', longest=SWEEP_SUBSTEP):
    """The scene with output step dt: explicit, k times the substeps the scene's time.adaptive (or the drop
    scene's, which scenes() gives a scene without one) would choose; sweeps, fixed substeps of at most longest / k."""
    from solver.schema import Params
    if integrator == 'sweeps':
        return under(replace(scene, time=Params(scene.time, dt=dt)), 'sweeps', longest / k)
    a = scene.time.adaptive
    adaptive = Params(a, cfl=a.cfl / k, force=a.force / k, sound=a.sound / k, max_substeps=a.max_substeps * k)
    return replace(scene, time=Params(scene.time, dt=dt, substeps=k, adaptive=adaptive, integrator='explicit'))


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
    keyed = load_scene(os.path.join(ROOT, 'config/scenes/default_explicit.yaml'))
    if quick:
        small = Params(dropped.bodies[0], radius=0.04, center=(0.0, 0.0, 0.1))
        dropped = replace(dropped, bodies=[small])
        keyed = replace(keyed, bodies=[small], keyframes=[replace(keyed.keyframes[0], fit_volume=True, time=0.2,
                                                                  position=(0.0, 0.0, 0.02))])
    return dropped, keyed


def measure(dropped, keyed, dt, k, seconds, integrator='explicit', longest=SWEEP_SUBSTEP):
    heights, shape, h, wall = drop(at_step(dropped, dt, k, integrator, longest), seconds)
    return {'integrator': integrator, 'dt_ms': 1e3 * dt, 'refine': k, 'mean_substep_ms': 1e3 * h, **heights,
            'keyframe_rms': keyframe_rms(at_step(keyed, dt, k, integrator, longest)), 'drop_wall_s': wall,
            'wall_per_simulated_s': wall / seconds}, shape


def runs(quick):
    """(integrator, dt, refine) of every run: explicit over DTS x REFINE (the finest once), sweeps over SWEEP_DTS
    x REFINE, a refinement that gives the same substeps as a coarser one left out."""
    dts = (0.0005, 0.001, 0.002, 0.004) if quick else DTS
    out = [('explicit', dt, k) for dt in dts for k in REFINE if dt != FINEST[0] or k == FINEST[1]]
    longest = sweep_substep(quick)
    for dt in ((0.001, 0.002, 0.004) if quick else SWEEP_DTS):
        seen = set()
        for k in REFINE:
            n = math.ceil(dt * k / longest - 1e-6)
            if n not in seen:
                seen.add(n)
                out.append(('sweeps', dt, k))
    return out


def sweep_substep(quick):
    return 0.004 if quick else SWEEP_SUBSTEP


def errors(rows, shapes, spacing):
    """Each row's error against the finest run (relative for heights, spacings for the shape and the RMS)."""
    from solver.metrics import chamfer
    best = next(i for i, r in enumerate(rows)
                if (r['integrator'], r['dt_ms'], r['refine']) == ('explicit', 1e3 * FINEST[0], FINEST[1]))
    ref, ref_shape = rows[best], shapes[best]
    for row, shape in zip(rows, shapes):
        for key in ('squash', 'spring_back', 'settle'):
            row[f'{key}_error'] = abs(row[key] - ref[key]) / ref[key]
        row['shape_chamfer_error'] = chamfer(shape, ref_shape) / spacing
        row['keyframe_rms_error'] = abs(row['keyframe_rms'] - ref['keyframe_rms'])
    return best


def order(rows, dt_ms, key, integrator='explicit'):
    """The log-log slope of an error against the mean substep over one dt's refinements (None if any is 0)."""
    sel = [r for r in rows if r['integrator'] == integrator and r['dt_ms'] == dt_ms
           and (r['integrator'], r['dt_ms'], r['refine']) != ('explicit', 1e3 * FINEST[0], FINEST[1])]
    e = np.array([r[f'{key}_error'] for r in sel])
    if len(sel) < 2 or not (e > 0).all():
        return None
    return float(np.polyfit(np.log([r['mean_substep_ms'] for r in sel]), np.log(e), 1)[0])


def plot(rows, out):
    """Top: each error against the mean substep (explicit per refinement, sweeps per dt). Bottom: against the
    drop's wall seconds per simulated second, both integrators: what the accuracy costs in time."""
    plt = table.pyplot()
    fig, axes = plt.subplots(2, len(MEASURES), figsize=(4 * len(MEASURES), 7.2))
    for top, bottom, key in zip(axes[0], axes[1], MEASURES):
        shown = [r for r in rows if r[f'{key}_error'] > 0]
        for k in REFINE:
            sel = [r for r in shown if r['integrator'] == 'explicit' and r['refine'] == k]
            top.loglog([r['mean_substep_ms'] for r in sel], [r[f'{key}_error'] for r in sel], 'o-',
                       label=f'explicit {k}x')
        for dt_ms in sorted({r['dt_ms'] for r in shown if r['integrator'] == 'sweeps'}):
            sel = [r for r in shown if r['integrator'] == 'sweeps' and r['dt_ms'] == dt_ms]
            top.loglog([r['mean_substep_ms'] for r in sel], [r[f'{key}_error'] for r in sel], 's--',
                       label=f'sweeps, dt {dt_ms:g} ms')
        top.set(title=key.replace('_', ' '), xlabel='mean substep, ms', ylabel='error against the finest run')
        top.legend(fontsize=6)
        for integrator, style in (('explicit', 'o'), ('sweeps', 's')):
            sel = sorted((r for r in shown if r['integrator'] == integrator), key=lambda r: r['wall_per_simulated_s'])
            bottom.loglog([r['wall_per_simulated_s'] for r in sel], [r[f'{key}_error'] for r in sel], style,
                          label=integrator, alpha=0.8)
        bottom.set(xlabel='drop: wall s per simulated s', ylabel='error against the finest run')
        bottom.legend(fontsize=7)
    from matplotlib.ticker import NullFormatter
    for ax in axes.flat:  # decade labels only: the minor ones overlap on these short log axes
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'convergence.png'), dpi=90)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='a small ball, dt 1, 2, 4 ms (for the test)')
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/convergence'))
    args = p.parse_args(argv)
    dropped, keyed = scenes(args.quick)
    seconds = 0.5 if args.quick else 1.2
    rows, shapes = [], []
    for integrator, dt, k in runs(args.quick):
        row, shape = measure(dropped, keyed, dt, k, seconds, integrator, sweep_substep(args.quick))
        rows.append(row)
        shapes.append(shape)
        print(f"{integrator:8s} dt {row['dt_ms']:6.2f} ms x{k}: substep {row['mean_substep_ms']:.3f} ms, squash "
              f"{100 * row['squash']:.2f} cm, spring-back {100 * row['spring_back']:.2f} cm, settle "
              f"{100 * row['settle']:.2f} cm, keyframe RMS {row['keyframe_rms']:.3f}, {row['drop_wall_s']:.1f} s",
              flush=True)
    errors(rows, shapes, dropped.spacing)
    table.write_csv(rows, os.path.join(args.out, 'convergence.csv'), echo=False)
    plot(rows, args.out)
    print(f"{'':9}{'dt ms':>7}" + ''.join(f'{m + " order":>22}' for m in MEASURES))
    for integrator in ('explicit', 'sweeps'):
        for dt_ms in sorted({r['dt_ms'] for r in rows if r['integrator'] == integrator}):
            orders = [order(rows, dt_ms, m, integrator) for m in MEASURES]
            print(f'{integrator:9}{dt_ms:7.2f}' + ''.join(f'{o:22.2f}' if o is not None else f'{"-":>22}'
                                                          for o in orders))
    print(f'csv and figure: {args.out}')
    return rows


if __name__ == '__main__':
    main()
