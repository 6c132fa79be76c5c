"""The robust rotation extraction: equal to the polar rotation for good input,
a proper finite rotation for degenerate input."""
import numpy as np
import pytest

from solver.rotation import _turn, extract_rotation, extrapolate, quat_to_matrix
from solver.surface.camera import _quaternion


def polar_rotation(a):
    u, _, vt = np.linalg.svd(a)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def extract(a, q=None, iterations=200):
    q = np.array([1.0, 0, 0, 0]) if q is None else q
    r = np.empty((3, 3))
    extract_rotation(np.ascontiguousarray(a, dtype=np.float64), q, r, iterations, 1e-12)
    return r


def assert_proper(r):
    assert np.isfinite(r).all()
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)
    assert np.abs(r.T @ r - np.eye(3)).max() < 1e-6


def test_matches_polar_decomposition_of_rotation_times_stretch(rng):
    for _ in range(50):
        rot = random_rotation(rng)
        m = rng.normal(size=(3, 3))
        stretch = m @ m.T + 0.5 * np.eye(3)  # symmetric positive definite
        r = extract(rot @ stretch)
        assert_proper(r)
        assert np.abs(r - polar_rotation(rot @ stretch)).max() < 1e-6


@pytest.mark.parametrize('name, a', [
    ('single particle (zero)', np.zeros((3, 3))),
    ('collinear (rank 1)', np.outer([1.0, 2.0, 0.5], [0.3, -1.0, 2.0])),
    ('planar (rank 2)', np.array([[1.0, 0.2, 0.0], [0.1, 2.0, 0.0], [0.3, 0.0, 0.0]])),
    ('coincident (tiny)', np.full((3, 3), 1e-30)),
    ('mirrored (det < 0)', np.diag([1.0, 1.0, -1.0]) @ np.diag([2.0, 1.0, 0.5])),
])
def test_degenerate_clusters_give_a_proper_rotation(name, a):
    assert_proper(extract(a))


def test_warm_start_converges_in_few_iterations(rng):
    rot = random_rotation(rng)
    q = np.array([1.0, 0, 0, 0])
    r = np.empty((3, 3))
    extract_rotation(rot, q, r, 200, 1e-12)
    used = extract_rotation(rot, q, r, 200, 1e-12)  # same input again, warm
    assert used <= 1
    assert np.abs(r - rot).max() < 1e-9


@pytest.mark.parametrize('stretch', [(1.0, 1.0, 1.0), (3.0, 1.0, 0.05), (10.0, 0.1, 0.1), (1.0, 1.0, 0.0)],
                         ids=['isotropic', 'flat', 'long', 'planar'])
def test_a_warm_start_converges_quadratically_for_every_stretch(rng, stretch):
    """From a start 0.1 rad off (what a running step's extrapolation leaves, and more), a flat, a long and
    a planar cluster reach the polar rotation to 1e-10 in at most 4 iterations: the paper's step, a factor
    1/3 an iteration for an isotropic stretch and slower for an anisotropic one, would need over 20."""
    for _ in range(20):
        rot = random_rotation(rng)
        basis = random_rotation(rng)
        a = rot @ basis @ np.diag(stretch) @ basis.T
        axis = rng.normal(size=3)
        q = _quaternion(rot)
        _turn(q, np.cos(0.05), *(np.sin(0.05) * axis / np.linalg.norm(axis)))  # 0.1 rad off
        r = np.empty((3, 3))
        used = extract_rotation(a, q, r, 50, 1e-10)
        assert used <= 4
        assert np.abs(r - rot).max() < 1e-9


def matrix(q):
    r = np.empty((3, 3))
    quat_to_matrix(q, r)
    return r


def test_extrapolation_repeats_the_last_change_of_rotation(rng):
    for _ in range(20):
        q0, q1 = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 4)))
        r0, r1 = matrix(q0), matrix(q1)
        q, last = q1.copy(), q0.copy()
        extrapolate(q, last)
        assert np.allclose(matrix(q), r1 @ r0.T @ r1, atol=1e-12)  # the change r1 r0^T applied once more
        assert np.allclose(last, q1) and np.linalg.norm(q) == pytest.approx(1.0)


def test_extrapolating_from_a_steady_turn_lands_on_the_next_rotation():
    def turn(angle):  # about a fixed tilted axis
        axis = np.array([1.0, 2.0, 2.0]) / 3.0
        return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])
    q, last = turn(0.3), turn(0.2)
    extrapolate(q, last)
    assert np.allclose(matrix(q), matrix(turn(0.4)), atol=1e-12)


def test_rotation_matrix_normalises_and_matches_rodrigues(rng):
    from solver.rotation import rotation_matrix
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = 1.234
    q = 3.0 * np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])  # not unit: normalised first
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rodrigues = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    assert np.allclose(rotation_matrix(q), rodrigues, atol=1e-12)
