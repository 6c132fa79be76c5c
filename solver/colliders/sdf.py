"""Signed distance field of a triangle mesh on a regular grid, for mesh colliders.

A mesh collider asks, per particle per substep, how deep a point is and which way
is out. A grid built once at load answers in a few flops (`sample`: trilinear
value and its analytic gradient), whatever the mesh's face count.

The nodes hold exact point-triangle distances, so the field's only error is the
interpolation's: zero where the distance is linear across a cell (near flat
faces), about cell^2 x curvature / 8 per axis near a smooth surface, at most
sqrt(3) cell at creases. The sign is the generalized winding number's, which
stays right inside meshes with small holes, where ray parity leaks. Building
costs nodes x faces (the winding numbers, at the nodes within the mesh's box,
take most of it), so a grid over `max_points` nodes is refused before anything
is allocated: the way out is a coarser cell or a smaller mesh."""
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..keyframes.mesh_fill import winding_numbers


@dataclass(frozen=True, eq=False)
class MeshSDF:
    """The field: node (i, j, k) is at origin + cell * (i, j, k) in the collider's frame;
    radius is the farthest mesh vertex from the frame's origin (for a bounding-sphere test)."""
    origin: np.ndarray   # (3,) float64
    cell: float
    values: np.ndarray   # (nx, ny, nz) float32, C-contiguous; negative inside
    radius: float

    def extent(self):
        """The grid's lowest and highest corners."""
        return self.origin, self.origin + self.cell * (np.array(self.values.shape) - 1)


def build(vertices, faces, cell, margin, max_points=2_000_000):
    """The SDF of the mesh on the grid covering its bounding box grown by margin."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.isfinite(vertices).all():
        raise ValueError('vertices must be a finite (V, 3) array')
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise ValueError('faces must be a non-empty (F, 3) array')
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError('faces index vertices that do not exist')
    if not (0 < cell < math.inf) or not (0 <= margin < math.inf):
        raise ValueError(f'cell must be > 0 and margin >= 0 (got cell={cell}, margin={margin})')
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    origin = low - margin
    shape = tuple(max(2, math.ceil((high[a] - low[a] + 2 * margin) / cell) + 1) for a in range(3))
    count = shape[0] * shape[1] * shape[2]
    if count > max_points:
        raise ValueError(f'the SDF grid would have {count} nodes ({shape[0]} x {shape[1]} x {shape[2]}), '
                         f'over the limit of {max_points}: use a coarser cell, or a smaller mesh')
    tri = np.ascontiguousarray(vertices[faces])
    centre = tri.mean(axis=1)
    reach = np.sqrt(((tri - centre[:, None, :]) ** 2).sum(axis=2)).max(axis=1)
    values = _distances(origin, float(cell), shape[0], shape[1], shape[2], tri, centre, reach)
    # Nodes outside the bounding box are outside the mesh: winding numbers only within it.
    axes = [origin[a] + cell * np.arange(shape[a]) for a in range(3)]
    within = [np.flatnonzero((x >= low[a]) & (x <= high[a])) for a, x in enumerate(axes)]
    if all(len(w) for w in within):
        block = tuple(slice(w[0], w[-1] + 1) for w in within)
        points = np.stack(np.meshgrid(*(x[b] for x, b in zip(axes, block)), indexing='ij'), axis=-1)
        winding = winding_numbers(points.reshape(-1, 3), vertices, faces).reshape(points.shape[:3])
        values[block][np.abs(winding) >= 0.5] *= -1  # either orientation of the faces
    return MeshSDF(origin=origin, cell=float(cell), values=values,
                   radius=float(np.sqrt((vertices ** 2).sum(axis=1)).max()))


@njit(cache=True, parallel=True)
def _distances(origin, cell, nx, ny, nz, tri, centre, reach):
    """Unsigned distance to the nearest face at every node, column by column: each
    node starts from the previous node's nearest face (at most one cell worse) and
    skips every face whose bounding sphere is no nearer than the best so far."""
    out = np.empty((nx, ny, nz), np.float32)
    for column in prange(nx * ny):
        i = column // ny
        j = column - i * ny
        x = origin[0] + cell * i
        y = origin[1] + cell * j
        near = _nearest_sphere(x, y, origin[2], centre, reach)
        for k in range(nz):
            z = origin[2] + cell * k
            best2 = point_triangle_distance2(tri, near, x, y, z)
            best = np.sqrt(best2)
            for f in range(tri.shape[0]):
                dx = x - centre[f, 0]
                dy = y - centre[f, 1]
                dz = z - centre[f, 2]
                bound = best + reach[f]
                if dx * dx + dy * dy + dz * dz < bound * bound:
                    d2 = point_triangle_distance2(tri, f, x, y, z)
                    if d2 < best2:
                        best2 = d2
                        best = np.sqrt(d2)
                        near = f
            out[i, j, k] = best
    return out


@njit(cache=True)
def _nearest_sphere(x, y, z, centre, reach):
    """The face whose bounding sphere comes nearest to the point: a good first guess."""
    best, near = np.inf, 0
    for f in range(centre.shape[0]):
        d = np.sqrt((x - centre[f, 0]) ** 2 + (y - centre[f, 1]) ** 2 + (z - centre[f, 2]) ** 2) - reach[f]
        if d < best:
            best, near = d, f
    return near


@njit(cache=True)
def _sub(u, v):
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


@njit(cache=True)
def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@njit(cache=True)
def _segment_distance2(p, u, v):
    """Squared distance from p to the segment uv (a point if u == v)."""
    e = _sub(v, u)
    w = _sub(p, u)
    length2 = _dot(e, e)
    t = min(max(_dot(w, e) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
    d = (w[0] - t * e[0], w[1] - t * e[1], w[2] - t * e[2])
    return _dot(d, d)


@njit(cache=True)
def point_triangle_distance2(tri, f, p0, p1, p2):
    """Squared distance from p to triangle f of tri (F, 3, 3): Ericson's closest point by
    Voronoi region (Real-Time Collision Detection, 5.1.5). A triangle thinner than 1e-6
    rad is taken as its edges (off by under 1e-6 of an edge): the region tests lose
    their precision as 1 / angle^2, and divide by zero at no area."""
    p = (p0, p1, p2)
    a = (tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2])
    b = (tri[f, 1, 0], tri[f, 1, 1], tri[f, 1, 2])
    c = (tri[f, 2, 0], tri[f, 2, 1], tri[f, 2, 2])
    ab = _sub(b, a)
    ac = _sub(c, a)
    n = (ab[1] * ac[2] - ab[2] * ac[1], ab[2] * ac[0] - ab[0] * ac[2], ab[0] * ac[1] - ab[1] * ac[0])
    if _dot(n, n) <= 1e-12 * _dot(ab, ab) * _dot(ac, ac):
        return min(_segment_distance2(p, a, b), _segment_distance2(p, b, c), _segment_distance2(p, c, a))
    ap = _sub(p, a)
    d1 = _dot(ab, ap)
    d2 = _dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return _dot(ap, ap)                                   # vertex a
    bp = _sub(p, b)
    d3 = _dot(ab, bp)
    d4 = _dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return _dot(bp, bp)                                   # vertex b
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return _segment_distance2(p, a, b)                    # edge ab
    cp = _sub(p, c)
    d5 = _dot(ab, cp)
    d6 = _dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return _dot(cp, cp)                                   # vertex c
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return _segment_distance2(p, a, c)                    # edge ac
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        return _segment_distance2(p, b, c)                    # edge bc
    scale = 1.0 / (va + vb + vc)                              # face: barycentric (1 - v - w, v, w)
    v = vb * scale
    w = vc * scale
    d = (ap[0] - v * ab[0] - w * ac[0], ap[1] - v * ab[1] - w * ac[1], ap[2] - v * ab[2] - w * ac[2])
    return _dot(d, d)


@njit(cache=True)
def sample(values, origin, inv_cell, p0, p1, p2):
    """(phi, n0, n1, n2) at local point p: the trilinear interpolant of the grid and its unit
    gradient. Outside the grid, the value at the nearest point of the grid's box plus the
    distance to it, and the direction from there. Allocates nothing (called per particle)."""
    nx, ny, nz = values.shape
    u0 = (p0 - origin[0]) * inv_cell
    u1 = (p1 - origin[1]) * inv_cell
    u2 = (p2 - origin[2]) * inv_cell
    c0 = min(max(u0, 0.0), nx - 1.0)
    c1 = min(max(u1, 0.0), ny - 1.0)
    c2 = min(max(u2, 0.0), nz - 1.0)
    i = min(max(int(c0), 0), nx - 2)  # clamped again so that a NaN never indexes out of the grid
    j = min(max(int(c1), 0), ny - 2)
    k = min(max(int(c2), 0), nz - 2)
    t0 = c0 - i
    t1 = c1 - j
    t2 = c2 - k
    v000 = values[i, j, k]
    v100 = values[i + 1, j, k]
    v010 = values[i, j + 1, k]
    v110 = values[i + 1, j + 1, k]
    v001 = values[i, j, k + 1]
    v101 = values[i + 1, j, k + 1]
    v011 = values[i, j + 1, k + 1]
    v111 = values[i + 1, j + 1, k + 1]
    x00 = v000 + t0 * (v100 - v000)
    x10 = v010 + t0 * (v110 - v010)
    x01 = v001 + t0 * (v101 - v001)
    x11 = v011 + t0 * (v111 - v011)
    y0 = x00 + t1 * (x10 - x00)
    y1 = x01 + t1 * (x11 - x01)
    phi = y0 + t2 * (y1 - y0)
    e0 = (u0 - c0) / inv_cell
    e1 = (u1 - c1) / inv_cell
    e2 = (u2 - c2) / inv_cell
    outside = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if outside > 0.0:
        return phi + outside, e0 / outside, e1 / outside, e2 / outside
    g0 = ((1.0 - t1) * (1.0 - t2) * (v100 - v000) + t1 * (1.0 - t2) * (v110 - v010)
          + (1.0 - t1) * t2 * (v101 - v001) + t1 * t2 * (v111 - v011))
    g1 = (1.0 - t2) * (x10 - x00) + t2 * (x11 - x01)
    g2 = y1 - y0
    length = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if length == 0.0:  # a flat cell: central differences at the nearest node
        r0 = min(int(c0 + 0.5), nx - 1)
        r1 = min(int(c1 + 0.5), ny - 1)
        r2 = min(int(c2 + 0.5), nz - 1)
        g0 = values[min(r0 + 1, nx - 1), r1, r2] - values[max(r0 - 1, 0), r1, r2]
        g1 = values[r0, min(r1 + 1, ny - 1), r2] - values[r0, max(r1 - 1, 0), r2]
        g2 = values[r0, r1, min(r2 + 1, nz - 1)] - values[r0, r1, max(r2 - 1, 0)]
        length = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        if length == 0.0:
            return phi, 0.0, 0.0, 1.0
    return phi, g0 / length, g1 / length, g2 / length
