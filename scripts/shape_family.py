"""Keyframe shapes the project never shipped, generated with trimesh: boxes and cylinders of a given volume from
4x wider than tall to 4x taller than wide, standing, lying and turned, each resting on the floor at its time,
one at a time (the paper experiment's chain is the project's test of a second one). Run, it measures the dial
on them (issue 42: a 60 cm column due 0.45 s arrived 1.2 spacings off at the default dial), not only on the
paper experiment's six variants:

    .venv/bin/python scripts/shape_family.py [--dues 0.25 0.3 ...] [--dials 0.5 ...] [--out DIR]

Each shape of the ball's volume, due at each time on the default scene (the ball lands about 0.2 s), at each
liveliness: the RMS at its time in spacings. Prints the worst of the family per due time and dial and writes
OUT/family.csv (every run; default docs/liveliness). One start each, 2 numba threads, about 3 s a run.

    shapes = family(0.01)                       # Shape: name, mesh (centred), orientation, aspect
    kf = keyframe(shapes[0], write(shapes[0], folder), 0.45)
"""
import argparse
import math
import os
import sys
import tempfile
from dataclasses import dataclass, replace

import trimesh

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT, os.path.join(ROOT, 'bench')]

import table  # noqa: E402

from solver.keyframes.keyframe import Keyframe  # noqa: E402
from solver.rotation import rotation_matrix  # noqa: E402

ASPECTS = (0.25, 0.5, 1.0, 2.0, 4.0)  # height over width (a cylinder's width is its diameter)
LYING = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)  # 90 degrees about y: the axis along x
# lying, then 45 degrees about z: the axis between x and y, so that no face lines up with the lattice
TURNED = (math.sqrt(0.5) * math.cos(math.pi / 8), -math.sqrt(0.5) * math.sin(math.pi / 8),
          math.sqrt(0.5) * math.cos(math.pi / 8), math.sqrt(0.5) * math.sin(math.pi / 8))
POSES = {'standing': (1.0, 0.0, 0.0, 0.0), 'lying': LYING, 'turned': TURNED}


@dataclass(frozen=True)
class Shape:
    name: str          # e.g. 'cylinder 4:1 standing'
    mesh: object       # trimesh.Trimesh, centred on its centroid, of the volume asked
    orientation: tuple
    aspect: float      # height over width, before it is turned

    def rest_height(self):
        """The height of the centroid above the floor when it lies on it, turned."""
        turned = self.mesh.vertices @ rotation_matrix(self.orientation).T
        return float(-turned[:, 2].min())


def _label(aspect):
    return f'{aspect:g}:1' if aspect >= 1.0 else f'1:{1.0 / aspect:g}'


def family(volume, aspects=ASPECTS, poses=tuple(POSES)):
    """Every box and cylinder of `volume` (m^3) at each aspect (height over width) and pose; a pose that turns a
    shape onto itself (the cube lying) is left out."""
    shapes = []
    for aspect in aspects:
        side = (volume / aspect) ** (1.0 / 3.0)
        radius = (volume / (2.0 * math.pi * aspect)) ** (1.0 / 3.0)
        meshes = {'box': trimesh.creation.box(extents=(side, side, aspect * side)),
                  'cylinder': trimesh.creation.cylinder(radius=radius, height=2.0 * radius * aspect, sections=48)}
        for kind, mesh in meshes.items():
            mesh.apply_scale((volume / mesh.volume) ** (1.0 / 3.0))  # the cylinder's 48 sides fall short of it
            mesh.apply_translation(-mesh.center_mass)
            for pose in poses:
                if kind == 'box' and aspect == 1.0 and pose == 'lying':
                    continue
                shapes.append(Shape(f'{kind} {_label(aspect)} {pose}', mesh, POSES[pose], aspect))
    return shapes


def write(shape, folder):
    """The shape's mesh as an STL file in `folder`; its path."""
    path = os.path.join(folder, shape.name.replace(' ', '_').replace(':', 'x') + '.stl')
    shape.mesh.export(path)
    return path


def keyframe(shape, path, time, at=(0.0, 0.0), kf_id=None):
    """A keyframe that puts the shape (its mesh file at `path`) on the floor at (x, y) = `at` by `time`, s."""
    return Keyframe(kf_id or shape.name, path, time=time, position=(at[0], at[1], shape.rest_height()),
                    orientation=shape.orientation)


def measure(scene, shapes, dues, dials, folder):
    """Rows (shape, due, liveliness, RMS in spacings at its time): each shape alone as the scene's keyframe,
    its mesh filled once for all its runs."""
    from solver.keyframes.sampling import sample_keyframe
    from solver.schema import Params
    from solver.simulation import Simulation
    rows = []
    for shape in shapes:
        path, sampled = write(shape, folder), None
        for due in dues:
            kf = keyframe(shape, path, due)
            for dial in dials:
                sim = Simulation(replace(scene, control=Params(scene.control, liveliness=dial), keyframes=[]))
                if sampled is None:
                    sampled = sample_keyframe(kf, sim.keyframe_count(), sim.model.spacing, sim.keyframe_limits())
                sim.add_keyframe(kf, sampled)
                for _ in range(kf.target_step(sim.dt)):
                    frame = sim.step()
                rows.append(dict(shape=shape.name, due=due, liveliness=dial, rms=frame.metrics['rms_spacings']))
                print(f"{shape.name:24s} due {due:g} s  liveliness {dial:g}: {rows[-1]['rms']:.3f}", flush=True)
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config/scenes/default.yaml'))
    p.add_argument('--dues', nargs='*', type=float, default=[0.25, 0.3, 0.35, 0.45, 0.55, 0.65])
    p.add_argument('--dials', nargs='*', type=float, default=[0.5])
    p.add_argument('--volume', type=float, default=0.01, help="m^3 (0.01: the default ball's, the shipped meshes')")
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/liveliness'))
    args = p.parse_args(argv)
    from solver.scene import load_scene
    scene = load_scene(args.scene)
    with tempfile.TemporaryDirectory() as folder:
        rows = measure(scene, family(args.volume), args.dues, args.dials, folder)
    table.write_csv([{**r, 'rms': f"{r['rms']:.4f}"} for r in rows], os.path.join(args.out, 'family.csv'))
    print('| due | liveliness | worst RMS (spacings) | its shape |\n|---|---|---|---|')
    for due in args.dues:
        for dial in args.dials:
            worst = max((r for r in rows if r['due'] == due and r['liveliness'] == dial), key=lambda r: r['rms'])
            print(f"| {due:g} s | {dial:g} | {worst['rms']:.2f} | {worst['shape']} |")


if __name__ == '__main__':
    main()
