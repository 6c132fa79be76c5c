"""Mesh -> keyframe particles: exactly N points filling the mesh volume.

The mesh is filled on a cubic lattice (cell centres, as bodies are); the
spacing is searched so that the fill holds at least N points, and the
surface-most surplus is trimmed, so the keyframe has exactly one particle per
simulation particle. Watertight meshes use trimesh's inside test (embree
rays); open meshes use the generalized winding number (inside where its size
is over 1/2, whichever way the faces turn), which does not leak through small
holes.

The work is bounded by N, not by the mesh: the search starts from the
mesh's volume (exact for a watertight mesh, else from a probe of about 4 N
points over its box), so each fill tests about N x (box / volume) points,
and lattices are tested in slabs, so no more than SLAB points are held at
once whatever the mesh's extent, scale or face count."""
import numpy as np
from numba import njit, prange

from ..lattice import fill_slabs, lattice_axes
from ..neighbors import cell_key
from .keyframe import KeyframeError

MIN_BOX_SHARE = 1e-3    # a mesh filling less of its bounding box costs too many tests per particle
SURPLUS = 0.005         # share of count a fill may hold over it (the surface-most trimmed) to end the search
NARROW = SURPLUS / 2    # a bracket this narrow (relative) ends it: the count jumps over the band there
MAX_FILLS = 40          # fills the spacing search may take (1-8 on the package's meshes)


@njit(cache=True, parallel=True)
def winding_numbers(points, vertices, faces):
    """Generalized winding number of a triangle soup at each point (Jacobson et
    al. 2013): the sum of signed solid angles / 4 pi, by Van Oosterom and
    Strackee's formula. 1 inside a closed mesh, 0 outside, in between near holes."""
    out = np.empty(points.shape[0])
    for p in prange(points.shape[0]):
        total = 0.0
        for f in range(faces.shape[0]):
            a0 = vertices[faces[f, 0], 0] - points[p, 0]
            a1 = vertices[faces[f, 0], 1] - points[p, 1]
            a2 = vertices[faces[f, 0], 2] - points[p, 2]
            b0 = vertices[faces[f, 1], 0] - points[p, 0]
            b1 = vertices[faces[f, 1], 1] - points[p, 1]
            b2 = vertices[faces[f, 1], 2] - points[p, 2]
            c0 = vertices[faces[f, 2], 0] - points[p, 0]
            c1 = vertices[faces[f, 2], 1] - points[p, 1]
            c2 = vertices[faces[f, 2], 2] - points[p, 2]
            la = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            lb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            lc = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            det = (a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0))
            div = (la * lb * lc + (a0 * b0 + a1 * b1 + a2 * b2) * lc + (a0 * c0 + a1 * c1 + a2 * c2) * lb
                   + (b0 * c0 + b1 * c1 + b2 * c2) * la)
            total += 2.0 * np.arctan2(det, div)
        out[p] = total / (4.0 * np.pi)
    return out


def inside(mesh, points):
    """Boolean mask of the points inside the mesh."""
    if mesh.is_watertight:
        return mesh.contains(points)
    w = winding_numbers(np.ascontiguousarray(points, dtype=np.float64),
                        np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                        np.ascontiguousarray(mesh.faces, dtype=np.int64))
    return np.abs(w) > 0.5  # either orientation of the faces


def fill(mesh, spacing, advance=None):
    """Cell-centred lattice points of the given spacing inside the mesh, tested slab by slab (advance(rows)
    after each, for progress)."""
    lo, hi = mesh.bounds
    xs, ys, zs = lattice_axes(lo + 0.5 * spacing, hi - 0.5 * spacing, spacing)
    return fill_slabs(xs, ys, zs, lambda pts: inside(mesh, pts), advance)


def mesh_volume(mesh, count):
    """The volume the fill will cover: exact for a watertight mesh, else the
    share of a probe lattice (about 4 count points over the box) inside it."""
    box = float(np.prod(mesh.extents))
    if mesh.is_watertight:
        return abs(float(mesh.volume))
    if box <= 0.0:
        return 0.0
    probe = (box / (4 * count)) ** (1.0 / 3.0)
    return len(fill(mesh, probe)) * probe ** 3


def _trim_to(points, spacing, count):
    """Drop the len(points) - count surface-most points: fewest lattice
    neighbours inside first, then farthest from the centroid."""
    surplus = len(points) - count
    if surplus <= 0:
        return points
    ijk = np.rint((points - points.min(axis=0)) / spacing).astype(np.int64) + 1  # 1 up: no neighbour wraps
    key = cell_key(ijk[:, 0], ijk[:, 1], ijk[:, 2])
    inner = np.zeros(len(points), dtype=np.int64)
    for axis in range(3):
        for step in (-1, 1):
            shifted = ijk.copy()
            shifted[:, axis] += step
            inner += np.isin(cell_key(shifted[:, 0], shifted[:, 1], shifted[:, 2]), key)
    far = np.linalg.norm(points - points.mean(axis=0), axis=1)
    order = np.lexsort((-far, inner))  # fewest inner neighbours first, then farthest
    return np.delete(points, order[:surplus], axis=0)


def sample_exact(mesh, count, volume=None, advance=None):
    """Exactly `count` points filling the mesh, the lattice spacing searched (advance(1) after each fill).

    Returns (points in the mesh's frame, spacing used). Raises KeyframeError
    if the mesh holds nothing or fills too little of its box to be sampled
    at a cost bounded by `count`. `volume`: mesh_volume(mesh, count), if the
    caller has it already (for an open mesh it costs a probe fill).

    A fill's count goes as spacing^-3, so each next spacing is the one that
    law gives through the last fill, aimed inside [count, count + SURPLUS
    count] until two fills bracket it, then bisection: 1-8 fills where a
    plain bisection to the largest spacing took 17, each fill a full inside
    test of the lattice (most of a keyframe's CPU time in the worker)."""
    volume = mesh_volume(mesh, count) if volume is None else volume
    box = float(np.prod(mesh.extents))
    if not volume > 0.0:
        raise KeyframeError('mesh holds no volume (no point inside it); is it a closed surface?')
    if volume < MIN_BOX_SHARE * box:
        raise KeyframeError(f'mesh fills {volume / box:.2g} of its bounding box (under {MIN_BOX_SHARE:g}): it is '
                            'flat, hollow or thin, and cannot be filled at a cost bounded by the body')
    enough = count + int(SURPLUS * count)
    aim = 0.5 * (count + enough)
    held = None  # (spacing, points): the largest spacing tried whose fill holds count
    small = np.inf  # the smallest spacing tried whose fill holds fewer
    spacing = (volume / count) ** (1.0 / 3.0)
    for _ in range(MAX_FILLS):
        points = fill(mesh, spacing)
        if advance is not None:
            advance(1)
        if len(points) >= count and (held is None or spacing > held[0]):
            held = (spacing, points)
        elif len(points) < count:
            small = min(small, spacing)
        if held is not None and (len(held[1]) <= enough or small - held[0] <= NARROW * held[0]):
            break  # few enough to trim, or a count that jumps over the band (a layer enters at once)
        if held is not None and small < np.inf:
            spacing = 0.5 * (held[0] + small)  # bracketed: counts come in layers there, the law overshoots them
        else:
            spacing *= np.clip((len(points) / aim) ** (1.0 / 3.0), 0.5, 1.1)
    else:
        if held is None:
            raise KeyframeError(f'no lattice spacing held {count} points in {MAX_FILLS} fills of the mesh')
    return _trim_to(held[1], held[0], count), held[0]
