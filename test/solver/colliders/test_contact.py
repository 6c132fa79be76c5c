"""One contact pass against a plain-numpy reference of the same rule, and the wrench summed from it."""
import numpy as np
import pytest

from solver.colliders import contact
from solver.colliders.shapes import BOX, SPHERE
from solver.rotation import rotation_matrix

R = 0.05
HALVES = np.array([0.05, 0.03, 0.02])


def box_distance(p):
    """Signed distance to the box and its outward normal, plain numpy (one point)."""
    q = np.abs(p) - HALVES
    if (q > 0).any():
        out = np.maximum(q, 0.0)
        return np.linalg.norm(out), np.sign(p) * out / np.linalg.norm(out)
    k = int(np.argmax(q))
    n = np.zeros(3)
    n[k] = np.sign(p[k])
    return q[k], n


def sphere_distance(p):
    return np.linalg.norm(p) - R, p / np.linalg.norm(p)


def reference(x, v, mass, field, centre, rot, linear, angular, mu, stick, reach, catch, h):
    """The contact rule written out per particle: put back on the surface, the relative normal velocity into it
    removed, Coulomb friction on the tangential part (by mu times the normal change, plus the adhesive pull's
    worth for a particle held), adhesion on a particle moving away within reach."""
    x, v = x.astype(np.float64), v.astype(np.float64)
    impulse = np.zeros_like(x)
    for i in range(len(x)):
        p = rot.T @ (x[i] - centre)
        phi, m = field(p)
        if phi >= reach + catch:
            continue
        if phi < -contact.TOLERANCE:
            p = p - phi * m
            x[i] = centre + rot @ p
        n = rot @ m
        u = linear + np.cross(angular, x[i] - centre)
        w = v[i] - u
        vn = w @ n
        inside = phi < -contact.TOLERANCE
        held = stick > 0 and (max(phi, 0.0) < reach or (vn > 0 and phi - h * vn < reach))
        grip = 0.0
        changed = (inside and vn < 0) or (held and vn > 0)
        if inside and vn < 0:
            grip = -vn
            w = w - vn * n
        elif held and vn > 0:
            pull = min(vn, stick / mass[i] * h)
            w = w - pull * n
            x[i] = x[i] - min(pull * h, max(phi, 0.0)) * n
        elif not held:
            continue
        if held:
            grip += stick / mass[i] * h
        t = w - (w @ n) * n
        if not changed and mu * grip == 0.0:
            continue  # leaving, unheld and without friction: the velocity stays as it was
        w = (w @ n) * n + t * max(0.0, 1.0 - mu * grip / np.linalg.norm(t))
        impulse[i] = mass[i] * (u + w - v[i])
        v[i] = u + w
    return x, v, impulse


@pytest.mark.parametrize('kind,field', [(SPHERE, sphere_distance), (BOX, box_distance)], ids=['sphere', 'box'])
@pytest.mark.parametrize('mu,stick', [(0.0, 0.0), (0.6, 0.0), (0.4, 2e-4)])
def test_one_pass_matches_the_reference(kind, field, mu, stick):
    rng = np.random.default_rng(3)
    n = 2000
    centre = np.array([0.01, -0.02, 0.03])
    rot = rotation_matrix([0.9, 0.2, -0.3, 0.1])
    x = (centre + rng.uniform(-0.08, 0.08, size=(n, 3))).astype(np.float32)
    v = rng.normal(0.0, 0.5, size=(n, 3)).astype(np.float32)
    mass = rng.uniform(5e-4, 2e-3, n).astype(np.float32)
    linear, angular = np.array([0.3, -0.1, 0.5]), np.array([2.0, -1.0, 4.0])
    dims = np.array([R, 0, 0]) if kind == SPHERE else HALVES
    reach, catch, h = (0.004, 0.006, 0.004) if stick else (0.0, 0.0, 0.004)
    x0 = x.copy()
    want_x, want_v, want_j = reference(x, v, mass, field, centre, rot, linear, angular, mu, stick, reach, catch, h)
    impulse, depth, every = np.zeros((n, 3)), np.zeros(n), np.arange(n)
    contact.touch(x, v, mass, every, n, kind, dims, contact.EMPTY_GRID, np.zeros(3), 1.0, centre, rot, linear,
                  angular, mu, stick, reach, catch, 1.0, h, impulse, depth)
    assert np.allclose(x, want_x, atol=1e-6) and np.allclose(v, want_v, atol=1e-5)
    assert np.allclose(impulse, want_j, atol=1e-8)
    assert (impulse != 0).any(axis=1).sum() > 20  # the case touches particles (a box: about 50 of 2000)
    total = np.zeros(8)
    contact.add_wrench(x, every, n, impulse, depth, centre, total)
    assert np.allclose(total[:3], want_j.sum(axis=0), atol=1e-9)
    assert np.allclose(total[3:6], np.cross(x.astype(np.float64) - centre, want_j).sum(axis=0), atol=1e-9)
    assert contact.depth_inside(x, every, n, kind, dims, contact.EMPTY_GRID, np.zeros(3), 1.0, centre, rot, 1.0) < 1e-6
    assert contact.depth_inside(x0, every, n, kind, dims, contact.EMPTY_GRID, np.zeros(3), 1.0, centre, rot, 1.0) == \
        pytest.approx(depth.max())  # before the pass: as deep as the pass found


def test_only_the_gathered_particles_are_touched():
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.2, 0.2, size=(500, 3)).astype(np.float32)
    v = np.zeros_like(x)
    v[:, 2] = -1.0
    near = np.zeros(500, np.int64)
    count = contact.gather(x, np.array([[0.0, 0.0, 0.0]]), np.zeros((1, 3)), np.array([R]), np.array([0.0]),
                           np.array([False]), near)
    want = np.nonzero(np.linalg.norm(x, axis=1) < R)[0]
    assert list(near[:count]) == list(want)
    far = np.setdiff1d(np.arange(500), want)
    before = v.copy()
    contact.touch(x, v, np.ones(500, np.float32), near, count, SPHERE, np.array([R, 0, 0]), contact.EMPTY_GRID,
                  np.zeros(3), 1.0, np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, 0.0, 1.0, 0.01,
                  np.zeros((500, 3)), np.zeros(500))
    assert (v[far] == before[far]).all() and (v[want] != before[want]).any()


def test_gather_finds_what_lies_under_a_plane_and_within_its_margin():
    x = np.array([[0, 0, -1.0], [5, 5, 0.004], [0, 0, 0.006]], np.float32)
    near = np.zeros(3, np.int64)
    up = np.array([[0.0, 0.0, 1.0]])
    assert contact.gather(x, np.zeros((1, 3)), up, np.array([np.inf]), np.array([0.005]), np.array([True]), near) == 2
    assert list(near[:2]) == [0, 1]


def test_advance_and_max_speed():
    x, v = np.zeros((3, 3), np.float32), np.array([[1, 0, 0], [0, 3, 4], [0, 0, -2]], np.float32)
    contact.advance(x, v, np.array([0, 2]), 2, 0.5)
    assert np.allclose(x, 0.5 * v * np.array([[1], [0], [1]]))
    assert contact.max_speed(v, np.arange(3), 3) == 5.0 and contact.max_speed(v, np.array([0, 2]), 2) == 2.0


def test_a_particle_leaving_a_collider_keeps_its_velocity_to_the_bit():
    """Put back on the surface while already moving out, with no pull to feel: its velocity is not rewritten
    (a rewrite would add an impulse of rounding to the wrench) and the pass does not count it as pushed."""
    rng = np.random.default_rng(5)
    n = 400
    x = rng.normal(size=(n, 3))
    x = (x / np.linalg.norm(x, axis=1)[:, None] * rng.uniform(0.5 * R, 0.99 * R, (n, 1))).astype(np.float32)
    v = (x / np.linalg.norm(x, axis=1)[:, None] * 0.7 + rng.normal(0.0, 0.2, (n, 3))).astype(np.float32)
    v -= np.minimum(0.0, np.sum(v * x, axis=1) / np.sum(x * x, axis=1))[:, None] * x  # every one moves out
    before, impulse, depth, every = v.copy(), np.zeros((n, 3)), np.zeros(n), np.arange(n)
    contact.touch(x, v, np.ones(n, np.float32), every, n, SPHERE, np.array([R, 0, 0]), contact.EMPTY_GRID,
                  np.zeros(3), 1.0, np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), 0.8, 0.0, 0.0, 0.0, 1.0, 0.01,
                  impulse, depth)
    assert (v == before).all() and (impulse == 0.0).all() and (depth > 0).all()
    assert np.allclose(np.linalg.norm(x, axis=1), R, atol=1e-6)  # yet all were put back on the surface
    total = np.zeros(8)
    contact.add_wrench(x, every, n, impulse, depth, np.zeros(3), total)
    assert total[7] == 0 and (total[:6] == 0.0).all()
