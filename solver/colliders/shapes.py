"""The rigid shapes a collider may have, as signed distances in the collider's own frame.

Every shape answers one question per particle: how far is this local point
from the surface (negative inside) and which way is out. Analytic shapes are
exact; a mesh is sampled from its distance grid (sdf.py). Capsules and
cylinders lie along their local z axis; a plane is the half-space z < 0 of its
frame (particles stay on the +z side). `thinnest` is the half-thickness a
collider may travel per contact pass without a particle crossing it."""
import math

import numpy as np
from numba import njit

from .sdf import sample

SPHERE, BOX, CAPSULE, CYLINDER, PLANE, MESH = range(6)
KINDS = {'sphere': SPHERE, 'box': BOX, 'capsule': CAPSULE, 'cylinder': CYLINDER, 'plane': PLANE, 'mesh': MESH}
NEEDS = {'sphere': ('radius',), 'box': ('size',), 'capsule': ('radius', 'length'),
         'cylinder': ('radius', 'length'), 'plane': (), 'mesh': ('mesh',)}


def dimensions(item):
    """The (3,) float64 dimensions a kernel reads: sphere (r), box (half sizes), capsule and cylinder
    (r, half length), plane and mesh (none)."""
    kind = item.shape
    if kind == 'sphere':
        return np.array([item.radius, 0.0, 0.0])
    if kind == 'box':
        return 0.5 * np.asarray(item.size, dtype=np.float64)
    if kind in ('capsule', 'cylinder'):
        return np.array([item.radius, 0.5 * item.length, 0.0])
    return np.zeros(3)


def thinnest(kind, dims):
    """Half the collider's thinnest extent (m; inf for a plane, None for a mesh: its grid decides)."""
    if kind == SPHERE or kind == CAPSULE:
        return dims[0]
    if kind == BOX:
        return float(np.min(dims))
    if kind == CYLINDER:
        return float(min(dims[0], dims[1]))
    return math.inf if kind == PLANE else None


def bounding_radius(kind, dims):
    """Distance from the frame's origin beyond which no point is inside (inf for a plane)."""
    if kind == SPHERE:
        return dims[0]
    if kind == BOX:
        return float(np.linalg.norm(dims))
    if kind == CAPSULE:
        return dims[0] + dims[1]
    if kind == CYLINDER:
        return math.hypot(dims[0], dims[1])
    return math.inf


@njit(cache=True, inline='always')
def _unit(a, b, c):
    length = math.sqrt(a * a + b * b + c * c)
    if length == 0.0:
        return length, 0.0, 0.0, 1.0
    return length, a / length, b / length, c / length


@njit(cache=True, inline='always')
def _box(h0, h1, h2, p0, p1, p2):
    q0, q1, q2 = abs(p0) - h0, abs(p1) - h1, abs(p2) - h2
    if q0 > 0.0 or q1 > 0.0 or q2 > 0.0:
        d, n0, n1, n2 = _unit(max(q0, 0.0), max(q1, 0.0), max(q2, 0.0))
        return d, math.copysign(n0, p0), math.copysign(n1, p1), math.copysign(n2, p2)
    if q0 >= q1 and q0 >= q2:
        return q0, math.copysign(1.0, p0), 0.0, 0.0
    if q1 >= q2:
        return q1, 0.0, math.copysign(1.0, p1), 0.0
    return q2, 0.0, 0.0, math.copysign(1.0, p2)


@njit(cache=True, inline='always')
def _cylinder(r, half, p0, p1, p2):
    radial, u0, u1, _ = _unit(p0, p1, 0.0)
    if radial == 0.0:
        u0, u1 = 1.0, 0.0
    dr, dz = radial - r, abs(p2) - half
    sz = math.copysign(1.0, p2)
    if dr > 0.0 and dz > 0.0:  # beyond the rim
        d, a, _, c = _unit(dr, 0.0, dz)
        return d, a * u0, a * u1, c * sz
    if dr >= dz:  # the nearer surface is the side (or, inside, the side is nearer than the caps)
        return dr, u0, u1, 0.0
    return dz, 0.0, 0.0, sz


@njit(cache=True, inline='always')
def distance(kind, dims, grid, origin, inv_cell, p0, p1, p2):
    """(signed distance, unit outward normal) at local point p; `grid`, `origin`, `inv_cell`: a mesh's field
    (any arrays for the other shapes)."""
    if kind == SPHERE:
        d, n0, n1, n2 = _unit(p0, p1, p2)
        return d - dims[0], n0, n1, n2
    if kind == BOX:
        return _box(dims[0], dims[1], dims[2], p0, p1, p2)
    if kind == CAPSULE:
        z = min(max(p2, -dims[1]), dims[1])
        d, n0, n1, n2 = _unit(p0, p1, p2 - z)
        return d - dims[0], n0, n1, n2
    if kind == CYLINDER:
        return _cylinder(dims[0], dims[1], p0, p1, p2)
    if kind == PLANE:
        return p2, 0.0, 0.0, 1.0
    return sample(grid, origin, inv_cell, p0, p1, p2)
