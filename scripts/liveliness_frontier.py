"""What control.liveliness costs in accuracy and buys in motion, one command: the paper experiment's six
variants (scripts/paper_experiment.py) with the dial at 0, 0.25, 0.5, 0.75 and 1, beside the worst of the generated
shape family (scripts/shape_family.py, read from OUT/family.csv: it runs for about half an hour on its own).

    .venv/bin/python scripts/liveliness_frontier.py [--out docs/liveliness] [--quick] [--dials 0 0.5 1]

Per variant and dial: the RMS at each keyframe's time (the table shows the worst), motion kept, squash and
spring-back of the first impact, jiggle after the last keyframe and the largest RMS in the hold, against the
variant's uncontrolled run (solver/character.py), and ms per step. Writes OUT/frontier.csv and
OUT/frontier.png (the worst RMS at the keyframe times against jiggle and against motion kept, one curve per
variant; and against the dial, the family's worst alone and as the second of two beside the variants'), and
prints the table as markdown, the family's rows last. --quick: a 6 cm ball and the star only, in seconds."""
import argparse
import csv
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT, os.path.join(ROOT, 'scripts'), os.path.join(ROOT, 'bench')]

import paper_experiment as experiment  # noqa: E402
import shape_family  # noqa: E402
import table  # noqa: E402

from solver.scene import load_scene  # noqa: E402

DIALS = (0.0, 0.25, 0.5, 0.75, 1.0)
MEASURES = ('motion_kept', 'squash', 'spring_back', 'jiggle', 'hold_max_rms')


def frontier(todo, dials):
    """Rows (variant, dial or 'free', worst RMS at the keyframe times, each keyframe's RMS, measures, ms)."""
    rows = []
    for variant, (scene, seconds) in todo.items():
        free = experiment.run(scene, 'none', {}, seconds)
        free['measures'] = experiment.measures(free, free)
        runs = [('free', free)] + [(dial, experiment.run(scene, 'reference', {'liveliness': dial}, seconds))
                                   for dial in dials]
        for dial, result in runs:
            found = experiment.measures(result, free)
            at_keys = list(result['at_keys'].values())
            rows.append(dict(variant=variant, liveliness=dial, rms_worst=max(at_keys),
                             rms_at_keys=' '.join(f'{r:.3f}' for r in at_keys), **found, ms_per_step=result['ms'],
                             failed=result['failed'] or ''))
            print(row_text(rows[-1]), flush=True)
    return rows


def family_rows(path):
    """Per case and dial of OUT/family.csv, the family's worst RMS among the keyframes the control's bounds allow
    on time (a row like frontier's, its measures absent), and how many runs it announced late; [] without it."""
    if not os.path.exists(path):
        return []
    runs, rows = shape_family.read_rows(path), []
    for case, dial in dict.fromkeys((r['case'], r['liveliness']) for r in runs):
        mine = [r for r in runs if (r['case'], r['liveliness']) == (case, dial)]
        on_time = [r['rms'] for r in mine if not r['late']]
        rows.append(dict(variant=f'family {case}: worst on time of {len(mine)}, {len(mine) - len(on_time)} late',
                         liveliness=dial, rms_worst=max(on_time, default=float('nan')), case=case))
    return rows


def row_text(row):
    dial = row['liveliness']
    if 'case' in row:
        return f"| {row['variant']} | {dial:g} | {row['rms_worst']:.3f} | " + '- | ' * (len(MEASURES) + 1)
    return (f"| {row['variant']} | {dial if dial == 'free' else f'{dial:g}'} | {row['rms_worst']:.3f} | "
            + ' | '.join(f'{row[m]:.3f}' for m in MEASURES) + f" | {row['ms_per_step']:.0f} |"
            + (f" FAILED: {row['failed']}" if row['failed'] else ''))


def write(out, rows):
    with open(os.path.join(out, 'frontier.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f'{v:.4f}' if isinstance(v, float) else v) for k, v in row.items()})


def plot(out, rows, family):
    fig, axes = table.pyplot().subplots(1, 3, figsize=(19, 5))
    variants = list(dict.fromkeys(r['variant'] for r in rows))
    for ax, measure, label in ((axes[0], 'jiggle', "jiggle after the keyframe (the free body's = 1)"),
                               (axes[1], 'motion_kept', "motion kept before the keyframe (the free body's = 1)")):
        for variant in variants:
            mine = [r for r in rows if r['variant'] == variant and r['liveliness'] != 'free']
            line, = ax.plot([r[measure] for r in mine], [r['rms_worst'] for r in mine], 'o-', label=variant)
            for r in mine:
                ax.annotate(f"{r['liveliness']:g}", (r[measure], r['rms_worst']), fontsize=7,
                            textcoords='offset points', xytext=(3, 3), color=line.get_color())
        ax.axhline(0.25, color='grey', ls=':', lw=0.8)
        ax.set(xlabel=label, ylabel='worst RMS at the keyframe times (spacings)', yscale='log', xscale='log'
               if measure == 'jiggle' else 'linear', title=f'RMS against {measure.replace("_", " ")}, by liveliness')
        ax.legend(fontsize=8)
    ax = axes[2]
    for variant in variants:
        mine = [r for r in rows if r['variant'] == variant and r['liveliness'] != 'free']
        ax.plot([r['liveliness'] for r in mine], [r['rms_worst'] for r in mine], 'o-', lw=0.8, label=variant)
    for case in dict.fromkeys(r['case'] for r in family):
        mine = [r for r in family if r['case'] == case]
        ax.plot([r['liveliness'] for r in mine], [r['rms_worst'] for r in mine], 's--', lw=2,
                label=f'shape family, {case} (worst on time)')
    ax.plot([0.0, 0.5], [0.15, 0.25], 'kv', label='the promise (0.15 at 0, 0.25 at 0.5)')
    ax.set(xlabel='liveliness', ylabel='worst RMS at the keyframe times (spacings)', yscale='log',
           title='variants and shape family, by liveliness')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'frontier.png'), dpi=80)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config/scenes/default.yaml'))
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/liveliness'))
    p.add_argument('--quick', action='store_true', help='a 6 cm ball and the star only')
    p.add_argument('--dials', nargs='*', type=float, default=list(DIALS), help='liveliness values (0 to 1)')
    args = p.parse_args(argv)
    bad = [d for d in args.dials if not 0.0 <= d <= 1.0]
    if bad:
        p.error(f'--dials {bad[0]:g}: liveliness runs from 0 (exact, at rest) to 1 (equation 4 alone)')
    scene = load_scene(args.scene)
    todo = experiment.variants(experiment.quick_scene(scene) if args.quick else scene)
    if args.quick:
        todo = {'star': (todo['star'][0], scene.keyframes[0].time + experiment.AFTER)}
    os.makedirs(args.out, exist_ok=True)
    print('| variant | liveliness | worst RMS at the keyframes (spacings) | ' + ' | '.join(MEASURES) + ' | ms/step |')
    print('|---' * (4 + len(MEASURES)) + '|')
    rows = frontier(todo, args.dials)
    family = family_rows(os.path.join(args.out, 'family.csv'))
    for row in family:
        print(row_text(row))
    write(args.out, rows)
    plot(args.out, rows, family)
    print(f'wrote {args.out}/frontier.csv, frontier.png')


if __name__ == '__main__':
    main()
