"""Connected components against scipy's graph labelling of brute-force pairs."""
import numpy as np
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
