"""The cubic lattice that bodies and keyframe meshes are filled on: its axes over a box, its points, made
slab by slab so that a large body never holds more than SLAB candidate points at once."""
import numpy as np

SLAB = 1 << 18  # lattice points made (and tested) at once


def lattice_axes(lo, hi, spacing):
    """The coordinates along x, y and z of the lattice covering [lo, hi], centred in it."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    counts = np.maximum(np.floor((hi - lo) / spacing + 1e-9).astype(np.int64) + 1, 1)
    start = 0.5 * (lo + hi) - 0.5 * (counts - 1) * spacing
    return [start[k] + spacing * np.arange(counts[k]) for k in range(3)]


def grid_points(xs, ys, zs):
    """The points of the lattice with these axes, x slowest."""
    return np.stack(np.meshgrid(xs, ys, zs, indexing='ij'), axis=-1).reshape(-1, 3)


def fill_slabs(xs, ys, zs, keep=None, advance=None):
    """grid_points(xs, ys, zs), only those where keep(points) is True (all without keep), made SLAB points at a
    time; advance(rows) after each slab of x rows (progress)."""
    rows = max(1, SLAB // max(len(ys) * len(zs), 1))
    kept = []
    for k in range(0, len(xs), rows):
        pts = grid_points(xs[k:k + rows], ys, zs)
        kept.append(pts if keep is None else pts[keep(pts)])
        if advance is not None:
            advance(len(xs[k:k + rows]))
    return np.concatenate(kept) if kept else np.empty((0, 3))
