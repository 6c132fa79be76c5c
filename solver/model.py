"""The static description of a simulation: particle masses, rest shape, which
body each particle came from. Built once from a scene; the arrays are float32
(positions, masses: half the memory traffic of float64, and a 10k-200k
particle body at millimetre spacing is far inside float32's 7 digits) and
C-contiguous, the layout every kernel expects."""
from dataclasses import dataclass

import numpy as np

from . import bodies
from .sph_kernel import w

REAL = np.float32


@dataclass
class Model:
    spacing: float
    rest_density: float
    mass: np.ndarray            # (N,) float32
    rest_positions: np.ndarray  # (N, 3) float32, the shape at step 0
    body: np.ndarray            # (N,) int32, index of the body in the scene
    ids: np.ndarray             # (N,) int64, the particle's index at step 0 (stable under reordering)
    source: str = '<scene>'

    @property
    def count(self):
        return self.mass.shape[0]


def lattice_kernel_sum(spacing, support):
    """sum_j W(|x_j|) over an infinite cubic lattice of spacing d around a site."""
    reach = int(np.ceil(support / spacing))
    k = np.arange(-reach, reach + 1) * spacing
    offsets = np.stack(np.meshgrid(k, k, k, indexing='ij'), axis=-1).reshape(-1, 3)
    return sum(w(r, support) for r in np.linalg.norm(offsets, axis=1))


def particle_mass(scene):
    """The mass that gives an interior lattice particle exactly the rest density
    under the scene's SPH kernel (rho0 d^3 when the scene has no SPH)."""
    sph = scene.effects.get('sph')
    if sph is None:
        return scene.density * scene.spacing ** 3
    return scene.density / lattice_kernel_sum(scene.spacing, sph.kernel_radius * scene.spacing)


def build_model(scene):
    """The Model of a scene, plus the initial velocities (N x 3 float32)."""
    parts, vels, which = [], [], []
    for k, body in enumerate(scene.bodies):
        pts = bodies.sample(body, scene.spacing, scene.base_dir, scene.source)
        parts.append(pts)
        vels.append(np.broadcast_to(np.asarray(body.velocity), pts.shape))
        which.append(np.full(len(pts), k, dtype=np.int32))
    x0 = np.ascontiguousarray(np.concatenate(parts), dtype=REAL)
    n = x0.shape[0]
    model = Model(
        spacing=scene.spacing,
        rest_density=scene.density,
        mass=np.full(n, particle_mass(scene), dtype=REAL),
        rest_positions=x0,
        body=np.concatenate(which),
        ids=np.arange(n, dtype=np.int64),
        source=scene.source,
    )
    return model, np.ascontiguousarray(np.concatenate(vels), dtype=REAL)
