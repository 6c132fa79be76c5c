"""Keyframe shapes the project never shipped, generated with trimesh: boxes and cylinders of a given volume from
4x wider than tall to 4x taller than wide, standing, lying and turned, each resting on the floor at its time,
alone (due 0.1 to 0.5 s after the ball lands) and as the second of two (due 0.1 to 0.5 s after a block the ball
is first steered to). Run, it measures the dial on them (issue 42: a 60 cm column due 0.45 s arrived 1.2 spacings
off at the default dial), not only on the paper experiment's six variants:

    .venv/bin/python scripts/shape_family.py [--cases alone second] [--afters 0.1 ...] [--dials 0 0.5 1]
                                             [--starts 3] [--worst 3] [--out DIR]
    .venv/bin/python scripts/shape_family.py --table docs/liveliness/family.csv   # its tables again

Each shape of the ball's volume on the default scene, at each liveliness: the RMS at its time in spacings. The
`--worst` worst shapes of each case, time and dial run again from `--starts` - 1 jittered starts (the ball moved
by up to half a spacing along each axis: the lattice meets the floor and the keyframe's sampling otherwise, the
fall lasts a little longer or shorter). Prints the worst of the family per case, time and dial against the
promise (0.25 spacings at the default dial 0.5, 0.15 at 0) and per aspect ratio and time, and writes
OUT/family.csv (every run; default docs/liveliness), which scripts/liveliness_frontier.py shows beside the
paper's variants. About 2 s a run on one numba thread: each case takes some 20 minutes.

    shapes = family(0.01)                       # Shape: name, mesh (centred), orientation, aspect
    kf = keyframe(shapes[0], write(shapes[0], folder), 0.45)
"""
import argparse
import csv
import math
import os
import sys
import tempfile
from dataclasses import dataclass, replace

import numpy as np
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
IMPACT = 0.2  # s: the default ball has landed (it touches the floor at 0.155 s and is squashed flattest at 0.22)
AFTERS = (0.1, 0.2, 0.3, 0.4, 0.5)  # s after the impact (alone) or after the first keyframe (second of two)
FIRST = ('box 1:1 standing', 0.3)  # the first of two: the block nearest the ball's shape, due 0.1 s after impact
PROMISE = {0.0: 0.15, 0.5: 0.25}  # spacings at the keyframe's time, by liveliness (issue 42)
LATEST = 3.0  # s past its time a keyframe's turn must have come (control.max_lateness is 1 s per keyframe)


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


def jittered(scene, start):
    """The scene with its bodies moved by up to half a spacing along each axis, seeded by `start` (0: as it is)."""
    if start == 0:
        return scene
    from solver.schema import Params
    shift = np.random.default_rng(start).uniform(-0.5, 0.5, 3) * scene.spacing
    return replace(scene, bodies=[Params(b, center=tuple(float(c) for c in np.add(b.center, shift)))
                                  for b in scene.bodies])


def keyframes(shape, path, case, after, first):
    """The keyframes of one run: the shape alone, due `after` s after the impact; or second, due `after` s after
    the `first` keyframe."""
    if case == 'alone':
        return [keyframe(shape, path, IMPACT + after)]
    return [first, keyframe(shape, path, first.time + after, kf_id='second')]


class Sampler:
    """Each keyframe mesh filled once per particle count (a jittered ball may hold a few more or fewer)."""

    def __init__(self):
        self.done = {}

    def __call__(self, kf, sim):
        from solver.keyframes.sampling import sample_keyframe
        key = (kf.mesh, sim.keyframe_count())
        if key not in self.done:
            self.done[key] = sample_keyframe(kf, key[1], sim.model.spacing, sim.keyframe_limits())
        return self.done[key]


def run(scene, kfs, dial, start, sample):
    """(RMS in spacings, late): the last keyframe's at its time, `kfs` steered at liveliness `dial` from start
    `start`, and whether the control announced it late before its time (beyond control.max_speed and
    max_acceleration; one not yet there at its time is announced then, and counts as missed). A keyframe whose
    turn comes after its time (the one before it late) is late, its RMS taken at the first step toward it."""
    from solver.frame import KeyframeReached
    from solver.schema import Params
    from solver.simulation import Simulation
    sim = Simulation(replace(jittered(scene, start), control=Params(scene.control, liveliness=dial), keyframes=[]))
    for kf in kfs:
        sim.add_keyframe(kf, sample(kf, sim))
    last, late, frame = kfs[-1], False, None
    for _ in range(last.target_step(sim.dt)):
        if frame is not None:
            late |= any(e.kind == 'keyframe_late' and e.id == last.id for e in frame.events)
        frame = sim.step()
    for _ in range(round(LATEST / sim.dt)):
        reached = [e.rms_spacings for e in frame.events if isinstance(e, KeyframeReached) and e.keyframe == last.id]
        if reached:
            return reached[0], late
        late, frame = True, sim.step()
    raise RuntimeError(f'{last.id}: not steered toward {LATEST:g} s after its time')


def first_of_two(volume, folder):
    """The first keyframe of the second-of-two runs: FIRST's shape of `volume` at FIRST's time."""
    block = next(s for s in family(volume) if s.name == FIRST[0])
    return keyframe(block, write(block, folder), FIRST[1], kf_id='first')


def measure(scene, shapes, cases, afters, dials, folder, starts=1, worst=0):
    """Rows (shape, case, after, due, liveliness, start, RMS in spacings at its time, late): every shape from the
    scene's start, then the `worst` worst of each case, time and dial on time from starts 1 to `starts` - 1; the
    first of two has the volume of the shapes."""
    sample, paths = Sampler(), {shape.name: write(shape, folder) for shape in shapes}
    first = first_of_two(shapes[0].mesh.volume, folder)
    rows = []

    def one(shape, case, after, dial, start):
        kfs = keyframes(shape, paths[shape.name], case, after, first)
        rms, late = run(scene, kfs, dial, start, sample)
        rows.append(dict(shape=shape.name, case=case, after=after, due=round(kfs[-1].time, 6), liveliness=dial,
                         start=start, rms=rms, late=late))
        print(f"{shape.name:24s} {case:6s} {after:g} s after  liveliness {dial:g}  start {start}: {rms:.3f}"
              + ('  (announced late)' if late else ''), flush=True)

    for case in cases:
        for after in afters:
            for dial in dials:
                for shape in shapes:
                    one(shape, case, after, dial, 0)
                cell = sorted((r for r in rows if (r['case'], r['after'], r['liveliness']) == (case, after, dial)
                               and not r['late']), key=lambda r: -r['rms'])[:worst]
                for r in cell:
                    for start in range(1, starts):
                        one(next(s for s in shapes if s.name == r['shape']), case, after, dial, start)
    return rows


def worst_table(rows):
    """Markdown: per case, time and dial the worst RMS of the family among the keyframes the control's bounds
    allow on time, its shape and start, against the promise; and how many it announced late, with their worst."""
    lines = ['| case | after (s) | due (s) | liveliness | worst on time (spacings) | its shape (start) | promise | '
             'announced late: runs, worst |', '|---|---|---|---|---|---|---|---|']
    for cell in dict.fromkeys((r['case'], r['after'], r['liveliness']) for r in rows):
        mine = [r for r in rows if (r['case'], r['after'], r['liveliness']) == cell]
        on_time, late = [r for r in mine if not r['late']], [r for r in mine if r['late']]
        w = max(on_time, key=lambda r: r['rms']) if on_time else None
        promise = PROMISE.get(cell[2])
        verdict = '' if promise is None or w is None else f"{promise:g} {'met' if w['rms'] < promise else 'MISSED'}"
        found = f"{w['rms']:.3f} | {w['shape']} ({w['start']})" if w else '- | -'
        lates = f"{len(late)}, {max(r['rms'] for r in late):.2f}" if late else '0'
        lines.append(f"| {cell[0]} | {cell[1]:g} | {mine[0]['due']:g} | {cell[2]:g} | {found} | {verdict} | {lates} |")
    return '\n'.join(lines)


def read_rows(path):
    """The rows of a family.csv this script wrote, typed as measure returns them."""
    with open(path, newline='') as f:
        return [dict(r, after=float(r['after']), due=float(r['due']), liveliness=float(r['liveliness']),
                     start=int(r['start']), rms=float(r['rms']), late=r['late'] == 'yes') for r in csv.DictReader(f)]


def tables(rows):
    """Every table this script prints for `rows`."""
    return '\n\n'.join([worst_table(rows)] + [aspect_table(rows, case, dial) for case, dial in
                                               dict.fromkeys((r['case'], r['liveliness']) for r in rows)])


def aspect_table(rows, case, dial):
    """Markdown: for one case and dial, the worst RMS on time per aspect ratio (rows, boxes and cylinders in
    every pose) and time after (columns), with how many of the cell's runs were announced late."""
    mine = [r for r in rows if r['case'] == case and r['liveliness'] == dial]
    afters = sorted({r['after'] for r in mine})
    lines = [f'| {case}, liveliness {dial:g}: height / width | ' + ' | '.join(f'{a:g} s after' for a in afters) + ' |',
             '|---' * (len(afters) + 1) + '|']
    for aspect in ASPECTS:
        cells = []
        for after in afters:
            cell = [r for r in mine if r['after'] == after and r['shape'].split()[1] == _label(aspect)]
            on_time = [r['rms'] for r in cell if not r['late']]
            late = [r['rms'] for r in cell if r['late']]
            text = f'{max(on_time):.2f}' if on_time else '-'
            cells.append(text + (f' ({len(late)} late)' if late else ''))
        lines.append(f'| {_label(aspect)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config/scenes/default.yaml'),
                   help='its bodies are jittered; "after the impact" counts from IMPACT, the default ball\'s landing')
    p.add_argument('--cases', nargs='*', choices=('alone', 'second'), default=['alone', 'second'])
    p.add_argument('--afters', nargs='*', type=float, default=list(AFTERS),
                   help='s after the impact (alone) or after the first keyframe (second of two)')
    p.add_argument('--dials', nargs='*', type=float, default=[0.0, 0.5, 1.0])
    p.add_argument('--starts', type=int, default=3, help='starts per near-bound case: the scene\'s and jittered ones')
    p.add_argument('--worst', type=int, default=3, help='shapes per case, time and dial run from jittered starts')
    p.add_argument('--volume', type=float, default=0.01, help="m^3 (0.01: the default ball's, the shipped meshes')")
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/liveliness'))
    p.add_argument('--table', metavar='CSV', help='print the tables of a family.csv written before; run nothing')
    args = p.parse_args(argv)
    if args.table:
        print(tables(read_rows(args.table)))
        return
    bad = [d for d in args.dials if not 0.0 <= d <= 1.0] + [a for a in args.afters if a <= 0.0]
    if bad or args.starts < 1:
        p.error('--dials run from 0 to 1, --afters are positive, --starts is at least 1')
    from solver.scene import load_scene
    scene = load_scene(args.scene)
    with tempfile.TemporaryDirectory() as folder:
        rows = measure(scene, family(args.volume), args.cases, args.afters, args.dials, folder, args.starts,
                       args.worst)
    table.write_csv([{**r, 'rms': f"{r['rms']:.4f}", 'late': 'yes' if r['late'] else ''} for r in rows],
                    os.path.join(args.out, 'family.csv'))
    print(tables(rows))


if __name__ == '__main__':
    main()
