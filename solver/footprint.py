"""What a scene will cost before it is built: its particle count, the memory of its arrays and the time of a
step, from the bodies' volumes and the spacing alone (nothing per particle is allocated), so that a run too
big for the machine is refused at once, naming the figures, and a big one says what it will take.

The memory is the sum of what each piece allocates per particle (the model and state here, each effect's
`footprint` hook, NeighborGrid.footprint), the transients of building and stepping (the body's lattice, a
keyframe's fill, the frames), and the process itself: the interpreter and libraries loaded so far (measured)
and numba's compiled kernels (measured once by bench/bench_footprint.py). That benchmark holds the estimate
within 20% of the peak RSS measured at 10k, 100k and 1M particles."""
import functools
import glob
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .bodies import box_axes, cylinder_axes, sphere_axes
from .parts import Part
from .schema import SceneError

MB = 2 ** 20
# numba's kernels once loaded (from its cache) or compiled (a first run: LLVM's working memory too), above the
# interpreter and libraries, and what a scene with keyframes (or meshes) adds: trimesh, embree and the pairing's
# kernels. bench/bench_footprint.py --cold: the peak RSS of a 100-particle run less the process at its estimate
# and its arrays, the drop scene (no keyframes) and the default (a keyframe), this machine (2026-12-18)
JIT = {'loaded': 70 * MB, 'compiling': 195 * MB}
MESH_LIBRARIES = {'loaded': 50 * MB, 'compiling': 95 * MB}
# a step's cost per particle and substep (microseconds) of the parts that are not effects (each effect declares
# its own, EffectBase.step_us): bench/bench_footprint.py, the per-part timing table (Simulation.seconds) of the
# default scene at 100k particles, threads as the Tuner chose them, quiet machine (2026-12-18)
STEP_US = {'neighbors': 0.49, 'integrate': 0.004, 'keyframes': 0.049}


class TooBig(SceneError):
    """A scene whose estimate is over the memory it may use; the message names the figures and the way out."""


def sphere_count(center, radius, spacing):
    """len(bodies.sphere(center, radius, spacing)), counted a column at a time (no point is made)."""
    c = np.asarray(center, dtype=np.float64)
    xs, ys, zs = sphere_axes(c, radius, spacing)
    reach2 = (radius + 1e-9) ** 2 - (xs[:, None] - c[0]) ** 2 - (ys[None, :] - c[1]) ** 2
    half = np.sqrt(np.maximum(reach2, 0.0))
    dz = zs - c[2]
    inside = np.searchsorted(dz, half, 'right') - np.searchsorted(dz, -half, 'left')
    return int(inside[reach2 >= 0.0].sum())


def cylinder_count(center, radius, height, spacing):
    """len(bodies.cylinder(center, radius, height, spacing)): the columns inside the circle times the rows."""
    c = np.asarray(center, dtype=np.float64)
    xs, ys, zs = cylinder_axes(c, radius, height, spacing)
    inside = np.hypot(xs[:, None] - c[0], ys[None, :] - c[1]) <= radius + 1e-9
    return int(inside.sum()) * len(zs)


def box_count(size, spacing):
    """len(bodies.box(..., size, spacing))."""
    return int(np.prod([len(axis) for axis in box_axes((0.0, 0.0, 0.0), size, spacing)]))


def mesh_count(path, scale, spacing):
    """About len(bodies.mesh(...)): the mesh's volume over a lattice cell (its fill differs at the surface)."""
    from .keyframes.mesh_files import load_mesh
    mesh = load_mesh(path)
    return int(round(abs(float(mesh.volume)) * scale ** 3 / spacing ** 3))


def body_counts(scene):
    """Particles per body (a mesh body's from its volume) and whether every count is exact; the bodies the
    scene's spawns add count too (the most the run may hold: a removal is not taken off)."""
    counts, exact = [], True
    for body in [*scene.bodies, *(e.body for e in scene.spawns if e.body is not None)]:
        if body.shape == 'box':
            counts.append(box_count(body.size, scene.spacing))
        elif body.shape == 'sphere':
            counts.append(sphere_count(body.center, body.radius, scene.spacing))
        elif body.shape == 'cylinder':
            counts.append(cylinder_count(body.center, body.radius, body.height, scene.spacing))
        else:
            path = os.path.join(scene.base_dir, body.mesh)
            counts.append(mesh_count(path, body.scale, scene.spacing) if os.path.isfile(path) else 0)
            exact = False
    return counts, exact


def core_parts(sweeps_trial):
    """The Model, the State, the step's velocity change and the health flags (simulation.py, state.py)."""
    parts = [Part('model (rest shape, mass, body, id, material)', 12 + 4 + 4 + 8 + 4),
             Part('positions', 12, kept=True, rolled_back=True), Part('velocities', 12, kept=True, rolled_back=True),
             Part('state ids, mass, body, material', 8 + 4 + 4 + 4, kept=True),
             Part('velocity change', 12), Part('health flags', 1),
             Part('frames (the last and the one being built: positions, velocities, speed, body, material)', 2 * 52)]
    if sweeps_trial:
        parts.append(Part('sweeps trial velocity', 24))
    return parts


def keyframe_parts(keyframes):
    """The keyframe control of a scene with these keyframes: each controller's targets (one per body they
    address, each over every particle), scratch (a body's gathered positions, velocities, dv and aims too) and
    each keyframe's sampled particles (float64, cached: at most every particle's), and the peak of sampling
    one (the lattice fills of the search)."""
    bodies = {kf.body for kf in keyframes}
    gathered = 48 if bodies != {None} else 0
    return [Part('keyframe targets', 12 * len(bodies), kept=True), Part('keyframe scratch', 12 + gathered),
            Part('keyframe particles (sampled, cached)', 24 * len(keyframes)),
            Part('keyframe sampling (transient)', 200)]


def module_stem(module):
    """The file stem of an effect's module (REGISTRY holds its import path or the module)."""
    return (module if isinstance(module, str) else module.__name__).rsplit('.', 1)[-1]


def uses_meshes(scene):
    """Whether the scene loads trimesh: keyframes, mesh bodies, mesh colliders."""
    shapes = scene.effects['colliders'].shapes if 'colliders' in scene.effects else ()
    return bool(scene.keyframes) or any(b.shape == 'mesh' for b in scene.bodies) or any(
        s.shape == 'mesh' for s in shapes)


def process_bytes():
    """The resident memory of this process now: the interpreter and the libraries loaded so far."""
    try:
        with open('/proc/self/statm') as f:
            return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')
    except (OSError, ValueError):
        return 100 * MB


@functools.lru_cache(maxsize=64)
def kernels_cached(stems=('simulation', 'neighbors')):
    """Whether numba's cache holds compiled kernels of each of these solver modules (file stems: numba names
    its index files <module>.<function>-<line>.pyXY.nbi): then they load, else this run compiles them."""
    root = os.environ.get('NUMBA_CACHE_DIR') or os.path.dirname(os.path.abspath(__file__))
    return all(glob.glob(os.path.join(root, '**', f'{stem}.*.nbi'), recursive=True) for stem in stems)


def available_bytes():
    """Memory this process can still take: the kernel's MemAvailable, or the cgroup's limit left, if lower."""
    found = []
    try:
        with open('/proc/meminfo') as f:
            found += [int(line.split()[1]) * 1024 for line in f if line.startswith('MemAvailable:')]
    except OSError:
        pass
    try:
        with open('/sys/fs/cgroup/memory.max') as f:
            limit = f.read().strip()
        with open('/sys/fs/cgroup/memory.current') as f:
            used = int(f.read())
        if limit != 'max':
            found.append(int(limit) - used)
    except (OSError, ValueError):
        pass
    return min(found) if found else None


@dataclass(frozen=True)
class Footprint:
    """A scene's estimate: particles (per body, `exact` unless a mesh body's is from its volume), bytes per
    particle by part, the fixed bytes of the process, and the expected milliseconds per output step."""
    particles: int
    per_body: tuple
    exact: bool
    parts: tuple           # of Part, the per-particle ones, with the saved copies and the reorder scratch
    fixed: dict = field(default_factory=dict)   # name -> bytes
    ms_per_step: float = 0.0
    substeps: int = 1
    adaptive: bool = False  # time.adaptive: more substeps when a limit asks, each costing as much

    @property
    def bytes_per_particle(self):
        return sum(p.bytes for p in self.parts)

    @property
    def total(self):
        return self.particles * self.bytes_per_particle + sum(self.fixed.values())

    def spacing_for(self, spacing, budget):
        """The spacing at which the same bodies would fit in `budget` bytes (particles go as spacing^-3)."""
        room = budget - sum(self.fixed.values())
        if room <= 0 or self.particles == 0:
            return None
        return spacing * (self.particles * self.bytes_per_particle / room) ** (1.0 / 3.0) * 1.02

    def describe(self):
        """One line: particles, memory, time per step."""
        count = f"{self.particles:,} particles{'' if self.exact else ' (a mesh body from its volume)'}"
        return (f'{count}, about {human(self.total)} ({self.bytes_per_particle:.0f} B per particle + '
                f'{human(sum(self.fixed.values()))} for the process and compiled kernels), about '
                f'{self.ms_per_step:.3g} ms per step at {self.substeps} substep{"s" if self.substeps > 1 else ""}'
                + (' (time.adaptive may take more)' if self.adaptive else ''))

    def summary(self):
        """The estimate as a JSON-able mapping (the node's `started` status, slime-sim --dry-run)."""
        return {'particles': self.particles, 'particles_exact': self.exact, 'bytes': int(self.total),
                'bytes_per_particle': round(self.bytes_per_particle, 1),
                'fixed_bytes': {k: int(v) for k, v in self.fixed.items()}, 'ms_per_step': round(self.ms_per_step, 3),
                'substeps': self.substeps}


def human(n):
    """Bytes for people: MB under a GiB, else GiB."""
    return f'{n / 2 ** 30:.2f} GiB' if n >= 2 ** 30 else f'{n / MB:.0f} MB'


def estimate(scene, frames_kept=0, process=None, start_kept=False):
    """The Footprint of `scene`; frames_kept: positions the caller keeps (slime-sim's trajectory, float32);
    start_kept: the caller keeps the first state for Simulation.reset() (sim_node), a copy of every array.
    process: the bytes of the process before the build (default: this one's now)."""
    from . import effects as effect_registry
    from . import materials
    from .neighbors import NeighborGrid
    counts, exact = body_counts(scene)
    n = sum(counts)
    scene = materials.single(scene)  # the effects a run of one material builds are its material's
    classes = effect_registry.classes(scene.effects, scene.source)
    sweeps = scene.time.sweeps if scene.time.integrator == 'sweeps' else None
    parts, radii, relaxing, built = [], [], False, []
    everyone = [*scene.bodies, *(e.body for e in scene.spawns if e.body is not None)]
    kinds = materials.of_bodies(scene, everyone)[0] if scene.material is not None else ()
    for name, weight in materials.weights(scene, kinds, classes).items():
        if weight <= 0.0:
            continue  # not built (simulation.py): nothing allocated, nothing timed
        built.append(name)
        cls, params = classes[name], scene.effects[name]
        parts += [p._replace(name=f'{name}: {p.name}') for p in
                  cls.footprint(params, scene.spacing, scene.time.dt, sweeps, bool(scene.keyframes))]
        if cls.needs_neighbors:
            radii.append(cls.support_of(params, scene.spacing))
        relaxing = relaxing or cls.relaxes
    parts = core_parts(sweeps is not None and not relaxing) + parts
    if radii:
        parts += NeighborGrid.footprint(n, max(radii) / scene.spacing, 'neighbours')
    if scene.keyframes:
        parts += keyframe_parts(scene.keyframes)
    if frames_kept:
        parts.append(Part(f'trajectory ({frames_kept} frames kept)', 12 * frames_kept))
    kept = [p for p in parts if p.kept]
    parts += [Part(f'{p.name} (saved for a redo)', p.bytes) for p in parts if p.rolled_back]
    parts.append(Part('reorder scratch', max(p.bytes for p in kept)))
    if start_kept:
        parts.append(Part('the first state, kept for a reset (a copy of every array)', sum(p.bytes for p in parts)))
    stems = ('simulation', 'neighbors', *(stem for name in built for stem in classes[name].kernel_modules
                                           or (module_stem(effect_registry.REGISTRY[name]),)))
    kernels = 'loaded' if kernels_cached(stems) else 'compiling'
    fixed = {'process': process_bytes() if process is None else process, 'compiled kernels': JIT[kernels]}
    if uses_meshes(scene):
        kernels = 'loaded' if kernels_cached(('correspondence', 'mesh_fill')) else 'compiling'
        fixed['mesh libraries and the pairing kernels'] = MESH_LIBRARIES[kernels]
    substeps = scene.time.substeps
    timed = ['integrate', *(['neighbors'] if radii else []), *(['keyframes'] if scene.keyframes else [])]
    us = sum(STEP_US[k] for k in timed) + sum(classes[name].step_us for name in built)
    return Footprint(n, tuple(counts), exact, tuple(parts), fixed, n * substeps * us * 1e-3, substeps,
                     scene.time.adaptive is not None)


def check(footprint, scene, limit=None, way_out='raise --max-memory', local=True):
    """TooBig unless the estimate fits in `limit` bytes and (local: the run is on this machine) in the memory
    this machine has available now."""
    available = available_bytes() if local else None
    budgets = [b for b in (limit, available) if b is not None]
    if not budgets or footprint.total <= min(budgets):
        return
    budget = min(budgets)
    what = (f'the limit of {human(limit)}' if budget == limit else
            f'the {human(available)} this machine has available')
    finer = footprint.spacing_for(scene.spacing, budget)
    coarser = f'a spacing of about {finer:.3g} m (now {scene.spacing:g})' if finer else 'a coarser spacing'
    raise TooBig(f'{scene.source}: {footprint.particles:,} particles at spacing {scene.spacing:g} m need about '
                 f'{human(footprint.total)} ({footprint.bytes_per_particle:.0f} B per particle + '
                 f'{human(sum(footprint.fixed.values()))} for the process), over {what}; use {coarser}, smaller '
                 f'bodies, or {way_out}')

UNITS = {'': 1, 'k': 2 ** 10, 'm': 2 ** 20, 'g': 2 ** 30, 't': 2 ** 40}


def parse_bytes(text):
    """'8G', '500M', '2.5GiB', '1e9' -> bytes; ValueError naming the form otherwise."""
    value = str(text).strip().lower().replace('ib', '').replace('b', '')
    unit = value[-1:] if value[-1:] in UNITS and value[-1:] else ''
    try:
        number = float(value[:-1] if unit else value)
    except ValueError:
        raise ValueError(f'{text!r} is not an amount of memory; give e.g. 8G, 500M or a number of bytes') from None
    if not number > 0 or not math.isfinite(number):
        raise ValueError(f'{text!r}: the memory limit must be a positive amount, e.g. 8G')
    return int(number * UNITS[unit])
