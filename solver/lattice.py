"""The cubic lattice that bodies and keyframe meshes are filled on: its axes over a box, its points."""
import numpy as np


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
