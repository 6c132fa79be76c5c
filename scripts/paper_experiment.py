"""The paper's experiment, one command: the same body toward a keyframe at 0.5 s
(and a two-keyframe variant, a torus at 1 s), with no control, direct, blend
(beta 0.1, 0.3, 0.5, 0.7) and reference control.

    .venv/bin/python scripts/paper_experiment.py [--out docs/paper_experiment] [--quick]

Writes into OUT: rms.csv (RMS and Chamfer per step, per method and variant),
summary.csv (method, RMS at each keyframe in spacings, character kept, ms per
step), fig3_rms.png (RMS over time, the paper's figure 3) and
fig4_snapshots.png (the body at 0, 0.125, 0.25, 0.375 and 0.5 s per method,
the paper's figure 4). Direct and blend use the scene's speed k (0.2 m/s), and
once more at 0.5 m/s, since how well they follow depends on k. --quick uses
a small ball and one variant, so that it runs in seconds."""
import argparse
import csv
import os
import sys
import time
from dataclasses import replace


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from solver.keyframes.keyframe import Keyframe  # noqa: E402
from solver.scene import load_scene  # noqa: E402
from solver.schema import Params  # noqa: E402
from solver.simulation import Simulation  # noqa: E402

METHODS = [('none', {}), ('direct', {}), *[(f'blend {b}', {'beta': b}) for b in (0.1, 0.3, 0.5, 0.7)],
           ('reference', {}), ('direct k 0.5', {'speed': 0.5}), ('blend 0.7 k 0.5', {'beta': 0.7, 'speed': 0.5})]
SNAPSHOTS = (0.0, 0.125, 0.25, 0.375, 0.5)  # s


def variants(scene):
    star = scene.keyframes[0]
    torus = Keyframe('torus', os.path.join(ROOT, 'config/meshes/torus.stl'), time=2 * star.time,
                     position=(0.0, 0.0, 0.059), fit_volume=star.fit_volume)
    return {'one keyframe': ([star], 1.25 * star.time), 'two keyframes': ([star, torus], 2.25 * star.time)}


def run(scene, keyframes, method, extra, seconds):
    control = Params(scene.control, method=method.split()[0], **extra)  # none: pairs and measures, never steers
    sim = Simulation(replace(scene, keyframes=keyframes, control=control))
    sim.warm_up()
    steps = round(seconds / sim.dt)
    key_steps = [round(kf.target_time(sim.dt) / sim.dt) for kf in keyframes]
    snap_steps = {round(t / sim.dt): t for t in SNAPSHOTS}
    rows, snaps, at_keys = [], {}, {}
    wall = 0.0
    for _ in range(steps):
        start = time.perf_counter()
        frame = sim.step()
        wall += time.perf_counter() - start
        rms = frame.metrics['rms_spacings']
        rows.append((frame.step, frame.time, rms))
        if frame.step in key_steps:
            at_keys[frame.step] = rms
        if frame.step in snap_steps:
            snaps[snap_steps[frame.step]] = frame.positions
    snaps[0.0] = sim.model.rest_positions
    kept = frame.metrics['character_kept']
    return rows, snaps, at_keys, kept, 1e3 * wall / steps


def plot(out, results, variants_done):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(variants_done), figsize=(7 * len(variants_done), 4.5), squeeze=False)
    for ax, variant in zip(axes[0], variants_done):
        for method, _ in METHODS:
            rows = results[(variant, method)][0]
            ax.plot([r[0] for r in rows], [r[2] for r in rows], label=method)
        for step in results[(variant, 'reference')][2]:
            ax.axvline(step, color='grey', lw=0.8, ls=':')
        ax.set(title=f'RMS to the keyframe ({variant})', xlabel='output step', ylabel='RMS (particle spacings)',
               yscale='log', ylim=(0.01, 50))  # direct reaches exactly 0: clip below 0.01
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'fig3_rms.png'), dpi=90)

    variant = variants_done[0]
    fig = plt.figure(figsize=(3 * len(SNAPSHOTS), 2.6 * (len(METHODS) - 2)))
    shown = [m for m, _ in METHODS if ' k ' not in m]
    for row, method in enumerate(shown):
        snaps = results[(variant, method)][1]
        for col, step in enumerate(SNAPSHOTS):
            ax = fig.add_subplot(len(shown), len(SNAPSHOTS), row * len(SNAPSHOTS) + col + 1, projection='3d')
            p = snaps[step]
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.3, c=p[:, 2], cmap='viridis')
            ax.set(xlim=(-0.3, 0.3), ylim=(-0.3, 0.3), zlim=(0, 0.4), xticks=[], yticks=[], zticks=[])
            ax.view_init(elev=35, azim=-60)
            ax.set_title(f'{method}, {step:g} s', fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'fig4_snapshots.png'), dpi=70)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config/scenes/default.yaml'))
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/paper_experiment'))
    p.add_argument('--quick', action='store_true', help='a 6 cm ball and the first variant only')
    args = p.parse_args()
    scene = load_scene(args.scene)
    if args.quick:
        body = scene.bodies[0]
        scene = replace(scene, bodies=[Params(body, radius=0.06, center=(0.0, 0.0, 0.1))],
                        keyframes=[replace(scene.keyframes[0], fit_volume=True, position=(0.0, 0.0, 0.02))])
    os.makedirs(args.out, exist_ok=True)
    todo = variants(scene)
    if args.quick:
        todo = {'one keyframe': (todo['one keyframe'][0], scene.keyframes[0].time)}
    results = {}
    for variant, (keyframes, seconds) in todo.items():
        for method, extra in METHODS:
            results[(variant, method)] = run(scene, keyframes, method, extra, seconds)
            at = results[(variant, method)][2]
            print(f'{variant:14s} {method:10s} RMS at keyframes: '
                  + ', '.join(f'step {s}: {v:.2f}' for s, v in at.items())
                  + f'  character kept {results[(variant, method)][3]:.2f}'
                  f'  {results[(variant, method)][4]:.1f} ms/step', flush=True)
    with open(os.path.join(args.out, 'rms.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['variant', 'method', 'step', 'time', 'rms_spacings'])
        for (variant, method), (rows, *_rest) in results.items():
            w.writerows([variant, method, s, f'{t:.4f}', f'{r:.4f}'] for s, t, r in rows)
    with open(os.path.join(args.out, 'summary.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['variant', 'method', 'keyframe_step', 'rms_spacings', 'character_kept', 'ms_per_step'])
        for (variant, method), (_, _, at, kept, ms) in results.items():
            for step, rms in at.items():
                w.writerow([variant, method, step, f'{rms:.3f}', f'{kept:.3f}', f'{ms:.1f}'])
    plot(args.out, results, list(todo))
    print(f'wrote {args.out}/rms.csv, summary.csv, fig3_rms.png, fig4_snapshots.png')


if __name__ == '__main__':
    main()
