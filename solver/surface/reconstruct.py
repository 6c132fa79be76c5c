"""The slime's surface from its particles: splashsurf's reconstruction (pysplashsurf), the tool SPH users
run on their particle fields, one closed triangle mesh per piece of slime.

splashsurf interpolates the SPH "colour field" of the particles on a marching-cubes grid, extracts its
iso surface and smooths it with weights that keep the volume (Loeschner et al. 2023): a closed, smooth,
manifold mesh, cheaper and rounder than marching cubes over a splatted grid (bench/bench_surface.py
compares the two on the same frames). A face budget is met by coarsening the grid, never by decimation,
so that the mesh stays closed; the grid that met it is kept for the next call."""
import math
from dataclasses import dataclass

import numpy as np


MAX_CELL = 2.0  # spacings: the coarsest grid a face budget may push to (the colour field's support is 2)


@dataclass(frozen=True)
class Surface:
    """One reconstruction: vertices (V, 3) float32, faces (F, 3) uint32, each face's piece (F,) and each vertex's
    speed (V,) interpolated from the particles' (m/s)."""
    vertices: np.ndarray
    faces: np.ndarray
    piece: np.ndarray
    speed: np.ndarray
    cell: float  # m, the grid it was made on

    @property
    def pieces(self):
        return int(self.piece.max()) + 1 if self.piece.size else 0


class Reconstructor:
    """Reconstructs surfaces for one model (its spacing and rest density) under a scene's `surface` block
    (settings.SURFACE)."""

    def __init__(self, params, spacing, density):
        import pysplashsurf  # only scenes that ask for a surface load it
        self._splashsurf = pysplashsurf
        self.params, self.spacing, self.density = params, spacing, density
        self.base = self.cell = params.cell * spacing
        self.coarsest = MAX_CELL * spacing

    def __call__(self, positions, velocities):
        """The surface of these particles (N, 3) moving at velocities (N, 3); an empty Surface for none. Over
        the face budget it is made again on a coarser grid (faces go as 1 / cell^2), at most MAX_CELL spacings:
        a surface that would need more is returned over the budget. The grid is kept for the next call and
        refined again once a surface takes under a quarter of the budget."""
        x = np.ascontiguousarray(positions, dtype=np.float64)
        speed = np.linalg.norm(np.asarray(velocities, dtype=np.float64), axis=1)
        budget = self.params.max_faces
        while True:
            surface = self._once(x, speed)
            over = bool(budget) and len(surface.faces) > budget
            if not over or self.cell >= self.coarsest:
                break
            self.cell = min(self.coarsest, self.cell * 1.05 * math.sqrt(len(surface.faces) / budget))
        if budget and 4 * len(surface.faces) < budget and self.cell > self.base:
            self.cell = max(self.base, 0.5 * self.cell)  # the next one: about 4x the faces, still under budget
        return surface

    def _once(self, x, speed):
        if len(x) == 0:
            return Surface(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32), np.zeros(0, np.int64),
                           np.zeros(0, np.float32), self.cell)
        radius = 0.5 * self.spacing
        mesh, _ = self._splashsurf.reconstruction_pipeline(
            x, attributes_to_interpolate={'speed': speed}, particle_radius=radius, rest_density=self.density,
            smoothing_length=self.params.smoothing * self.spacing / radius, cube_size=self.cell / radius,
            iso_surface_threshold=self.params.iso, mesh_smoothing_iters=self.params.smoothing_iterations or None,
            mesh_smoothing_weights=self.params.smoothing_iterations > 0, multi_threading=False)
        vertices = np.asarray(mesh.mesh.vertices, dtype=np.float32)
        faces = np.asarray(mesh.mesh.triangles, dtype=np.uint32)
        return Surface(vertices, faces, pieces_of(faces, len(vertices)),
                       np.asarray(mesh.point_attributes['speed'], dtype=np.float32), self.cell)


def pieces_of(faces, vertex_count):
    """Each face's connected piece (faces sharing a vertex are one piece), numbered from 0."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    if len(faces) == 0:
        return np.zeros(0, np.int64)
    f = faces.astype(np.int64)
    edges = coo_matrix((np.ones(2 * len(f)), (np.concatenate([f[:, 0], f[:, 1]]), np.concatenate([f[:, 1], f[:, 2]]))),
                       shape=(vertex_count, vertex_count))
    _, labels = connected_components(edges, directed=False)
    _, piece = np.unique(labels[f[:, 0]], return_inverse=True)  # numbered over the pieces that have faces
    return piece.astype(np.int64)
