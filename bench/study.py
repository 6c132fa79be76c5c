"""What accuracy costs in time: sweep the default keyframed slime and chart cost against accuracy.

    .venv/bin/python bench/study.py [--quick] [--workers 2] [--out docs/study]

One factor at a time around the default slime on the explicit reference
(config/scenes/default_explicit.yaml, 10k particles steered into the star at
0.5 s; the integrator factor's sweeps point is config/scenes/default.yaml): resolution (spacing), the
substeps (time.adaptive's choice times 1, 2, 4), the output time step dt,
SPH sound speed, shape-matching lag, cluster radius and rotation iterations,
the control method and the integrator. The material is given in seconds, so dt compares
time steps, not materials. Each run goes to the keyframe and measures its cost (wall
seconds per simulated second, ms per step by part) and its accuracy (RMS and
Chamfer to the keyframe in spacings, median density error, the kinetic +
potential energy left, and the Chamfer distance to a reference run at the
finest resolution and substeps). Writes OUT/study.csv, OUT/frontier.png (cost
against RMS with the Pareto set) and OUT/factors.png, and prints the table
and the frontier. Runs are deterministic; their points run on slime-batch's
Dask runner: a local cluster of --workers processes, each with one numba
thread so they do not fight over cores, or the cluster at --scheduler
(--workers 1 without --scheduler: in this process). --quick: a
1,000-particle ball and four points, for the tests."""
import argparse
import csv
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

DEFAULTS = {'integrator': 'explicit', 'spacing': 0.01, 'substeps': 1, 'dt': 0.0166667, 'sound_speed': 3.0, 'lag': 0.1,
            'cluster_radius': 1.8, 'rotation_iterations': 3, 'method': 'reference'}
SWEEP = {'integrator': ['explicit', 'sweeps'], 'spacing': [0.016, 0.0126, 0.01, 0.0079], 'substeps': [1, 2, 4],
         'dt': [0.004, 0.0166667, 0.0333333],
         'sound_speed': [1.5, 3.0, 6.0], 'lag': [0.02, 0.05, 0.1, 0.2], 'cluster_radius': [1.5, 1.8, 2.5],
         'rotation_iterations': [1, 2, 3, 8], 'method': ['direct', 'blend', 'reference']}
REFERENCE = {'spacing': 0.0079, 'substeps': 4}  # the finest resolution and time step of the sweep (explicit)
QUICK = {'integrator': ['explicit', 'sweeps'], 'spacing': [0.02, 0.016], 'method': ['direct', 'reference']}


def points(sweep, defaults=DEFAULTS):
    """The sweep's settings, one factor of `defaults` changed at a time, each setting once."""
    seen, out = set(), []
    for factor, values in sweep.items():
        for value in values:
            setting = {**defaults, factor: value}
            key = tuple(sorted(setting.items()))
            if key not in seen:
                seen.add(key)
                out.append((factor, setting))
    return out


def build(setting, radius):
    """The default scene of the setting's integrator (bench_step.SCENES) at a setting. The material is in
    seconds, so dt is only the output step; `substeps` multiplies the substeps time.adaptive chooses (its limits
    divided by it) and, with the sweeps integrator, the least it takes (time.substeps)."""
    from solver.scene import load_scene
    from solver.schema import Params
    from bench_step import SCENES
    base = load_scene(SCENES[setting['integrator']])
    body = type(base.bodies[0])(base.bodies[0], radius=radius)
    effects = dict(base.effects)
    effects['sph'] = Params(effects['sph'], sound_speed=setting['sound_speed'])
    effects['shape_matching'] = Params(effects['shape_matching'], lag_time=setting['lag'],
                                       cluster_radius=setting['cluster_radius'],
                                       rotation_iterations=setting['rotation_iterations'])
    n, limits = setting['substeps'], base.time.adaptive
    keyframes = [replace(kf, fit_volume=True) for kf in base.keyframes]
    adaptive = Params(limits, cfl=limits.cfl / n, force=None if limits.force is None else limits.force / n,
                      sound=None if limits.sound is None else limits.sound / n, max_substeps=limits.max_substeps * n)
    least = base.time.substeps * n if setting['integrator'] == 'sweeps' else base.time.substeps
    return replace(base, spacing=setting['spacing'], bodies=[body], effects=effects, keyframes=keyframes,
                   time=Params(base.time, dt=setting['dt'], substeps=least, adaptive=adaptive),
                   control=Params(base.control, method=setting['method']))


def run(job):
    """One point: simulate to the keyframe and measure; returns (row, final positions)."""
    factor, setting, radius = job
    from solver.frame import KeyframeReached
    from solver.simulation import Simulation
    scene = build(setting, radius)
    sim = Simulation(scene)
    warm = sim.warm_up()
    mass = sim.model.mass.astype(np.float64)
    energy0 = float(np.sum(mass * 9.81 * sim.model.rest_positions[:, 2]))
    steps = int(round(scene.keyframes[0].target_time(sim.dt) / sim.dt))  # to the keyframe
    hits = []
    start = time.perf_counter()
    for _ in range(steps):
        frame = sim.step()
        hits += [e for e in frame.events if isinstance(e, KeyframeReached)]
    wall = time.perf_counter() - start
    hit = hits[0].fields()
    density = frame.fields['density'] / sim.model.rest_density
    energy = frame.kinetic_energy + float(np.sum(mass * 9.81 * frame.positions[:, 2]))
    row = {'factor': factor, **setting, 'particles': sim.model.count, 'steps': steps,
           'wall_s_per_sim_s': wall / frame.time, 'ms_per_step': 1e3 * wall / steps, 'warm_up_s': warm,
           **{f'{k}_ms': 1e3 * v / steps for k, v in sim.seconds.items()},
           'rms_spacings': hit['rms_spacings'], 'chamfer_spacings': hit['chamfer_spacings'],
           'rms_mm': 1e3 * hit['rms'], 'chamfer_mm': 1e3 * hit['chamfer'],
           'density_error': float(np.median(np.abs(density - 1.0))), 'energy_left': energy / energy0}
    return row, frame.positions


def pareto(rows, cost='wall_s_per_sim_s', error='rms_mm'):
    """Indices of the rows no other row beats on both cost and error (lower is better), cheapest first."""
    keep = [i for i, r in enumerate(rows)
            if not any((o[cost] <= r[cost] and o[error] <= r[error]) and (o[cost] < r[cost] or o[error] < r[error])
                       for o in rows)]
    return sorted(keep, key=lambda i: rows[i][cost])


def cost_of_halving(rows, front, cost='wall_s_per_sim_s', error='rms_mm'):
    """Along the frontier, how many times the cost grows when the error halves (a log-log fit), or None."""
    if len(front) < 2:
        return None
    c = np.log([rows[i][cost] for i in front])
    e = np.log([rows[i][error] for i in front])
    if np.ptp(e) == 0:
        return None
    slope = np.polyfit(e, c, 1)[0]  # d log cost / d log error, negative on a frontier
    return float(2.0 ** (-slope))


def panel(rows, factor):
    """The rows that vary `factor`, with the default setting's row in its place in the sweep."""
    default = [r for r in rows if all(r.get(k) == v for k, v in DEFAULTS.items())]
    sel = [r for r in rows if r['factor'] == factor] + [r for r in default if r['factor'] != factor]
    order = {v: k for k, v in enumerate(SWEEP.get(factor, []))}
    return sorted(sel, key=lambda r: order.get(r[factor], len(order)))


def plot(rows, front, out):
    plt = table.pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    for factor in dict.fromkeys(r['factor'] for r in rows):
        sel = [r for r in rows if r['factor'] == factor]
        ax.scatter([r['wall_s_per_sim_s'] for r in sel], [r['rms_mm'] for r in sel], label=factor)
    ax.plot([rows[i]['wall_s_per_sim_s'] for i in front], [rows[i]['rms_mm'] for i in front], 'k--',
            label='Pareto frontier')
    ax.set_xscale('log')
    ax.set_xlabel('wall seconds per simulated second (lower is cheaper)')
    ax.set_ylabel('keyframe RMS, mm (lower is more accurate)')
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'frontier.png'), dpi=110)
    factors = list(dict.fromkeys(r['factor'] for r in rows))
    fig, axes = plt.subplots(1, len(factors), figsize=(3.2 * len(factors), 3.2), squeeze=False)
    for ax, factor in zip(axes[0], factors):
        sel = panel(rows, factor)
        labels = [str(r[factor]) for r in sel]
        ax.bar(labels, [r['rms_mm'] for r in sel], color='tab:blue')
        ax.set_title(factor)
        ax.set_ylabel('RMS, mm')
        twin = ax.twinx()
        twin.plot(labels, [r['wall_s_per_sim_s'] for r in sel], 'o-', color='tab:red')
        twin.set_ylabel('wall s / sim s', color='tab:red')
        twin.set_ylim(bottom=0)
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'factors.png'), dpi=110)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--quick', action='store_true', help='a small ball and four points (for the tests)')
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--scheduler', help='address of a running Dask scheduler (default: a local cluster)')
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/study'))
    p.add_argument('--from-csv', metavar='CSV', help='redraw the plots and the frontier of an earlier study.csv')
    args = p.parse_args(argv)
    if args.from_csv:
        with open(args.from_csv, newline='') as f:
            rows = [{k: number(v) for k, v in r.items()} for r in csv.DictReader(f)]
        return finish(rows, None, args.out)
    radius = 0.06 if args.quick else 0.134
    reference = dict(DEFAULTS, **REFERENCE) if not args.quick else dict(DEFAULTS, spacing=0.012, substeps=2)
    jobs = [(f, s, radius) for f, s in points(QUICK if args.quick else SWEEP)] + [('reference', reference, radius)]
    if args.workers > 1 or args.scheduler:
        from slime_ros.batch.cli import client_for
        client, cluster = client_for(args.scheduler, args.workers)
        try:
            results = client.gather(client.map(run, jobs, pure=False))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        results = [run(job) for job in jobs]
    from solver.metrics import chamfer
    *measured, (ref_row, ref_x) = results
    rows = []
    for (row, x) in measured:
        row['chamfer_to_reference_spacings'] = chamfer(x, ref_x) / DEFAULTS['spacing']
        rows.append(row)
    table.write_csv(rows, os.path.join(args.out, 'study.csv'), echo=False)
    return finish(rows, ref_row, args.out)


def number(text):
    """A CSV cell back as int, float or str."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def finish(rows, ref_row, out):
    """Plots, table and frontier of the measured rows."""
    os.makedirs(out, exist_ok=True)
    front = pareto(rows)
    plot(rows, front, out)
    print(f"{'factor':20s}{'setting':>10s}{'particles':>10s}{'wall/sim':>10s}{'RMS mm':>8s}{'spacings':>9s}"
          f"{'Chamfer':>8s}{'to ref':>8s}{'rho err':>8s}")
    for i, r in enumerate(rows):
        mark = ' *' if i in front else ''
        print(f"{r['factor']:20s}{str(r[r['factor']]):>10s}{r['particles']:>10d}{r['wall_s_per_sim_s']:>10.2f}"
              f"{r['rms_mm']:>8.2f}{r['rms_spacings']:>9.2f}{r['chamfer_spacings']:>8.2f}"
              f"{r['chamfer_to_reference_spacings']:>8.2f}{r['density_error']:>8.3f}{mark}")
    halving = cost_of_halving(rows, front)
    if ref_row is not None:
        print(f"reference run: {ref_row['particles']} particles, {ref_row['substeps']} substeps, "
              f"{ref_row['wall_s_per_sim_s']:.1f} wall s per sim s")
    print('Pareto frontier (* above), cheapest first: '
          + '; '.join(f"{rows[i]['factor']}={rows[i][rows[i]['factor']]}" for i in front))
    if halving is not None and math.isfinite(halving):
        print(f'along the frontier, halving the keyframe RMS costs {halving:.1f}x the time')
    print(f'csv and plots: {out}')
    return rows, front


if __name__ == '__main__':
    main()
