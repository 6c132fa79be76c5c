"""Fill a body's volume with particles on a cubic lattice of spacing d.

A lattice (rather than random sampling) gives every interior particle the same
neighbourhood, so the rest density is uniform from the first step and the
particle mass can be calibrated once from the lattice sum of the kernel."""
import os

import numpy as np

from .lattice import fill_slabs, lattice_axes
from .schema import SceneError


def box_axes(center, size, spacing):
    """The lattice axes of a box of `size` (m): round(size / d) particles along each axis."""
    counts = np.maximum(np.rint(np.asarray(size) / spacing).astype(np.int64), 1)
    half = 0.5 * (counts - 1) * spacing
    c = np.asarray(center, dtype=np.float64)
    return lattice_axes(c - half, c + half, spacing)


def sphere_axes(center, radius, spacing):
    """The lattice axes of the cube around a ball."""
    c = np.asarray(center, dtype=np.float64)
    return lattice_axes(c - radius, c + radius, spacing)


def cylinder_axes(center, radius, height, spacing):
    """The lattice axes of the box around an upright cylinder (its axis along z)."""
    c = np.asarray(center, dtype=np.float64)
    reach = np.array([radius, radius, 0.5 * height])
    return lattice_axes(c - reach, c + reach, spacing)


def box(center, size, spacing, advance=None):
    """A box of `size` (m), filled."""
    return fill_slabs(*box_axes(center, size, spacing), advance=advance)


def sphere(center, radius, spacing, advance=None):
    """The lattice points within `radius` of `center`."""
    c = np.asarray(center, dtype=np.float64)
    return fill_slabs(*sphere_axes(c, radius, spacing),
                      lambda pts: np.linalg.norm(pts - c, axis=1) <= radius + 1e-9, advance)


def cylinder(center, radius, height, spacing, advance=None):
    """The lattice points of an upright cylinder: within `radius` of its axis (along z), `height` tall."""
    c = np.asarray(center, dtype=np.float64)
    return fill_slabs(*cylinder_axes(c, radius, height, spacing),
                      lambda pts: np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1]) <= radius + 1e-9, advance)


def rows(body, spacing):
    """The x rows sample() reports to `advance` in all (None for a mesh: its fill's lattice is its own)."""
    if body.shape == 'box':
        return len(box_axes(body.center, body.size, spacing)[0])
    if body.shape == 'sphere':
        return len(sphere_axes(body.center, body.radius, spacing)[0])
    if body.shape == 'cylinder':
        return len(cylinder_axes(body.center, body.radius, body.height, spacing)[0])
    return None


def mesh(path, center, scale, spacing, source='<scene>', advance=None, limits=None):
    """The lattice points inside a watertight mesh file, its bounding-box centre at `center`: read and filled
    as keyframe meshes are (keyframes.mesh_files, keyframes.mesh_fill), their errors said as scene errors.
    `limits` (keyframes.sampling.Limits): faces, bytes and roots a mesh from another node may have."""
    from .keyframes.keyframe import KeyframeError  # only scenes with mesh bodies pay for trimesh
    from .keyframes.mesh_files import load_mesh
    from .keyframes.mesh_fill import fill

    if not os.path.isfile(path):
        raise SceneError(f'{source}: body mesh {path!r} does not exist; give a path relative to the scene file')
    try:
        tm = load_mesh(path) if limits is None else load_mesh(path, limits.max_faces, limits.max_bytes, limits.roots)
    except KeyframeError as exc:
        raise SceneError(f'{source}: body: {exc}') from None
    if not tm.is_watertight:
        raise SceneError(f'{source}: body mesh {path!r} is not watertight, so its inside is undefined; '
                         'close its holes (e.g. trimesh.repair.fill_holes) or use a box or sphere body')
    tm.apply_scale(scale)
    lo, hi = tm.bounds
    pts = fill(tm, spacing, advance) + (np.asarray(center) - 0.5 * (lo + hi))  # cell-centred sites, off the faces
    if len(pts) == 0:
        raise SceneError(f'{source}: body mesh {path!r} holds no lattice point at spacing {spacing}; '
                         'use a smaller spacing or a larger scale')
    return pts


def sample(body, spacing, base_dir, source='<scene>', advance=None):
    """Particle positions (float64, M x 3) for one validated body block; advance(rows) after each slab."""
    if body.shape == 'box':
        return box(body.center, body.size, spacing, advance)
    if body.shape == 'sphere':
        return sphere(body.center, body.radius, spacing, advance)
    if body.shape == 'cylinder':
        return cylinder(body.center, body.radius, body.height, spacing, advance)
    return mesh(os.path.join(base_dir, body.mesh), body.center, body.scale, spacing, source, advance)
