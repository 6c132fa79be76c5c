"""The lattice neighbour count the neighbour tables are sized from, against a brute-force count."""
import numpy as np

from solver.parts import lattice_neighbours


def test_lattice_neighbours_by_brute_force():
    k = np.arange(-4, 5)
    d = np.sqrt(k[:, None, None] ** 2 + k[None, :, None] ** 2 + k[None, None, :] ** 2)
    for radius in (1.0, 1.5, 1.8, 2.0, 2.5, 3.0, 3.7):
        assert lattice_neighbours(radius) == np.count_nonzero(d < radius - 1e-9)
