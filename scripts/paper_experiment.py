"""The paper's experiment, one command: the default body toward keyframes of
several shapes and motions, with no control, direct, blend (beta 0.1, 0.3,
0.5, 0.7) and reference control (arriving on time at the scene's
control.liveliness, the default; exact, at liveliness 0; and as the paper has
it, equation 4 alone).

    .venv/bin/python scripts/paper_experiment.py [--out docs/paper_experiment] [--quick]

Variants: the star at 0.5 s (held for 1 s after), the torus, the letter E
(thin parts), the star two body sizes to the side, the capsule lying down at
0.5 s and turned by 90 degrees at 0.8 s, and a chain of three keyframes 0.3 s
apart (capsule, star, torus). Writes into OUT: rms.csv (RMS and internal
speed per step, per variant and method), summary.csv (per keyframe: RMS in
spacings, character kept, and the motion measures of solver/character.py
against the same variant's uncontrolled run, ms per step), fig3_rms.png (RMS
over time, the paper's figure 3, one panel per variant) and fig4_snapshots.png
(the body at 0, 0.125, 0.25, 0.375 and 0.5 s per method, the paper's figure
4). Direct and blend use the scene's speed k (0.2 m/s), and once more at
0.5 m/s, since how well they follow depends on k. --quick uses a small ball
and the star only, so that it runs in seconds."""
import argparse
import csv
import os
import sys
import time
from dataclasses import replace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from solver import character  # noqa: E402
from solver.keyframes.keyframe import Keyframe  # noqa: E402
from solver.health import UnstableError  # noqa: E402
from solver.scene import load_scene  # noqa: E402
from solver.schema import Params  # noqa: E402
from solver.simulation import Simulation  # noqa: E402

METHODS = [('none', {}), ('direct', {}), *[(f'blend {b}', {'beta': b}) for b in (0.1, 0.3, 0.5, 0.7)],
           ('reference', {}), ('reference exact', {'liveliness': 0.0}), ('reference paper', {'arrival': 'paper'}), ('direct k 0.5', {'speed': 0.5}),
           ('blend 0.7 k 0.5', {'beta': 0.7, 'speed': 0.5})]
SNAPSHOTS = (0.0, 0.125, 0.25, 0.375, 0.5)  # s
HOLD = 1.0    # s the star variant runs on after its keyframe: what hold keeps
AFTER = 0.3   # s the other variants run on after their last keyframe (the jiggle window)
LYING = (np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0)   # 90 degrees about y: the capsule's axis along x
TURNED = (0.5, -0.5, 0.5, 0.5)                     # then 90 degrees about z (q_z q_y): its axis along y


def variants(scene):
    """name -> (scene with its keyframes, seconds to run)."""
    star = scene.keyframes[0]
    mesh = os.path.join(ROOT, 'config/meshes')
    t = star.time

    def kf(name, file, at, z, **kw):
        return Keyframe(name, os.path.join(mesh, file), time=at, position=(0.0, 0.0, z), **kw)

    body = scene.bodies[0]
    size = 2 * body.radius
    out = {'star': (replace(scene, keyframes=[star]), t + HOLD),
           'torus': (replace(scene, keyframes=[kf('torus', 'torus.stl', t, 0.059)]), t + AFTER),
           'letter E': (replace(scene, keyframes=[kf('E', 'letter_e.stl', t, 0.0595)]), t + AFTER),
           'sideways': (replace(scene, bodies=[Params(body, center=(-size / 2, 0.0, body.center[2]))],
                                keyframes=[replace(star, position=(size / 2, 0.0, star.position[2]))]), t + AFTER),
           'turn 90': (replace(scene, control=Params(scene.control, principal_axes=True),
                               keyframes=[kf('lying', 'capsule.stl', t, 0.0885, orientation=LYING),
                                          kf('turned', 'capsule.stl', t + 0.3, 0.0885, orientation=TURNED)]),
                       t + 0.3 + AFTER),
           'chain': (replace(scene, keyframes=[kf('capsule', 'capsule.stl', t, 0.0885, orientation=LYING),
                                               replace(star, id='star', time=t + 0.3),
                                               kf('torus', 'torus.stl', t + 0.6, 0.059)]), t + 0.6 + AFTER)}
    return out


def quick_scene(scene):
    """The scene with a 6 cm ball and its first keyframe fitted to it: --quick, in seconds."""
    body = scene.bodies[0]
    return replace(scene, bodies=[Params(body, radius=0.06, center=(0.0, 0.0, 0.1))],
                   keyframes=[replace(scene.keyframes[0], fit_volume=True, position=(0.0, 0.0, 0.02))])


def run(scene, method, extra, seconds):
    control = Params(scene.control, method=method.split()[0], **extra)  # none: pairs and measures, never steers
    sim = Simulation(replace(scene, control=control))
    sim.warm_up()
    steps = round(seconds / sim.dt)
    key_steps = [kf.target_step(sim.dt) for kf in scene.keyframes]
    snap_steps = {round(t / sim.dt): t for t in SNAPSHOTS}
    rows, snaps, at_keys = [], {}, dict.fromkeys(key_steps, float('nan'))
    wall, failed = 0.0, None
    for _ in range(steps):
        start = time.perf_counter()
        try:
            frame = sim.step()
        except UnstableError as exc:  # reported in the summary as it happened, not hidden
            failed = str(exc).split(';')[0]
            break
        wall += time.perf_counter() - start
        x = sim.state.x
        rows.append((frame.step, frame.time, frame.metrics['rms_spacings'],
                     character.internal_speed(sim.state.mass, x, sim.state.v), float(np.ptp(x[:, 2])),
                     float(x[:, 2].min())))
        if frame.step in key_steps:
            at_keys[frame.step] = frame.metrics['rms_spacings']
        if frame.step in snap_steps:
            snaps[snap_steps[frame.step]] = frame.positions
    snaps[0.0] = sim.model.rest_positions
    return dict(rows=rows, snaps=snaps, at_keys=at_keys, kept=sim.control.character_kept(),
                ms=1e3 * wall / max(1, len(rows)), spacing=sim.model.spacing, dt=sim.dt, failed=failed)


def measures(result, free):
    """The motion measures of one run against its variant's uncontrolled run (NaN if it failed)."""
    if result['failed']:
        return dict.fromkeys(['motion_kept', 'squash', 'spring_back', 'jiggle', 'hold_max_rms'], float('nan'))
    speed, free_speed = [r[3] for r in result['rows']], [r[3] for r in free['rows']]
    last = max(result['at_keys'])  # the last keyframe's step (steps count from 1)
    squash, spring = character.impact([r[4] for r in result['rows']], [r[5] for r in result['rows']],
                                      result['spacing'], result['dt'])
    held = [r[2] for r in result['rows'][last:last + round(HOLD / result['dt'])]]
    return {'motion_kept': character.motion_kept(speed[:last], free_speed[:last]), 'squash': squash,
            'spring_back': spring, 'jiggle': character.jiggle(speed, free_speed, last - 1, result['dt']),
            'hold_max_rms': max(held) if held else float('nan')}


def plot(out, results, variants_done):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    cols = min(3, len(variants_done))
    rows = -(-len(variants_done) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7 * cols, 4.5 * rows), squeeze=False)
    for ax, variant in zip(axes.flat, variants_done):
        for method, _ in METHODS:
            steps = results[(variant, method)]['rows']
            ax.plot([r[0] for r in steps], [r[2] for r in steps], label=method,
                    lw=2.0 if method.startswith('reference') else 1.0)
        for step in results[(variant, 'reference')]['at_keys']:
            ax.axvline(step, color='grey', lw=0.8, ls=':')
        ax.set(title=f'RMS to the keyframe ({variant})', xlabel='output step', ylabel='RMS (particle spacings)',
               yscale='log', ylim=(0.01, 50))  # direct reaches exactly 0: clip below 0.01
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(variants_done):]:
        ax.axis('off')
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'fig3_rms.png'), dpi=80)

    variant = variants_done[0]
    shown = [m for m, _ in METHODS if ' k ' not in m]
    fig = plt.figure(figsize=(3 * len(SNAPSHOTS), 2.6 * len(shown)))
    for row, method in enumerate(shown):
        snaps = results[(variant, method)]['snaps']
        for col, step in enumerate(SNAPSHOTS):
            ax = fig.add_subplot(len(shown), len(SNAPSHOTS), row * len(SNAPSHOTS) + col + 1, projection='3d')
            p = snaps.get(step)
            if p is not None:  # None: the run failed before
                ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.3, c=p[:, 2], cmap='viridis')
            ax.set(xlim=(-0.3, 0.3), ylim=(-0.3, 0.3), zlim=(0, 0.4), xticks=[], yticks=[], zticks=[])
            ax.view_init(elev=35, azim=-60)
            ax.set_title(f'{method}, {step:g} s', fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'fig4_snapshots.png'), dpi=70)


def write(out, results):
    with open(os.path.join(out, 'rms.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['variant', 'method', 'step', 'time', 'rms_spacings', 'internal_speed'])
        for (variant, method), result in results.items():
            w.writerows([variant, method, s, f'{t:.4f}', f'{r:.4f}', f'{u:.5f}'] for s, t, r, u, *_ in result['rows'])
    with open(os.path.join(out, 'summary.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        names = ['motion_kept', 'squash', 'spring_back', 'jiggle', 'hold_max_rms']
        w.writerow(['variant', 'method', 'keyframe_step', 'rms_spacings', 'character_kept', *names, 'ms_per_step',
                    'failed'])
        for (variant, method), result in results.items():
            found = result['measures']
            for step, rms in result['at_keys'].items():
                w.writerow([variant, method, step, f'{rms:.3f}', f"{result['kept']:.3f}",
                            *(f'{found[n]:.3f}' for n in names), f"{result['ms']:.1f}", result['failed'] or ''])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config/scenes/default.yaml'))
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/paper_experiment'))
    p.add_argument('--quick', action='store_true', help='a 6 cm ball and the star only')
    p.add_argument('--variants', nargs='*', help='run only these variants (default: all)')
    args = p.parse_args()
    scene = load_scene(args.scene)
    if args.quick:
        scene = quick_scene(scene)
    os.makedirs(args.out, exist_ok=True)
    todo = variants(scene)
    if args.quick:
        todo = {'star': (todo['star'][0], scene.keyframes[0].time + AFTER)}
    elif args.variants:
        unknown = sorted(set(args.variants) - set(todo))
        if unknown:
            p.error(f"unknown variant(s) {', '.join(unknown)}; choose from: {', '.join(todo)}")
        todo = {name: todo[name] for name in args.variants}
    results = {}
    for variant, (variant_scene, seconds) in todo.items():
        for method, extra in METHODS:
            result = results[(variant, method)] = run(variant_scene, method, extra, seconds)
            found = result['measures'] = measures(result, results[(variant, 'none')])
            print(f'{variant:9s} {method:16s} RMS at keyframes: '
                  + ', '.join(f'step {s}: {v:.2f}' for s, v in result['at_keys'].items())
                  + f"  character kept {result['kept']:.2f}  motion kept {found['motion_kept']:.2f}"
                  f"  jiggle {found['jiggle']:.2f}  {result['ms']:.1f} ms/step"
                  + (f"  FAILED: {result['failed']}" if result['failed'] else ''), flush=True)
    write(args.out, results)
    plot(args.out, results, list(todo))
    print(f'wrote {args.out}/rms.csv, summary.csv, fig3_rms.png, fig4_snapshots.png')


if __name__ == '__main__':
    main()
