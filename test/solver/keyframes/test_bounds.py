"""The control's bounds (solver/keyframes/bounds.py): each kernel against plain numpy, and the travel time
against the motion it describes."""
import numpy as np
import pytest

from solver.keyframes.bounds import GUARD_SHARE, Bounds, _bound_change, max_distance, shape_reach
from solver.rotation import rotation_matrix
from solver.schema import Params


def numpy_bound_change(v, dv_physics, dv, speed, change):
    physics = v + dv_physics
    c = dv - dv_physics
    n = np.linalg.norm(c, axis=1, keepdims=True)
    c = np.where(n > change, c * change / np.maximum(n, 1e-300), c)
    w = physics + c
    top = np.maximum(speed, np.linalg.norm(physics, axis=1, keepdims=True))
    s = np.linalg.norm(w, axis=1, keepdims=True)
    w = np.where(s > top, w * top / np.maximum(s, 1e-300), w)
    return w - v


def test_bound_change_matches_numpy_and_leaves_the_rest_bit_for_bit(rng):
    n = 2000
    v = rng.normal(scale=2.0, size=(n, 3))
    dv_physics = rng.normal(scale=0.05, size=(n, 3))
    dv = dv_physics + rng.normal(scale=0.5, size=(n, 3)) * rng.uniform(0, 1, size=(n, 1)) ** 4
    want = numpy_bound_change(v, dv_physics, dv, 3.0, 0.2)
    untouched = (np.linalg.norm(dv - dv_physics, axis=1) <= 0.2) & (np.linalg.norm(v + dv, axis=1) <= np.maximum(
        3.0, np.linalg.norm(v + dv_physics, axis=1)))
    before = dv.copy()
    limited = _bound_change(v, dv_physics, dv, 3.0, 0.2)
    assert np.allclose(dv, want, atol=1e-12)
    assert limited == n - untouched.sum() and 0 < limited < n
    assert np.array_equal(dv[untouched], before[untouched])
    control = np.linalg.norm(dv - dv_physics, axis=1)
    assert control.max() <= 0.2 + 1e-12
    speed, physics = np.linalg.norm(v + dv, axis=1), np.linalg.norm(v + dv_physics, axis=1)
    assert (speed <= np.maximum(3.0, physics) + 1e-12).all()  # never faster than the bound, or than physics


def test_max_distance_and_shape_reach_match_numpy(rng):
    x, targets = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    assert max_distance(x, targets) == pytest.approx(np.linalg.norm(targets - x, axis=1).max())
    q = rng.normal(size=4)
    rot = rotation_matrix(q / np.linalg.norm(q))
    c, ct = x.mean(0), targets.mean(0)
    goal = (targets - ct) @ rot  # rot^T (t - ct), row by row
    assert shape_reach(x, targets, c, ct, rot) == pytest.approx(np.linalg.norm(goal - (x - c), axis=1).max())
    # the body's own targets, turned and moved: nothing left for the shape to do
    moved = (x - c) @ rot.T + [1.0, 2.0, 3.0]
    assert shape_reach(x, moved, c, moved.mean(0), rot) < 1e-12


@pytest.mark.parametrize('distance', [0.001, 0.05, 0.0917, 0.5, 3.0])
def test_travel_time_is_the_rest_to_rest_motion_within_both_bounds(distance):
    b = Bounds(3.0, 98.1)
    t = b.travel_time(distance)
    # integrate the bang-coast-bang motion it describes: accelerate, coast at the speed bound, brake
    steps = 200000
    dt = t / steps
    x = v = 0.0
    top = 0.0
    for k in range(steps):
        remaining = distance - x
        braking = v * v / (2 * b.acceleration) >= remaining - 1e-12
        v = max(0.0, v - b.acceleration * dt) if braking else min(b.speed, v + b.acceleration * dt)
        x += v * dt
        top = max(top, v)
    assert x == pytest.approx(distance, rel=2e-3)
    assert top <= b.speed + 1e-9


def test_the_speed_bound_stays_below_the_health_checks():
    params = Params(max_speed=10.0, max_acceleration=50.0)
    assert Bounds.of(params, 6.0).speed == GUARD_SHARE * 6.0 < 6.0
    assert Bounds.of(params, 100.0).speed == 10.0


def test_rigid_change_keeps_the_rigid_motion_within_both_bounds_and_leaves_a_small_one_alone():
    b = Bounds(3.0, 100.0)
    h, radius = 0.002, 0.2  # 0.2 m/s of change at the rim at the most
    u, w = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 5.0])  # rim speed 2 m/s
    du, dw = np.array([0.05, 0.0, 0.0]), np.array([0.0, 0.0, 0.25])  # 0.1 m/s at the rim
    same = b.rigid_change(u, w, du, dw, radius, h)
    assert same[0] is du and same[1] is dw  # the very arrays: within both
    big_u, big_w = 4 * du, 4 * dw  # 0.4 m/s at the rim: halved to 0.2
    su, sw = b.rigid_change(u, w, big_u, big_w, radius, h)
    assert np.allclose(su, du * 2) and np.allclose(sw, dw * 2)
    fast_u, fast_w = np.array([2.0, 0.0, 0.0]), np.array([0.0, 0.0, 4.9])  # rim 2.98 m/s, a change to 3.18
    su, sw = b.rigid_change(fast_u, fast_w, 2 * du, 2 * dw, radius, h)
    nu, nw = fast_u + su, fast_w + sw
    assert np.linalg.norm(nu) + np.linalg.norm(nw) * radius == pytest.approx(3.0)
    assert np.allclose(np.cross(nu, fast_u + 2 * du), 0) and np.allclose(np.cross(nw, fast_w + 2 * dw), 0)
