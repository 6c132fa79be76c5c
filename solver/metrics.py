"""Measurements of a Frame or a particle set, used by the runner's summary and
by the tests that check physical claims."""
import numpy as np
from numba import njit

from .neighbors import NeighborGrid


def chamfer(a, b, tree_b=None):
    """Chamfer distance: the mean distance from each point of a to the nearest of b and back,
    averaged; pairing-free, so it compares shapes. `tree_b`: a k-d tree of b already built.

    The tree of a is built unbalanced (half the build time, same answers) and
    the queries use every core: at 10k points of the default run 34-41 ms fell
    to 20-22 ms (same value), paid every `chamfer_every` steps under control."""
    from scipy.spatial import cKDTree
    tree_b = cKDTree(b) if tree_b is None else tree_b
    tree_a = cKDTree(a, balanced_tree=False)
    return 0.5 * (float(tree_b.query(a, workers=-1)[0].mean()) + float(tree_a.query(b, workers=-1)[0].mean()))


def kinetic_energy(mass, velocities):
    return 0.5 * float(np.sum(mass.astype(np.float64) * np.sum(velocities.astype(np.float64) ** 2, axis=1)))


def momentum(mass, velocities):
    return (mass.astype(np.float64)[:, None] * velocities.astype(np.float64)).sum(axis=0)


def angular_momentum(mass, positions, velocities):
    return (mass.astype(np.float64)[:, None] * np.cross(positions.astype(np.float64),
                                                         velocities.astype(np.float64))).sum(axis=0)


def aspect_ratio(positions):
    """Horizontal width over height (x extent / z extent) of a particle set."""
    extent = positions.max(axis=0) - positions.min(axis=0)
    return float(extent[0] / max(extent[2], 1e-12))


@njit(cache=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True)
def _label_components(table, counts, labels):
    n = counts.shape[0]
    parent = np.arange(n)
    for i in range(n):
        for jj in range(counts[i]):
            a = _find(parent, i)
            b = _find(parent, table[i, jj])
            if a != b:
                parent[max(a, b)] = min(a, b)
    for i in range(n):
        labels[i] = _find(parent, i)


def connected_components(positions, radius):
    """Label particles linked by chains of neighbours closer than `radius`.

    Returns (labels renumbered 0..k-1 by decreasing size, sizes)."""
    x = np.ascontiguousarray(positions, dtype=np.float32)
    grid = NeighborGrid(x.shape[0], radius).build(x)
    roots = np.empty(x.shape[0], dtype=np.int64)
    _label_components(grid.table, grid.counts, roots)
    _, inverse, sizes = np.unique(roots, return_inverse=True, return_counts=True)
    rank = np.empty_like(sizes)
    rank[np.argsort(-sizes, kind='stable')] = np.arange(len(sizes))
    return rank[inverse], np.sort(sizes)[::-1]


def below_surface(positions, lower, upper, spacing):
    """The share of the `upper` particles (a mask) under the `lower` ones' surface: in a column a spacing wide
    that holds lower particles, more than half a spacing under the highest of them. 0 where one body rests on
    the other; where they mix, the share of the upper one inside the lower."""
    cells = np.floor(positions[:, :2] / spacing).astype(np.int64)
    keys = cells[:, 0] * 1_000_003 + cells[:, 1]
    columns, where = np.unique(keys[lower], return_inverse=True)
    tops = np.full(len(columns), -np.inf)
    np.maximum.at(tops, where, positions[lower, 2])
    slot = np.searchsorted(columns, keys[upper])
    found = slot < len(columns)
    found[found] = columns[slot[found]] == keys[upper][found]
    under = np.zeros(int(upper.sum()), dtype=bool)
    under[found] = positions[upper, 2][found] < tops[slot[found]] - 0.5 * spacing
    return float(under.mean()) if len(under) else 0.0


def mixed_in(positions, inner, outer, radius):
    """The share of the `inner` particles (a mask) that lie inside the `outer` ones: more than half of their
    neighbours within `radius` are outer particles. Those in a contact layer have about a third, so this is
    0 where two bodies touch, and the share mixed in where one has entered the other."""
    from scipy.spatial import cKDTree
    if not inner.any() or not outer.any():
        return 0.0
    near_outer = cKDTree(positions[outer]).query_ball_point(positions[inner], radius, return_length=True)
    near_any = cKDTree(positions).query_ball_point(positions[inner], radius, return_length=True) - 1  # not itself
    return float(np.mean(near_outer > 0.5 * np.maximum(near_any, 1)))
