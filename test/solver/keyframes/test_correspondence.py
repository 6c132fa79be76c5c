"""Pairing body particles with keyframe particles: a bijection within 5% of the exact optimum."""
import numpy as np
import pytest
import trimesh
from scipy.optimize import linear_sum_assignment

from solver.bodies import box, sphere
from solver.keyframes.correspondence import correspond, cost
from solver.keyframes.mesh_fill import sample_exact


def optimal_cost(source, target):
    xs, ts = source - source.mean(0), target - target.mean(0)
    c = ((xs[:, None, :] - ts[None, :, :]) ** 2).sum(-1)
    rows, cols = linear_sum_assignment(c)
    return c[rows, cols].sum()


SHAPES = {
    'torus': trimesh.creation.torus(major_radius=0.06, minor_radius=0.025),
    'capsule': trimesh.creation.capsule(height=0.1, radius=0.035),
    'bar': trimesh.creation.box(extents=(0.2, 0.05, 0.04)),
}


@pytest.mark.parametrize('shape', SHAPES)
@pytest.mark.parametrize('radius', [0.04, 0.075])  # 257 and 1,791 particles
def test_pairing_is_a_bijection_within_5_percent_of_optimal(shape, radius):
    source = sphere((0.3, -0.1, 0.2), radius, 0.01)
    target, _ = sample_exact(SHAPES[shape], len(source))
    perm = correspond(source, target)
    assert sorted(perm.tolist()) == list(range(len(source)))
    xs, ts = source - source.mean(0), target - target.mean(0)
    assert cost(xs, ts, perm) <= 1.05 * optimal_cost(source, target)


def test_principal_axes_option_pairs_a_turned_shape_particle_for_particle():
    """An L-shaped body (no symmetry) and the same L turned 90 degrees: with
    principal axes each particle is paired with its own turned copy."""
    source = np.concatenate([box((0, 0, 0), (0.2, 0.04, 0.04), 0.01), box((-0.08, 0.06, 0), (0.04, 0.08, 0.04), 0.01)])
    turn = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    target = source @ turn.T
    plain = correspond(source, target)
    aligned = correspond(source, target, principal=True)
    assert sorted(aligned.tolist()) == list(range(len(source)))
    assert (aligned == np.arange(len(source))).mean() > 0.95
    assert (plain == np.arange(len(source))).mean() < 0.5  # without it, the pairing ignores the turn


def test_mismatched_sets_are_refused():
    with pytest.raises(ValueError, match='equal size'):
        correspond(np.zeros((5, 3)), np.zeros((6, 3)))


def test_claiming_shortest_pairs_first_matches_the_plain_loop():
    """_claim (njit) against the Python loop it replaced, on candidates with many ties and shared targets."""
    from solver.keyframes.correspondence import _claim
    rng = np.random.default_rng(7)
    for _ in range(20):
        n, k = int(rng.integers(5, 60)), int(rng.integers(1, 6))
        todo = np.sort(rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False))
        idx = rng.integers(0, n, size=(len(todo), k))
        dist = rng.integers(0, 5, size=(len(todo), k)).astype(np.float64)  # ties: the stable order decides
        order = np.argsort(dist, axis=None, kind='stable')
        perm, free = np.full(n, -1, dtype=np.int64), np.ones(n, dtype=bool)
        want, want_free = perm.copy(), free.copy()
        for r, c in zip(*np.unravel_index(order, dist.shape)):
            i, j = todo[r], idx[r, c]
            if want[i] < 0 and want_free[j]:
                want[i], want_free[j] = j, False
        _claim(order, todo, idx, perm, free)
        assert np.array_equal(perm, want) and np.array_equal(free, want_free)
