"""Contact between the particles and one rigid collider, and what it gives back.

One pass puts every particle found inside the collider back on its surface
and takes the velocity relative to the collider's surface: the part into the
surface is removed, the tangential part is cut by Coulomb friction (by at most
mu times the normal change, never past zero), and a particle within `reach`
that moves away is held back by adhesion (at most `stick / mass` m/s^2, over the move of h it
follows: its position too, or it would drift out of reach a substep at a time). Adhesion loads a contact as
a push does, so friction grips a stuck particle along the surface by up to mu times that pull as well (a
sticky finger holds slime by its side, with no squeeze). Each
particle's momentum change is written beside it (`impulse`), so the pass is
parallel and the collider's share is summed afterwards, exactly: the force on
the collider is minus these impulses over the step."""
import math

import numpy as np
from numba import njit, prange

from .shapes import distance

PROJECTIONS = 4     # a mesh's interpolated field is not exactly a distance: project again while still inside
TOLERANCE = 1e-7    # m: inside by less than this counts as on the surface


@njit(cache=True, parallel=True)
def touch(x, v, mass, near, count, kind, dims, grid, origin, inv_cell, centre, rot, linear, angular, friction, stick,
          reach, catch, radius, h, impulse, depth):
    """One contact pass of a collider at pose (centre, rot: local -> world), moving at `linear` (its origin) and
    `angular` (rad/s, world), after a move of h. A sticky one (stick > 0) holds a particle that was within reach
    before the move (it has since moved off by at most `catch`). Writes each particle's momentum change to
    impulse (N x 3) and how deep it was inside to depth (N), for the particles near[:count] (gather)."""
    r0, r1, r2 = rot[:, 0], rot[:, 1], rot[:, 2]
    far = (radius + reach + catch) * (radius + reach + catch)
    for j in prange(count):
        i = near[j]
        impulse[i, 0] = impulse[i, 1] = impulse[i, 2] = 0.0
        depth[i] = 0.0
        d0, d1, d2 = x[i, 0] - centre[0], x[i, 1] - centre[1], x[i, 2] - centre[2]
        if d0 * d0 + d1 * d1 + d2 * d2 > far:
            continue
        p0 = r0[0] * d0 + r0[1] * d1 + r0[2] * d2
        p1 = r1[0] * d0 + r1[1] * d1 + r1[2] * d2
        p2 = r2[0] * d0 + r2[1] * d1 + r2[2] * d2
        phi, m0, m1, m2 = distance(kind, dims, grid, origin, inv_cell, p0, p1, p2)
        if phi >= reach + catch:
            continue
        inside = phi < -TOLERANCE
        if inside:
            depth[i] = -phi
            for _ in range(PROJECTIONS):
                p0 -= phi * m0
                p1 -= phi * m1
                p2 -= phi * m2
                phi, m0, m1, m2 = distance(kind, dims, grid, origin, inv_cell, p0, p1, p2)
                if phi >= -TOLERANCE:
                    break
            d0 = r0[0] * p0 + r1[0] * p1 + r2[0] * p2
            d1 = r0[1] * p0 + r1[1] * p1 + r2[1] * p2
            d2 = r0[2] * p0 + r1[2] * p1 + r2[2] * p2
            x[i, 0] = centre[0] + d0
            x[i, 1] = centre[1] + d1
            x[i, 2] = centre[2] + d2
        n0 = r0[0] * m0 + r1[0] * m1 + r2[0] * m2
        n1 = r0[1] * m0 + r1[1] * m1 + r2[1] * m2
        n2 = r0[2] * m0 + r1[2] * m1 + r2[2] * m2
        u0 = linear[0] + angular[1] * d2 - angular[2] * d1
        u1 = linear[1] + angular[2] * d0 - angular[0] * d2
        u2 = linear[2] + angular[0] * d1 - angular[1] * d0
        w0, w1, w2 = v[i, 0] - u0, v[i, 1] - u1, v[i, 2] - u2
        vn = w0 * n0 + w1 * n1 + w2 * n2
        held = stick > 0.0 and (phi < reach or (vn > 0.0 and phi - h * vn < reach))
        grip = 0.0  # the normal velocity change that friction may take from the tangential one
        pushed = inside and vn < 0.0
        if pushed:
            grip = -vn
            w0, w1, w2 = w0 - vn * n0, w1 - vn * n1, w2 - vn * n2
        elif held and vn > 0.0:
            pushed = True
            pull = min(vn, stick / mass[i] * h)
            w0, w1, w2 = w0 - pull * n0, w1 - pull * n1, w2 - pull * n2
            back = min(pull * h, max(phi, 0.0))  # as if held over the move just taken, never into the surface
            x[i, 0] -= back * n0
            x[i, 1] -= back * n1
            x[i, 2] -= back * n2
        elif not held:
            continue
        if held:  # adhesion loads the contact as a push would: it grips along the surface too
            grip += stick / mass[i] * h
        wn = w0 * n0 + w1 * n1 + w2 * n2
        t0, t1, t2 = w0 - wn * n0, w1 - wn * n1, w2 - wn * n2
        vt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        scale = 0.0
        if vt > friction * grip:
            scale = 1.0 - friction * grip / vt
        if not pushed and (scale == 1.0 or vt == 0.0):
            continue  # the velocity is as it was: no impulse made of rounding, and not counted as pushed
        w0, w1, w2 = wn * n0 + scale * t0, wn * n1 + scale * t1, wn * n2 + scale * t2
        m = mass[i]
        impulse[i, 0] = m * (u0 + w0 - v[i, 0])
        impulse[i, 1] = m * (u1 + w1 - v[i, 1])
        impulse[i, 2] = m * (u2 + w2 - v[i, 2])
        v[i, 0] = u0 + w0
        v[i, 1] = u1 + w1
        v[i, 2] = u2 + w2


@njit(cache=True)
def add_wrench(x, near, count, impulse, depth, centre, total):
    """total[0:3] += the impulses, total[3:6] += their moment about centre, total[6] = max(total[6], depth),
    total[7] = max(total[7], the particles this pass pushed)."""
    pushed = 0
    for j in range(count):
        i = near[j]
        j0, j1, j2 = impulse[i, 0], impulse[i, 1], impulse[i, 2]
        if depth[i] > total[6]:
            total[6] = depth[i]
        if j0 == 0.0 and j1 == 0.0 and j2 == 0.0:
            continue
        a0, a1, a2 = x[i, 0] - centre[0], x[i, 1] - centre[1], x[i, 2] - centre[2]
        total[0] += j0
        total[1] += j1
        total[2] += j2
        total[3] += a1 * j2 - a2 * j1
        total[4] += a2 * j0 - a0 * j2
        total[5] += a0 * j1 - a1 * j0
        pushed += 1
    total[7] = max(total[7], pushed)


@njit(cache=True)
def depth_inside(x, near, count, kind, dims, grid, origin, inv_cell, centre, rot, radius):
    """How far the deepest of the particles near[:count] is inside the collider (0: none is)."""
    top = 0.0
    for j in range(count):
        i = near[j]
        d0, d1, d2 = x[i, 0] - centre[0], x[i, 1] - centre[1], x[i, 2] - centre[2]
        if d0 * d0 + d1 * d1 + d2 * d2 > radius * radius:
            continue
        p0 = rot[0, 0] * d0 + rot[1, 0] * d1 + rot[2, 0] * d2
        p1 = rot[0, 1] * d0 + rot[1, 1] * d1 + rot[2, 1] * d2
        p2 = rot[0, 2] * d0 + rot[1, 2] * d1 + rot[2, 2] * d2
        top = max(top, -distance(kind, dims, grid, origin, inv_cell, p0, p1, p2)[0])
    return top


@njit(cache=True)
def gather(x, centres, normals, radii, margins, planes, near):
    """near[:count] = the particles within margins[k] of collider k's bounding sphere (centre, radius), or of its
    plane (a point and a unit normal) for planes[k]: the only ones a substep's contact can reach. Returns count."""
    count = 0
    for i in range(x.shape[0]):
        for k in range(centres.shape[0]):
            d0, d1, d2 = x[i, 0] - centres[k, 0], x[i, 1] - centres[k, 1], x[i, 2] - centres[k, 2]
            if planes[k]:
                hit = d0 * normals[k, 0] + d1 * normals[k, 1] + d2 * normals[k, 2] < margins[k]
            else:
                reach = radii[k] + margins[k]
                hit = d0 * d0 + d1 * d1 + d2 * d2 < reach * reach
            if hit:
                near[count] = i
                count += 1
                break
    return count


@njit(cache=True, parallel=True)
def advance(x, v, near, count, dt):
    """x += dt v for the particles near[:count]: a substep's move taken (or, dt < 0, taken back) in pieces."""
    for j in prange(count):
        i = near[j]
        for k in range(3):
            x[i, k] += dt * v[i, k]


@njit(cache=True)
def max_speed(v, near, count):
    top = 0.0
    for j in range(count):
        i = near[j]
        top = max(top, v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    return math.sqrt(top)


EMPTY_GRID = np.zeros((1, 1, 1), dtype=np.float32)  # what the analytic shapes pass for a mesh's field
