"""What accuracy costs in time, on the material: each setting of the default slime against its converged run.

    .venv/bin/python bench/material_study.py [--quick] [--jitters 3] [--out docs/study]

One factor at a time around config/scenes/default.yaml as it stands (the sweeps integrator, its substeps,
sweeps and rotation iterations, the spacing, the output step dt with the substep kept, SPH's sound speed,
the cluster radius, the control's liveliness, and the scene's file at each `quality` preset;
`integrator: explicit` takes default_explicit.yaml's time and control gains). Each point runs from
--jitters starts (the ball's centre moved by up to half a spacing each way, which samples another set of
particles) two scenes: the drop (the default material without its
keyframe, DROP_SECONDS) and the keyframed default (to KEYED_SECONDS: the star at 0.5 s, then the hold).
Each is measured against the converged runs from the same start (the explicit reference at four times
the substeps its time.adaptive chooses: at the finest spacing the study affords, CONVERGED, for the
heights; at the default's spacing, the same particles, for the shapes), on the material, not the control:
the drop's squash, spring-back and settle heights (relative errors), its shape at the end (Chamfer
distance, spacings), its SPH density error (median |rho / rho0 - 1| at the end) and the kinetic energy it
keeps, and the keyframed run's shape at the keyframe's time and at its end (Chamfer to the converged
run's, spacings; NaN for a point at another spacing, whose particles differ by the sampling alone).
Cost: wall ms per 1/60 s simulated of the keyframed run, fall and impact included (the default's threads,
after warm-up and the first step's set-up; real time is 16.7), and the real-time budget it implies (the
count that would make 1/60 s in 1/60 s, cost taken as linear in the count). Writes OUT/material_runs.csv
(every run), OUT/material.csv (per point: medians over the starts and their spread, max - min) and
OUT/material.png (error against cost, a frontier per integrator, each point labelled); prints the table.
--from-csv redraws both from a material_runs.csv. --quick: a 4 cm ball, short runs, three points and one
start (the test)."""
import argparse
import copy
import math
import os
import statistics
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import table  # noqa: E402  (bench/table.py, however this file is loaded)

DEFAULT_SCENE = os.path.join(ROOT, 'config/scenes/default.yaml')
EXPLICIT_SCENE = os.path.join(ROOT, 'config/scenes/default_explicit.yaml')
FACTORS = {'integrator': ['explicit', 'sweeps'], 'substeps': [1, 2, 4], 'sweeps': [2, 4, 8],
           'rotation_iterations': [1, 3, 8], 'spacing': [0.0126, 0.01, 0.0079], 'dt': (0.5, 1.0, 2.0),
           'sound_speed': [1.5, 3.0, 6.0], 'cluster_radius': [1.5, 1.8, 2.5], 'liveliness': [0.0, 0.5, 1.0],
           'quality': ['fast', 'default', 'accurate']}
QUICK_FACTORS = {'integrator': ['explicit', 'sweeps'], 'sweeps': [2, 4], 'quality': ['fast', 'default']}
CONVERGED = {'refine': 4, 'spacing': 0.0079}  # the explicit reference's; quick: at the default's spacing
DROP_SECONDS, KEYED_SECONDS, SETTLE_SECONDS = 1.2, 0.8, 0.3
HEIGHTS = ('squash', 'spring_back', 'settle')
WARMED = set()  # (integrator, keyframed) of the scenes warmed up in this process
ERRORS = ('squash_error', 'spring_back_error', 'settle_error', 'shape_at_rest', 'density_error', 'kinetic_energy',
          'keyframe_shape', 'after_keyframe_shape')


def base_scenes(quick):
    """The default scene and the explicit reference's as their files give them, as mappings (mesh paths made
    absolute)."""
    from solver.schema import read_yaml
    out = []
    for path in (DEFAULT_SCENE, EXPLICIT_SCENE):
        data = read_yaml(path, 'scene file', 'config/scenes/')
        for kf in data.get('keyframes', []):
            kf['mesh'] = os.path.normpath(os.path.join(os.path.dirname(path), kf['mesh']))
        if quick:
            data['bodies'][0].update(radius=0.04, center=[0.0, 0.0, 0.1])
            data['keyframes'][0].update(time=0.2, fit_volume=True, position=[0.0, 0.0, 0.02])
        out.append(data)
    return out


def at_quality(data, preset):
    """The scene mapping at quality `preset`, its keys spelt out (the `quality` key dropped: a point may then
    change its integrator)."""
    from solver import quality
    out = quality.apply({**copy.deepcopy(data), 'quality': preset})
    del out['quality']
    return out


def default_setting(data):
    """The default scene's own value of every factor (at its own quality preset)."""
    quality = data['quality']
    data = at_quality(data, quality)
    t, sm, sph = data['time'], data['effects']['shape_matching'], data['effects']['sph']
    return {'integrator': t['integrator'], 'substeps': t['substeps'], 'sweeps': t.get('sweeps', 4),
            'rotation_iterations': sm.get('rotation_iterations', 3), 'spacing': data['spacing'], 'dt': t['dt'],
            'sound_speed': sph['sound_speed'], 'cluster_radius': sm['cluster_radius'],
            'liveliness': data['control']['liveliness'], 'quality': quality}


def points(factors, default):
    """(factor, setting) one factor changed at a time, each setting once; the default first. dt's values are
    multiples of the default's."""
    from study import points as one_at_a_time
    factors = {f: [v * default['dt'] for v in values] if f == 'dt' else values for f, values in factors.items()}
    return [('default', dict(default))] + [(f, s) for f, s in one_at_a_time(factors, default) if s != default]


def scene_data(setting, default, bases, offset, converged=None):
    """The default scene (a mapping) at `setting`, its ball moved by `offset` (m); with `converged` (a
    spacing) the converged run instead: the explicit reference at CONVERGED's refinement, that spacing. A
    quality point is the default scene's file with its `quality` changed: what a user gets."""
    own = setting['quality'] if converged is None else default['quality']
    data, explicit = at_quality(bases[0], own), bases[1]
    t = data['time']
    preset_point = own != default['quality']  # the preset's stepping and spacing, as a user gets them
    if not preset_point and (setting['integrator'] == 'explicit' or converged is not None):
        data['time'] = copy.deepcopy(explicit['time'])
        data['control'] = {**copy.deepcopy(explicit['control']), 'liveliness': setting['liveliness']}
        t = data['time']
    elif not preset_point:
        t['substeps'] = max(1, round(setting['substeps'] * setting['dt'] / default['dt']))  # the substep kept
        t['sweeps'] = setting['sweeps']
        data['control']['liveliness'] = setting['liveliness']
    t['dt'] = setting['dt']
    if converged is not None:
        k = CONVERGED['refine']
        limits = t.setdefault('adaptive', {})
        limits.update(cfl=0.4 / k, force=0.25 / k, sound=0.4 / k, max_substeps=64 * k)
        t['substeps'] = k
    if not preset_point:
        data['spacing'] = setting['spacing'] if converged is None else converged
    sm, sph = data['effects']['shape_matching'], data['effects']['sph']
    sm['rotation_iterations'], sm['cluster_radius'] = setting['rotation_iterations'], setting['cluster_radius']
    sph['sound_speed'] = setting['sound_speed']
    body = data['bodies'][0]
    body['center'] = [float(c + o) for c, o in zip(body['center'], offset)]
    return data


def run_scene(data, seconds, at=()):
    """Step a scene (mapping) for `seconds`: its heights, frames kept at the times `at` and the last, wall ms
    per step (after warm-up and prepare), the particle count."""
    from solver.scene import scene_from_dict
    from solver.simulation import Simulation
    sim = Simulation(scene_from_dict(data, source='<material study>', base_dir=ROOT))
    kind = (sim.scene.time.integrator, bool(sim.scene.keyframes))
    if kind not in WARMED:  # the kernels load once a process: each kind of scene is warmed up once
        sim.warm_up()
        WARMED.add(kind)
    sim.prepare()
    steps = int(round(seconds / sim.dt))
    marks = {int(round(a / sim.dt)) for a in at}
    heights, kept = [], {}
    start = time.perf_counter()
    for _ in range(steps):
        frame = sim.step()
        heights.append(float(np.ptp(frame.positions[:, 2])))
        if frame.step in marks:
            kept[frame.step] = frame.positions
    wall = time.perf_counter() - start
    kept['last'] = frame
    return heights, kept, 1e3 * wall / steps, sim.model.count, sim.dt


def drop_measures(heights, frame, dt, rest_density):
    low = int(np.argmin(heights))
    late = max(1, int(round(SETTLE_SECONDS / dt)))
    density = frame.fields.get('density')
    return {'squash': heights[low], 'spring_back': max(heights[low:]), 'settle': float(np.mean(heights[-late:])),
            'density_error_value': float(np.median(np.abs(density / rest_density - 1.0))) if density is not None
            else math.nan, 'kinetic_energy_value': frame.kinetic_energy}


def measure(data, quick):
    """One run of a point (a mapping): the drop's measures and frames, the keyframed run's frames and cost."""
    drop = copy.deepcopy(data)
    drop.pop('keyframes', None)
    drop.pop('control', None)
    drop_s, keyed_s = (0.5, 0.3) if quick else (DROP_SECONDS, KEYED_SECONDS)
    heights, kept, drop_ms, count, dt = run_scene(drop, drop_s)
    t_key = data['keyframes'][0]['time']
    _, keyed, keyed_ms, _, _ = run_scene(data, keyed_s, at=(t_key,))
    key_step = int(round(t_key / dt))
    return ({**drop_measures(heights, kept['last'], dt, data.get('density', 1000.0)), 'particles': count,
             'ms_per_step': keyed_ms, 'drop_ms_per_step': drop_ms,
             'budget': count * (1e3 * dt) / keyed_ms},
            {'rest': kept['last'].positions, 'key': keyed[key_step], 'after': keyed['last'].positions})


def errors(row, shapes, ref, same, spacing):
    """The row's errors against the converged runs of its start: `ref` (the finest spacing) for the heights,
    `same` (converged at the default's spacing, the same particles: shapes, or None for a point at another
    spacing, whose particles differ by the sampling alone by 0.4 spacings or more, so its shapes are NaN)."""
    from solver.metrics import chamfer
    out = {f'{h}_error': abs(row[h] - ref[h]) / ref[h] for h in HEIGHTS}
    shape = (lambda key: chamfer(shapes[key], same[key]) / spacing) if same is not None else lambda key: math.nan
    out.update(shape_at_rest=shape('rest'), density_error=row['density_error_value'],
               kinetic_energy=row['kinetic_energy_value'], keyframe_shape=shape('key'),
               after_keyframe_shape=shape('after'))
    out['material_error'] = max(out[f'{h}_error'] for h in HEIGHTS)
    return out


def summarise(runs, labels):
    """Per point: the median of each error and cost over its starts, and the spread (max - min) of each. The
    cost compared is wall ms per 1/60 s simulated (`ms_per_sixtieth`: real time is 16.7), whatever the
    point's output step."""
    for r in runs:
        r['ms_per_sixtieth'] = r['ms_per_step'] * (1.0 / 60.0) / r['dt']
    keys = (*ERRORS, 'material_error', 'ms_per_sixtieth', 'ms_per_step', 'budget', 'particles')
    out = []
    for label in labels:
        mine = [r for r in runs if r['point'] == label]
        row = {'point': label, 'factor': mine[0]['factor'], 'integrator': mine[0]['integrator'], 'starts': len(mine)}
        for k in keys:
            values = [r[k] for r in mine if not math.isnan(r[k])]
            row[k] = statistics.median(values) if values else math.nan
            row[f'{k}_spread'] = max(values) - min(values) if values else math.nan
        out.append(row)
    return out


def frontier(rows, cost='ms_per_sixtieth', error='material_error'):
    """Indices of the frontier, cheapest first: the rows no other row beats on both cost and error, less each
    one whose error is not below the last one kept by more than the larger of the two's spread over starts
    (`{error}_spread`, 0 if absent): a step along it is a difference the jittered starts do not make alone."""
    idx = [i for i, r in enumerate(rows) if not any(
        o[cost] <= r[cost] and o[error] <= r[error] and (o[cost] < r[cost] or o[error] < r[error]) for o in rows)]
    kept = []
    spread = lambda r: r.get(f'{error}_spread', 0.0)  # noqa: E731
    for i in sorted(idx, key=lambda i: (rows[i][cost], rows[i][error])):
        if not kept or rows[kept[-1]][error] - rows[i][error] > max(spread(rows[kept[-1]]), spread(rows[i])):
            kept.append(i)
    return kept


def plot(rows, out):
    """Error against cost, each point labelled (the labels staggered along the cost axis), its spread over
    starts as a bar, a frontier per integrator, the default and the quality presets marked."""
    plt = table.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    offsets = [(4, 4), (4, -10), (-6, 10), (-6, -16)]
    for ax, error, title in ((axes[0], 'material_error', "the drop: worst of squash, spring-back, settle (relative)"),
                             (axes[1], 'keyframe_shape', 'the keyframed run: shape at the keyframe (spacings)')):
        for integrator, style in (('sweeps', 's'), ('explicit', 'o')):
            sel = [r for r in rows if r['integrator'] == integrator and not math.isnan(r[error])]
            if not sel:
                continue
            bars = ax.errorbar([r['ms_per_sixtieth'] for r in sel], [r[error] for r in sel],
                               yerr=[r[f'{error}_spread'] / 2 for r in sel], fmt=style, label=integrator, alpha=0.8)
            front = [sel[i] for i in frontier(sel, error=error)]
            ax.plot([r['ms_per_sixtieth'] for r in front], [r[error] for r in front], '-', alpha=0.5,
                    color=bars[0].get_color(), label=f'{integrator} frontier (steps larger than the spread)')
        shown = sorted((r for r in rows if not math.isnan(r[error])), key=lambda r: r['ms_per_sixtieth'])
        for k, r in enumerate(shown):
            ax.annotate(r['point'], (r['ms_per_sixtieth'], r[error]), fontsize=6, xytext=offsets[k % len(offsets)],
                        textcoords='offset points', ha='left' if offsets[k % len(offsets)][0] > 0 else 'right')
        for r in shown:
            if r['point'] == 'default':
                ax.plot(r['ms_per_sixtieth'], r[error], '*', markersize=16, color='gold', markeredgecolor='k',
                        label='the default (quality default)')
            elif r['factor'] == 'quality':
                ax.plot(r['ms_per_sixtieth'], r[error], 'D', markersize=10, fillstyle='none', color='k',
                        label=r['point'])
        ax.axvline(1e3 / 60.0, color='grey', linestyle=':', label='real time (16.7 ms)')
        ax.set(xscale='log', yscale='log', xlabel="wall ms per 1/60 s simulated, at the point's particle count",
               ylabel=error, title=title)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'material.png'), dpi=90)


def report(rows):
    """The table: per point its cost, budget and errors (medians over its starts) and the spread of the worst
    height error."""
    print(f"\n{'point':24s}{'ms/60th':>9}{'budget':>8}{'squash':>9}{'spring':>9}{'settle':>9}{'rest sh.':>9}"
          f"{'key sh.':>9}{'after':>9}{'starts':>7}  spread of the worst height error")
    for r in rows:
        print(f"{r['point']:24s}{r['ms_per_sixtieth']:9.1f}{r['budget']:8.0f}{100 * r['squash_error']:8.1f}%"
              f"{100 * r['spring_back_error']:8.1f}%{100 * r['settle_error']:8.1f}%{r['shape_at_rest']:9.2f}"
              f"{r['keyframe_shape']:9.2f}{r['after_keyframe_shape']:9.2f}{r['starts']:7d}  "
              f"{100 * r['material_error_spread']:.1f}%")
    for integrator in ('sweeps', 'explicit'):
        sel = [r for r in rows if r['integrator'] == integrator]
        print(f'frontier, {integrator}: ' + ' -> '.join(
            f"{sel[i]['point']} ({sel[i]['ms_per_sixtieth']:.1f} ms, {100 * sel[i]['material_error']:.1f}%)"
            for i in frontier(sel)))


def label(factor, setting):
    value = setting[factor] if factor != 'default' else ''
    if factor == 'dt':
        return f'dt 1/{round(1 / value)}'
    return 'default' if factor == 'default' else f'{factor} {value:g}' if isinstance(value, float) else \
        f'{factor} {value}'


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='a small ball, three points, one start (the test)')
    p.add_argument('--jitters', type=int, default=3)
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/study'))
    p.add_argument('--from-csv', metavar='CSV', help="the points' table and figure again from an earlier material_runs.csv")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.from_csv:
        import csv

        from study import number
        with open(args.from_csv, newline='') as f:
            runs = [{k: number(v) for k, v in r.items()} for r in csv.DictReader(f)]
        return finish(runs, args.out)
    from solver.scene import TIME
    bases = base_scenes(args.quick)
    default = default_setting(bases[0])
    pts = points(QUICK_FACTORS if args.quick else FACTORS, default)
    jitters = 1 if args.quick else args.jitters
    rng = np.random.default_rng(0)
    offsets = [np.zeros(3)] + [rng.uniform(-0.5, 0.5, 3) * default['spacing'] for _ in range(jitters - 1)]
    runs, started = [], time.perf_counter()
    for j, offset in enumerate(offsets):
        same, same_shapes = measure(scene_data(default, default, bases, offset, default['spacing']), args.quick)
        ref = same
        if not args.quick:
            ref, _ = measure(scene_data(default, default, bases, offset, CONVERGED['spacing']), args.quick)
        print(f"start {j}: converged runs, {ref['particles']} and {same['particles']} particles, "
              f"{ref['ms_per_step']:.0f} and {same['ms_per_step']:.0f} ms a step", flush=True)
        for factor, setting in pts:
            data = scene_data(setting, default, bases, offset)
            row, shapes = measure(data, args.quick)
            stepped = {k: data['time'].get(k, TIME.keys[k].default) for k in ('integrator', 'substeps', 'sweeps')}
            row = {'point': label(factor, setting), 'factor': factor, 'start': j, **setting, **stepped,
                   'spacing': data['spacing'], **row}  # a preset's own stepping and spacing
            on_lattice = same_shapes if data['spacing'] == default['spacing'] else None
            row.update(errors(row, shapes, ref, on_lattice, default['spacing']))
            runs.append(row)
            print(f"  {row['point']:24s} squash {100 * row['squash_error']:5.1f}%  spring-back "
                  f"{100 * row['spring_back_error']:5.1f}%  settle {100 * row['settle_error']:5.1f}%  keyframe shape "
                  f"{row['keyframe_shape']:.2f}  {row['ms_per_step']:.1f} ms a step", flush=True)
    rows = finish(runs, args.out)
    print(f'{time.perf_counter() - started:.0f} s; csv and figure: {args.out}')
    return rows


def finish(runs, out):
    """The points' table from the runs, both CSVs, the figure and the printed table."""
    rows = summarise(runs, list(dict.fromkeys(r['point'] for r in runs)))
    table.write_csv(runs, os.path.join(out, 'material_runs.csv'), echo=False)
    table.write_csv(rows, os.path.join(out, 'material.csv'), echo=False)
    plot(rows, out)
    report(rows)
    return rows


if __name__ == '__main__':
    main()
