"""The hashed grid finds exactly the brute-force neighbour sets."""
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from solver.neighbors import NeighborGrid


def brute_force(x, radius):
    d2 = ((x[:, None, :].astype(np.float64) - x[None, :, :]) ** 2).sum(-1)
    return [set(np.nonzero(row < radius * radius)[0]) for row in d2]


def grid_sets(x, radius, capacity=48):
    g = NeighborGrid(len(x), radius, capacity=capacity).build(x)
    return [set(g.neighbors_of(i).tolist()) for i in range(len(x))], g


@pytest.mark.parametrize('n, spread', [(500, 0.1), (1500, 0.3), (300, 5.0)])
def test_random_points_match_brute_force(rng, n, spread):
    x = (rng.normal(size=(n, 3)) * spread - 0.7 * spread).astype(np.float32)  # negative cells too
    radius = 0.05
    got, g = grid_sets(x, radius)
    want = brute_force(x, radius)
    assert got == want
    assert all(len(g.neighbors_of(i)) == len(got[i]) for i in range(n))  # no duplicates


def test_table_grows_when_a_particle_has_more_neighbours_than_the_capacity(rng):
    x = (rng.random((400, 3)) * 0.02).astype(np.float32)  # 400 points inside one radius
    got, g = grid_sets(x, 0.05, capacity=8)
    assert g.table.shape[1] >= 400
    assert got == brute_force(x, 0.05)


def test_a_table_widened_by_a_pile_up_narrows_back_once_the_particles_spread(rng):
    """Under keyframe churn a pile-up doubled a table for the rest of the run (15 to 31 MB at 10k)."""
    spread = (rng.random((400, 3)) * 0.5).astype(np.float32)  # about 3 neighbours each
    piled = spread.copy()
    piled[:60] = piled[0] + (rng.random((60, 3)) * 0.02).astype(np.float32)  # 60 inside one radius
    g = NeighborGrid(400, 0.05, capacity=8)
    widths = []
    for x in (spread, piled, spread, piled, spread):
        g.build(x)
        widths.append(g.table.shape[1] - 1)
        assert [set(g.neighbors_of(i).tolist()) for i in range(400)] == brute_force(x, 0.05)
    rest = int(g.counts.max())
    narrowed = 8 if rest <= 6 else 16  # the first width (8), doubled until 3/4 of it holds the widest row
    assert widths == [8 if rest <= 8 else 16, 64, narrowed, 64, narrowed]


def test_a_widened_table_keeps_its_width_while_its_widest_row_fills_over_three_quarters_of_a_narrower_one():
    """The margin that keeps a width from changing at every query: widened to 16 by 9 neighbours, it stays at 16
    while the widest row holds 7 (over 3/4 of 8) and narrows to 8 at 6."""
    g = NeighborGrid(40, 0.05, capacity=8)

    def line(k):  # k points 1 cm apart (the middle one sees all k), the rest far from each other
        return np.array([[0.01 * i, 0.0, 0.0] for i in range(k)] + [[1.0 + 0.2 * i, 0.0, 0.0] for i in range(40 - k)],
                        dtype=np.float32)
    widths = []
    for k in (9, 7, 6, 9):
        g.build(line(k))
        assert int(g.counts.max()) == k
        widths.append(g.table.shape[1] - 1)
    assert widths == [16, 16, 8, 16]


def test_coincident_points_and_a_lattice_with_points_on_cell_faces():
    k = np.arange(6) * 0.01
    lattice = np.stack(np.meshgrid(k, k, k, indexing='ij'), -1).reshape(-1, 3)
    x = np.concatenate([lattice, lattice[:20]]).astype(np.float32)  # 20 duplicated particles
    got, _ = grid_sets(x, 0.02)
    assert got == brute_force(x, 0.02)


def test_order_is_a_permutation_grouping_each_cell():
    x = np.random.default_rng(1).random((1000, 3)).astype(np.float32)
    g = NeighborGrid(1000, 0.1).build(x)
    assert sorted(g.order.tolist()) == list(range(1000))
    h = g.slots[g.order]
    assert np.all(np.diff(h) >= 0)


def test_cells_far_apart_wrap_onto_shared_slots_and_still_match_brute_force(rng):
    blobs = rng.random((60, 3)) * 8.0 - 4.0  # 60 blobs of 50 points scattered over 400 cells a side
    x = (blobs[:, None, :] + rng.random((60, 50, 3)) * 0.05).reshape(-1, 3).astype(np.float32)
    got, g = grid_sets(x, 0.02)
    box = np.prod(g.box[1] - g.box[0] + 1)
    assert g.n_slots < box
    assert len(np.unique(g.slots)) < len(np.unique(g.keys))  # some slot holds more than one cell
    assert got == brute_force(x, 0.02)


def test_a_compact_body_gets_one_slot_per_cell():
    k = np.arange(20) * 0.01
    x = np.stack(np.meshgrid(k, k, k, indexing='ij'), -1).reshape(-1, 3).astype(np.float32)
    g = NeighborGrid(len(x), 0.02).build(x)
    assert len(np.unique(g.slots)) == len(np.unique(g.keys)) == g.runs


def test_a_row_holding_exactly_the_capacity_keeps_its_last_neighbour():
    """The row is full and later candidates (in the cells around, but too far) are not neighbours: none may
    take the last neighbour's place (found by the property test below; a row that fills exactly did not grow)."""
    ring = [[0.5 * np.cos(a), 0.5 * np.sin(a), 0.0] for a in (0.0, 2.1, 4.2)]
    far = [[1.2, 1.2, 0.0], [-1.3, 0.9, 0.5], [0.2, -1.5, 0.8], [1.8, 0.0, -0.4]]  # in the 27 cells, beyond 1
    x = np.array([[0.0, 0.0, 0.0], *ring, *far], dtype=np.float32)
    got, g = grid_sets(x, 1.0, capacity=4)
    assert got[0] == {0, 1, 2, 3} and g.table.shape[1] == 5  # four neighbours fit: no growth
    assert got == brute_force(x, 1.0)


@settings(max_examples=60, deadline=None, derandomize=True)
@example(n=170, blobs=1, spread=1.0, offset=0.0, radius=0.015625, seed=0)  # particle 169: exactly 4 neighbours
@given(n=st.integers(1, 400), blobs=st.integers(1, 6), spread=st.floats(1e-3, 50.0), offset=st.floats(-1e3, 1e3),
       radius=st.floats(0.005, 0.2), seed=st.integers(0, 2**31))
def test_any_point_set_matches_brute_force(n, blobs, spread, offset, radius, seed):
    """Clustered or scattered, compact or far wider than the table, near the origin or not."""
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(blobs, 3)) * spread + offset
    x = (centres[rng.integers(0, blobs, n)] + rng.normal(size=(n, 3)) * 0.05).astype(np.float32)
    got, _ = grid_sets(x, radius, capacity=4)
    assert got == brute_force(x, radius)


def test_wrong_shape_and_radius_are_refused():
    with pytest.raises(ValueError, match='radius'):
        NeighborGrid(10, 0.0)
    with pytest.raises(ValueError, match='shape'):
        NeighborGrid(10, 0.1).build(np.zeros((5, 3), dtype=np.float32))
