"""Figures of the collider example scenes (config/scenes/push_sphere, gripper_lift, spatula_scoop, plate_weigh),
under each integrator, as a markdown table on stdout and a CSV file.

    .venv/bin/python scripts/collider_figures.py [--integrator explicit|sweeps|both] [--steps N]
                                                 [--csv bench/results/colliders_figures.csv]

Each scene runs on the solver alone (Simulation.from_file's scene; explicit: its time block replaced by the
one of config/scenes/default_explicit.yaml, as test/stability/conftest.py does). Per scene and integrator:

* penetration: the deepest particle any collider's report left inside after a substep, in spacings, and the
  same re-measured here from each frame's positions against the analytic box, sphere or plane at the reported
  pose (plain numpy; other shapes are not re-measured);
* force: per collider, the largest and the last |force| the slime put on it, N;
* plate_weigh: the plate's mean vertical force over the last 0.5 s over M g, and its per-step spread there
  (standard deviation over M g);
* momentum: for a scene without walls (the walls do not report their impulse), the largest over steps of
  |dP - M g dt - sum of the colliders' impulses| over M g dt;
* lifts (gripper_lift, spatula_scoop): at the end, the share of particles more than half a spacing above the
  floor and the lowest particle's height; for the scoop also the share on the blade (over it, at most a spacing
  past its edges, above its top face);
* density: |rho / rho0 - 1| of every particle over the scene's contact window (the gripper's squeeze, the
  scoop's slide, the push, the plate's last 0.5 s), median and max.

A figure table, not a test: test/test_collider_scenes.py holds the claims."""
import argparse
import os
import sys
from dataclasses import replace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))

import table  # noqa: E402

from solver.scene import load_scene  # noqa: E402
from solver.schema import Params  # noqa: E402
from solver.simulation import Simulation  # noqa: E402

SCENES = {  # name -> the contact window for the density error, s
    'push_sphere': (0.5, 1.0),
    'gripper_lift': (0.7, 0.9),
    'spatula_scoop': (0.4, 0.93),
    'plate_weigh': (1.0, 1.5),
}
LIFTS = ('gripper_lift', 'spatula_scoop')


def scene_file(name):
    return os.path.join(ROOT, 'config', 'scenes', f'{name}.yaml')


def under(scene, integrator):
    """The scene on this integrator: explicit takes the explicit reference's substep limits."""
    if integrator == 'explicit' and scene.time.integrator == 'sweeps':
        reference = load_scene(scene_file('default_explicit')).time
        time = Params(scene.time, integrator='explicit', substeps=reference.substeps, adaptive=reference.adaptive)
    else:
        time = Params(scene.time, integrator=integrator)
    return replace(scene, time=time)


def rotation(q):
    """The rotation matrix (local -> world) of a unit quaternion [w, x, y, z]."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def local(x, report):
    """Positions in the collider's frame at its reported pose."""
    return (np.asarray(x, np.float64) - np.array(report.position)) @ rotation(report.orientation)


def depth(x, report, shape):
    """How far each particle is inside the shape at the reported pose (None: a shape not re-measured)."""
    p = local(x, report)
    if shape.shape == 'box':
        q = np.abs(p) - 0.5 * np.asarray(shape.size)
        return np.maximum(-(np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)), 0.0)
    if shape.shape == 'sphere':
        return np.maximum(shape.radius - np.linalg.norm(p, axis=1), 0.0)
    if shape.shape == 'plane':
        return np.maximum(-p[:, 2], 0.0)
    return None


def on_blade(x, report, shape, spacing):
    """Particles over the box (at most a spacing past its edges) and above its top face."""
    p = local(x, report)
    half = 0.5 * np.asarray(shape.size)
    return (np.abs(p[:, :2]) <= half[:2] + spacing).all(axis=1) & (p[:, 2] >= half[2] - 1e-4)


def measure(name, integrator, steps=None):
    """Run one scene under one integrator; its row of figures."""
    scene = under(load_scene(scene_file(name)), integrator)
    sim = Simulation(scene)
    shapes = {s.name: s for s in scene.effects['colliders'].shapes}
    spacing, dt, g = scene.spacing, scene.time.dt, np.array(scene.effects['gravity'].g, np.float64)
    mass = sim.state.mass.astype(np.float64)
    weight_impulse = mass.sum() * np.linalg.norm(g) * dt
    walls = 'boundary' in sim.effects
    window = SCENES[name]
    steps = steps or scene.time.steps
    reported = remeasured = residual = 0.0
    forces, densities = [], []
    for _ in range(steps):
        before = mass @ sim.state.v.astype(np.float64)
        frame = sim.step()
        reports = frame.reports['colliders']
        gained = mass @ sim.state.v.astype(np.float64) - before
        given = sum(-np.array(r.force) * dt for r in reports)
        residual = max(residual, float(np.abs(gained - given - mass.sum() * g * dt).max()) / weight_impulse)
        forces.append([np.array(r.force) for r in reports])
        for r in reports:
            reported = max(reported, r.penetration / spacing)
            inside = depth(frame.positions, r, shapes[r.name])
            if inside is not None:
                remeasured = max(remeasured, float(inside.max()) / spacing)
        if 'sph' in sim.effects and window[0] - 1e-9 <= frame.time <= window[1] + 1e-9:
            densities.append(np.abs(sim.effects['sph'].density[:sim.model.count] / sim.model.rest_density - 1.0))
    forces = np.array(forces)  # (steps, colliders, 3)
    row = {'scene': name, 'integrator': integrator, 'particles': sim.model.count, 'steps': steps,
           'penetration_reported': reported, 'penetration_remeasured': remeasured}
    for k, r in enumerate(reports):
        size = np.linalg.norm(forces[:, k], axis=1)
        row[f'force_peak_N[{r.name}]'] = float(size.max())
        row[f'force_final_N[{r.name}]'] = float(size[-1])
    if name == 'plate_weigh':
        last = -forces[-int(round(0.5 / dt)):, 0, 2] / (weight_impulse / dt)
        row['weight_ratio'] = float(last.mean())
        row['weight_spread'] = float(last.std())
    row['momentum_residual'] = '' if walls else residual
    if name in LIFTS:
        z = frame.positions[:, 2]
        row['share_above_floor'] = float((z > 0.5 * spacing).mean())
        row['lowest_m'] = float(z.min())
        if name == 'spatula_scoop':
            blade = next(r for r in reports if r.name == 'spatula')
            row['share_on_blade'] = float(on_blade(frame.positions, blade, shapes['spatula'], spacing).mean())
    if densities:
        pooled = np.concatenate(densities)
        row['density_err_median'] = float(np.median(pooled))
        row['density_err_max'] = float(pooled.max())
    return row


def _cell(value):
    if isinstance(value, float):
        return f'{value:.3g}' if abs(value) < 1e-2 and value != 0.0 else f'{value:.3f}'
    return str(value)


def markdown(rows):
    """The rows as one markdown table: per-collider forces in one cell each (peak / final, N)."""
    out = []
    for row in rows:
        cells = {k: v for k, v in row.items() if not k.startswith('force_')}
        names = [k[len('force_peak_N['):-1] for k in row if k.startswith('force_peak_N[')]
        cells['force peak / final (N)'] = '; '.join(
            f"{n} {row[f'force_peak_N[{n}]']:.2f} / {row[f'force_final_N[{n}]']:.2f}" for n in names)
        out.append(cells)
    keys = list(dict.fromkeys(k for r in out for k in r))
    lines = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    lines += ['| ' + ' | '.join(_cell(r.get(k, '')) for k in keys) + ' |' for r in out]
    return '\n'.join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--integrator', choices=('explicit', 'sweeps', 'both'), default='both')
    parser.add_argument('--steps', type=int, default=None, help="steps per scene (default: each scene's time.steps)")
    parser.add_argument('--csv', default=os.path.join(ROOT, 'bench', 'results', 'colliders_figures.csv'))
    parser.add_argument('--scenes', nargs='+', choices=tuple(SCENES), default=list(SCENES))
    args = parser.parse_args(argv)
    integrators = ('explicit', 'sweeps') if args.integrator == 'both' else (args.integrator,)
    rows = [measure(name, integrator, args.steps) for name in args.scenes for integrator in integrators]
    print(markdown(rows))
    print('penetration in spacings; momentum residual over M g dt (empty: the scene has walls); density error '
          '|rho/rho0 - 1| over the contact window')
    table.write_csv(rows, args.csv)


if __name__ == '__main__':
    main()
