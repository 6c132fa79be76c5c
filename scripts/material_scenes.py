"""The example scenes of several materials run through and measured, for docs/materials.md:

    .venv/bin/python scripts/material_scenes.py [SCENE ...] [--csv docs/materials/figures.csv]

Each scene (default: ball_on_puddle, layers, pour_on_block) runs its time.steps. At its last step, per
material: its particles, its volume against its rest volume (sum of m_i / rho_i, SPH's density, over
sum of m_i / rho0: under 1 where it is compressed, over 1 at a free surface, where the density sum lacks
neighbours), its lowest and highest particle, its fastest, its share on the floor (within a spacing); per
pair of materials, the upper one's share below the lower one's surface (solver.metrics.below_surface: the
lower one being the one whose particles lie lower on average; it counts too what lies on the floor under
the lower one's overhang) and each one's share mixed into the other (solver.metrics.mixed_in, over a
kernel support: 0 where they only touch)."""
import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from solver.metrics import below_surface, mixed_in  # noqa: E402
from solver.scene import load_scene  # noqa: E402
from solver.simulation import Simulation  # noqa: E402

SCENES = ('ball_on_puddle', 'layers', 'pour_on_block')


def figures(sim, frame):
    """Per material of the frame (name -> dict of figures), and per pair (upper, lower) -> share below."""
    label, x = frame.fields['material'], frame.positions
    rho = sim.state.in_step0_order(sim.effects['sph'].density) if 'sph' in sim.effects else None
    mass = sim.state.in_step0_order(sim.state.mass).astype(np.float64)
    rest = {m.name: m.density for m in sim.model.materials} or {frame.materials[0]: sim.model.rest_density}
    out = {}
    for k in np.unique(label):
        name, own = frame.materials[k], label == k
        volume = float((mass[own] / rho[own]).sum()) if rho is not None else float('nan')
        out[name] = {'particles': int(own.sum()), 'volume ratio': volume / float(mass[own].sum() / rest[name]),
                     'lowest m': float(x[own, 2].min()), 'highest m': float(x[own, 2].max()),
                     'fastest m/s': float(frame.fields['speed'][own].max()),
                     'on the floor': float(np.mean(x[own, 2] < sim.model.spacing)), 'mean z': float(x[own, 2].mean())}
    pairs = {}
    names = sorted(out, key=lambda n: out[n]['mean z'])
    support = 2.0 * sim.model.spacing
    for a, lower in enumerate(names):
        for upper in names[a + 1:]:
            up, low = label == frame.materials.index(upper), label == frame.materials.index(lower)
            pairs[(upper, lower)] = (below_surface(x, low, up, sim.model.spacing), mixed_in(x, up, low, support),
                                     mixed_in(x, low, up, support))
    return out, pairs


def run(path):
    sim = Simulation(load_scene(path))
    frame = sim.frame()
    for _ in range(sim.scene.time.steps):
        frame = sim.step()
    return sim, frame


def rows(name, sim, frame):
    """The CSV rows of one scene: one per material, its share below each lower material's surface."""
    per, pairs = figures(sim, frame)
    out = []
    for material, f in per.items():
        below = {lower: s for (upper, lower), (s, _, _) in pairs.items() if upper == material}
        mixed = {other: s for (upper, lower), (_, up, low) in pairs.items()
                 for other, s in ((lower, up), (upper, low)) if material in (upper, lower) and other != material}
        out.append({'scene': name, 'time s': round(frame.time, 4), 'material': material,
                    **{k: v for k, v in f.items() if k != 'mean z'},
                    'below the surface of': '; '.join(f'{lower} {share:.4f}' for lower, share in below.items()),
                    'mixed into': '; '.join(f'{other} {share:.4f}' for other, share in mixed.items())})
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('scenes', nargs='*', default=SCENES)
    p.add_argument('--csv', default=os.path.join(ROOT, 'docs', 'materials', 'figures.csv'))
    args = p.parse_args(argv)
    sys.path.insert(0, os.path.join(ROOT, 'bench'))
    import table
    out = []
    for name in args.scenes:
        sim, frame = run(os.path.join(ROOT, 'config', 'scenes', f'{name}.yaml'))
        out += rows(name, sim, frame)
    table.write_csv(out, args.csv)
    keys = list(out[0])
    print('| ' + ' | '.join(keys) + ' |')
    print('|' + '---|' * len(keys))
    for r in out:
        print('| ' + ' | '.join(f'{v:.3g}' if isinstance(v, float) else str(v) for v in (r[k] for k in keys)) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
