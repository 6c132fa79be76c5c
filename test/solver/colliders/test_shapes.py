"""The analytic shapes' signed distances and normals against a brute-force reference: the nearest of many
points spread over the surface, and a plain inside test."""
import numpy as np
import pytest

from solver.colliders.contact import EMPTY_GRID
from solver.colliders.shapes import BOX, CAPSULE, CYLINDER, KINDS, PLANE, SPHERE, bounding_radius, distance

R, HALF = 0.05, 0.04  # radius, half length
HALVES = np.array([0.05, 0.03, 0.02])


def _sphere_points(n, rng):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def surface(kind, n=400_000, rng=np.random.default_rng(0)):
    """Points spread densely over each shape's surface, and a plain inside test."""
    if kind == SPHERE:
        return R * _sphere_points(n, rng), lambda p: np.linalg.norm(p, axis=1) < R
    if kind == BOX:
        pts = rng.uniform(-1.0, 1.0, size=(n, 3)) * HALVES
        face = rng.integers(0, 3, n)
        pts[np.arange(n), face] = np.sign(rng.uniform(-1, 1, n)) * HALVES[face]
        return pts, lambda p: (np.abs(p) < HALVES).all(axis=1)
    if kind == CAPSULE:
        pts = R * _sphere_points(n, rng)
        pts[:, 2] += np.where(pts[:, 2] > 0, HALF, -HALF)
        side = rng.uniform(size=n) < 0.5
        angle = rng.uniform(0, 2 * np.pi, n)
        pts[side] = np.stack([R * np.cos(angle), R * np.sin(angle), rng.uniform(-HALF, HALF, n)], axis=1)[side]

        def inside(p):
            return np.linalg.norm(p - np.stack([0 * p[:, 0], 0 * p[:, 0], np.clip(p[:, 2], -HALF, HALF)], 1),
                                  axis=1) < R
        return pts, inside
    if kind == CYLINDER:
        angle = rng.uniform(0, 2 * np.pi, n)
        radial = np.where(rng.uniform(size=n) < 0.5, R, R * np.sqrt(rng.uniform(size=n)))
        z = np.where(radial == R, rng.uniform(-HALF, HALF, n), np.sign(rng.uniform(-1, 1, n)) * HALF)
        return (np.stack([radial * np.cos(angle), radial * np.sin(angle), z], axis=1),
                lambda p: (np.hypot(p[:, 0], p[:, 1]) < R) & (np.abs(p[:, 2]) < HALF))
    raise AssertionError(kind)


DIMS = {SPHERE: np.array([R, 0.0, 0.0]), BOX: HALVES, CAPSULE: np.array([R, HALF, 0.0]),
        CYLINDER: np.array([R, HALF, 0.0])}


@pytest.mark.parametrize('kind', [SPHERE, BOX, CAPSULE, CYLINDER], ids=['sphere', 'box', 'capsule', 'cylinder'])
def test_signed_distance_and_normal_match_the_nearest_surface_point(kind):
    from scipy.spatial import cKDTree
    pts, inside = surface(kind)
    rng = np.random.default_rng(1)
    probes = rng.uniform(-0.1, 0.1, size=(3000, 3))
    gap, nearest = cKDTree(pts).query(probes)
    expected = np.where(inside(probes), -gap, gap)
    got = np.array([distance(kind, DIMS[kind], EMPTY_GRID, np.zeros(3), 1.0, *p) for p in probes])
    assert np.abs(got[:, 0] - expected).max() < 1.5e-3  # m: the samples lie about 0.2 mm apart
    away = np.abs(expected) > 0.01  # the normal points from the nearest surface point (inwards for inside points)
    toward = (probes - pts[nearest]) / gap[:, None] * np.sign(expected)[:, None]
    cosine = np.sum(got[away, 1:] * toward[away], axis=1)
    assert np.median(cosine) > 0.999 and cosine.min() > 0.9
    assert np.allclose(np.linalg.norm(got[:, 1:], axis=1), 1.0)
    assert (np.linalg.norm(probes[expected < 0], axis=1) <= bounding_radius(kind, DIMS[kind]) + 1e-12).all()


def test_a_plane_keeps_the_positive_z_side():
    for p in ([0.3, -2.0, 0.01], [5.0, 1.0, -0.02]):
        phi, *normal = distance(PLANE, np.zeros(3), EMPTY_GRID, np.zeros(3), 1.0, *p)
        assert phi == p[2] and normal == [0.0, 0.0, 1.0]


def test_every_kind_has_a_name():
    assert sorted(KINDS.values()) == list(range(6))
