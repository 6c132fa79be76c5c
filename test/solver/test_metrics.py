"""Connected components against scipy's graph labelling of brute-force pairs."""
import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components as scipy_components

from solver.metrics import aspect_ratio, connected_components, kinetic_energy


def test_components_match_scipy(rng):
    x = np.concatenate([rng.normal(size=(300, 3)) * 0.02 + c for c in ([0, 0, 0], [1, 0, 0], [0, 1, 0])])
    x = np.concatenate([x, rng.uniform(-1, 2, size=(50, 3))])  # scattered loners
    radius = 0.03
    labels, sizes = connected_components(x, radius)
    d = np.linalg.norm(x[:, None] - x[None], axis=-1) < radius
    count, ref = scipy_components(csr_matrix(d), directed=False)
    assert len(sizes) == count
    assert sizes.sum() == len(x) and np.all(np.diff(sizes) <= 0)
    for label in range(count):  # same partition, whatever the numbering
        members = labels == label
        assert len(set(ref[members])) == 1 and (ref == ref[members][0]).sum() == members.sum()


def test_kinetic_energy_and_aspect_ratio():
    m = np.array([2.0, 1.0])
    v = np.array([[1.0, 0, 0], [0, 2.0, 0]])
    assert kinetic_energy(m, v) == 0.5 * (2 * 1 + 1 * 4)
    assert aspect_ratio(np.array([[0, 0, 0], [4.0, 1, 2]])) == 2.0


def test_below_surface_counts_the_upper_particles_under_the_lower_ones_top_in_their_column():
    from solver.metrics import below_surface
    d = 0.01
    grid = np.stack(np.meshgrid(np.arange(4) * d, np.arange(4) * d, np.arange(3) * d, indexing='ij'), -1).reshape(-1, 3)
    above = grid + [0, 0, 3 * d]  # a second block on top of the first: none under
    x = np.concatenate([grid, above, [[0.0, 0.0, 0.5 * d], [0.0, 0.0, 1.6 * d], [0.1, 0.1, -1.0]]])
    lower = np.arange(len(x)) < len(grid)
    upper = ~lower
    # of the 48 + 3 upper ones: one half a spacing deep in column (0, 0) (under), one 0.4 spacings under its
    # top (not), one far below but in a column with no lower particle (not)
    assert below_surface(x, lower, upper, d) == pytest.approx(1 / 51)
    assert below_surface(x[:-3], lower[:-3], upper[:-3], d) == 0.0


def test_mixed_in_is_zero_for_two_blocks_in_contact_and_counts_what_entered():
    from solver.metrics import mixed_in
    d = 0.01
    grid = np.stack(np.meshgrid(np.arange(6) * d, np.arange(6) * d, np.arange(3) * d, indexing='ij'), -1).reshape(-1, 3)
    x = np.concatenate([grid, grid + [0, 0, 3 * d]])  # the upper block rests on the lower one, a spacing apart
    lower = np.arange(len(x)) < len(grid)
    assert mixed_in(x, ~lower, lower, 1.5 * d) == 0.0
    x[len(grid)] = grid[43] + [0.3 * d, 0.3 * d, 0.0]  # one upper particle pushed into the lower block's middle
    assert mixed_in(x, ~lower, lower, 1.5 * d) == pytest.approx(1 / len(grid))
