"""Walls against a numpy reference, and a fast body thrown at a wall stays in."""
from types import SimpleNamespace

import numpy as np
from simhelpers import numpy_limit, simulate

from solver.effects import boundary


def numpy_walls(x, v, points, normals, mu, e):
    x, v = x.astype(np.float64).copy(), v.astype(np.float64).copy()
    for p, n in zip(points, normals):
        depth = (x - p) @ n
        hit = depth < 0
        x[hit] -= depth[hit, None] * n
        vn = v @ n
        into = hit & (vn < 0)
        vt = v - vn[:, None] * n
        speed_t = np.linalg.norm(vt, axis=1)
        dvn = -(1 + e) * vn
        with np.errstate(divide='ignore', invalid='ignore'):
            scale = np.where(speed_t > mu * dvn, 1 - mu * dvn / speed_t, 0.0)
        v[into] = scale[into, None] * vt[into] - e * vn[into, None] * n
    return x, v


def test_walls_match_numpy_reference(rng):
    points = np.array([[0, 0, 0], [0, 0, 0], [1, 1, 1]], dtype=np.float64)
    normals = np.array([[0, 0, 1], [1, 0, 0], [-1, -1, -1]], dtype=np.float64) / np.array([[1], [1], [np.sqrt(3)]])
    x = rng.uniform(-0.3, 1.3, size=(2000, 3)).astype(np.float32)
    v = rng.normal(size=(2000, 3)).astype(np.float32)
    want_x, want_v = numpy_walls(x, v, points, normals, 0.4, 0.3)
    boundary._solve_walls(x, v, points, normals, 0.4, 0.3)
    assert np.allclose(x, want_x, atol=1e-6)
    assert np.allclose(v, want_v, atol=1e-5)


def test_fast_body_thrown_at_a_wall_stays_inside_and_finite():
    walls = {'box': {'min': [-0.2, -0.2, 0.0], 'max': [0.2, 0.2, 0.4]}, 'friction': 0.2, 'restitution': 0.5}
    bodies = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.1], 'radius': 0.04, 'velocity': [20.0, 0.0, 0.0]}]
    effects = {'gravity': {}, 'sph': {}, 'shape_matching': {}, 'boundary': walls}
    _, frame = simulate(bodies, effects, steps=200, alpha=0.5)
    assert frame.is_finite()
    p = frame.positions
    assert p.min(axis=0).min() >= -0.2 - 1e-6 and p[:, :2].max() <= 0.2 + 1e-6 and p[:, 2].min() >= -1e-6


def test_speculative_walls_match_numpy_reference(rng):
    points = np.array([[0, 0, 0], [0, 0, 0], [1, 1, 1]], dtype=np.float64)
    normals = np.array([[0, 0, 1], [1, 0, 0], [-1, -1, -1]], dtype=np.float64) / np.array([[1], [1], [np.sqrt(3)]])
    x = rng.uniform(-0.1, 1.1, size=(2000, 3)).astype(np.float32)
    v = rng.normal(scale=20.0, size=(2000, 3))
    want = numpy_limit(x, v, points, normals, 0.01, 0.4, 0.3)
    boundary._limit_walls(x, v, points, normals, 0.01, 0.4, 0.3)
    assert np.abs(v - want).max() < 1e-9 * np.abs(want).max()
    assert (np.abs(want - numpy_limit(x, want, points, normals, 0.01, 0.0, 0.0)) > 0).sum() < 0.2 * want.size


def test_speculative_walls_stop_a_particle_on_the_wall_within_the_substep():
    points, normals = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    x = np.array([[0.0, 0.0, 0.003]], dtype=np.float32)
    v = np.array([[0.5, 0.0, -2.0]])
    boundary._limit_walls(x, v, points, normals, 0.01, 0.1, 0.0)
    assert abs(v[0, 2] + 0.3) < 1e-7                # 3 mm in 10 ms: it ends on the wall, no further (float32 x)
    assert abs(v[0, 0] - (0.5 - 0.1 * 1.7)) < 1e-8  # Coulomb: mu times the normal change off the tangential speed
    free = np.array([[0.5, 0.0, -0.2]])
    boundary._limit_walls(x, free, points, normals, 0.01, 0.1, 0.0)
    assert free.tolist() == [[0.5, 0.0, -0.2]]  # 2 mm in 10 ms does not reach it: untouched


def test_depth_behind_matches_a_loop_over_points_and_planes(rng):
    points = rng.uniform(-1.5, 1.5, size=(200, 3))
    walls = boundary.wall_planes(SimpleNamespace(box=SimpleNamespace(min=[-1.0, -1.0, 0.0], max=[1.0, 1.0, 1.0]),
                                                 planes=[SimpleNamespace(point=[0, 0, 0.5], normal=[1, 1, 0])]))
    want = [max([0.0] + [-(p - o) @ n for o, n in zip(*walls)]) for p in points]
    assert np.allclose(boundary.depth_behind(points, walls), want)
    assert (boundary.depth_behind(np.array([[0.5, 0.5, 0.75]]), walls) == 0.0).all()  # inside every wall


def test_shift_inside_moves_each_walls_deepest_point_onto_it(rng):
    box = boundary.wall_planes(SimpleNamespace(box=SimpleNamespace(min=[-1.0, -1.0, 0.0], max=[1.0, 1.0, 1.0]),
                                               planes=[]))
    points = rng.uniform(-0.3, 0.3, size=(200, 3)) + [0.9, -0.2, 0.1]  # through the +x wall and the floor
    want = np.array([min(0.0, 1.0 - points[:, 0].max()), 0.0, max(0.0, -points[:, 2].min())])
    assert np.allclose(boundary.shift_inside(points, box), want)
    assert np.array_equal(boundary.shift_inside(points - [0.9, -0.2, 0.1] + [0.0, 0.0, 0.5], box), np.zeros(3))
    slanted = boundary.wall_planes(SimpleNamespace(box=None, planes=[
        SimpleNamespace(point=[0, 0, 0], normal=[0, 0, 1]), SimpleNamespace(point=[0, 0, 0.2], normal=[1, 0, 1])]))
    shift = boundary.shift_inside(points, slanted)
    assert shift is not None and boundary.depth_behind(points + shift, slanted).max() < 1e-9
    assert boundary.shift_inside(points * 5.0, box) is None  # 3 m wide in a 2 m box
