"""The static description of a simulation: particle masses, rest shape, which
body each particle came from, in step-0 order. Built once from a scene and
never changed (its arrays are read-only; what moves is in state.State). The
arrays are float32 (positions, masses: half the memory traffic of float64,
and a 10k-200k particle body at millimetre spacing is far inside float32's 7
digits) and C-contiguous, the layout every kernel expects."""
from dataclasses import dataclass, replace

import numpy as np

from . import bodies, materials
from . import effects as effect_registry
from .progress import QUIET

REAL = np.float32


@dataclass(frozen=True)
class Model:
    spacing: float
    rest_density: float
    mass: np.ndarray            # (N,) float32
    rest_positions: np.ndarray  # (N, 3) float32, the shape at step 0
    body: np.ndarray            # (N,) int32, index of the body in the scene
    ids: np.ndarray             # (N,) int64, 0 .. N-1: the step-0 index of each particle
    source: str = '<scene>'
    base_dir: str = '.'         # the scene file's directory: files an effect names are relative to it
    material: np.ndarray = None  # (N,) int32, index in `materials` (None: all 0)
    materials: tuple = ()       # of materials.Material, the distinct ones of the bodies (empty: the scene's)

    def __post_init__(self):
        if self.material is None:
            object.__setattr__(self, 'material', np.zeros(self.mass.shape[0], dtype=np.int32))
        for array in (self.mass, self.rest_positions, self.body, self.ids, self.material):
            array.flags.writeable = False

    @property
    def phases(self):
        """Several materials: the effects take their keys per particle (the multi-phase kernels)."""
        return len(self.materials) > 1

    @property
    def count(self):
        return self.mass.shape[0]


def particle_mass(scene):
    """The mass the first calibrating effect asks for (sph: the rest density under its kernel), else
    rho0 d^3."""
    for name, cls in effect_registry.classes(scene.effects, scene.source).items():
        mass = cls.particle_mass(scene.effects[name], scene.spacing, scene.density)
        if mass is not None:
            return mass
    return scene.density * scene.spacing ** 3


def masses(scene, bodies, body):
    """Per particle of `body` (the index of its body in `bodies`): its mass, its material's index, and the
    distinct materials; with one material, its mass is particle_mass(scene)'s."""
    kinds, index = materials.of_bodies(scene, bodies) if scene.material is not None else ((), [0] * len(bodies))
    if len(kinds) < 2:
        return np.full(len(body), particle_mass(scene), dtype=REAL), np.zeros(len(body), dtype=np.int32), kinds
    per_kind = np.array([particle_mass(replace(scene, density=m.density)) for m in kinds], dtype=REAL)
    material = np.asarray(index, dtype=np.int32)[body]
    return per_kind[material], material, kinds


def build_model(scene, progress=QUIET):
    """The Model of a scene, plus the initial velocities (N x 3 float32); progress: told each body's slabs."""
    parts, vels, which = [], [], []
    for k, body in enumerate(scene.bodies):
        with progress.stage(f'sampling body {k} ({body.shape})', bodies.rows(body, scene.spacing)) as advance:
            pts = bodies.sample(body, scene.spacing, scene.base_dir, scene.source, advance)
        parts.append(pts)
        vels.append(np.broadcast_to(np.asarray(body.velocity), pts.shape))
        which.append(np.full(len(pts), k, dtype=np.int32))
    x0 = np.ascontiguousarray(np.concatenate(parts), dtype=REAL)
    n = x0.shape[0]
    body = np.concatenate(which)
    mass, material, kinds = masses(scene, scene.bodies, body)
    model = Model(
        spacing=scene.spacing,
        rest_density=scene.density,
        mass=mass,
        rest_positions=x0,
        body=body,
        ids=np.arange(n, dtype=np.int64),
        source=scene.source,
        base_dir=scene.base_dir,
        material=material,
        materials=kinds,
    )
    return model, np.ascontiguousarray(np.concatenate(vels), dtype=REAL)
