"""Rotation part of a 3x3 matrix, robust to degenerate input.

Mueller, Bender, Chentanez, Macklin (2016), "A Robust Method to Extract the
Rotational Part of Deformations": iterate on a unit quaternion q, rotating it
by the axis-angle that best aligns its rotation with the columns of A. The
result is a unit quaternion at every iteration, so R is always a proper
rotation (det R = +1) and finite, even for a zero, rank-1 (collinear), rank-2
(planar) or inverted A; warm-started by extrapolating the last two steps'
rotations (`extrapolate`), a few iterations are enough in a running
simulation. For a well-conditioned A with det A > 0 it converges to the
rotation of the polar decomposition A = R S.

The paper's axis-angle is the gradient of tr(R^T A) divided by its trace;
here it is divided by the Hessian, (tr P) I - sym P with P = A R^T, wherever
that is positive definite (everywhere near the answer unless A is collinear),
and the paper's step is the fallback. The paper's step converges linearly
(by a factor 1/3 an iteration for an isotropic stretch, slower for a flat or
long cluster: 8.75 iterations a cluster on average in the default step at a
tolerance of 1e-7), the Newton step quadratically (see test_rotation.py).
"""
import math

import numpy as np
from numba import njit

PD_MARGIN = 1e-6  # det H below this times (tr P)^3: H too close to singular for a Newton step
MAX_TURN = 1.0    # radians: the longest step an iteration takes (far from the answer)


@njit(cache=True, inline='always')
def quat_to_matrix(q, r):
    """Write the rotation of unit quaternion q = (w, x, y, z) into r (3 x 3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[0, 1] = 2.0 * (x * y - w * z)
    r[0, 2] = 2.0 * (x * z + w * y)
    r[1, 0] = 2.0 * (x * y + w * z)
    r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[1, 2] = 2.0 * (y * z - w * x)
    r[2, 0] = 2.0 * (x * z - w * y)
    r[2, 1] = 2.0 * (y * z + w * x)
    r[2, 2] = 1.0 - 2.0 * (x * x + y * y)


def rotation_matrix(q):
    """The 3 x 3 rotation of quaternion q = (w, x, y, z), normalised first (for poses given by users)."""
    q = np.asarray(q, dtype=np.float64)
    r = np.empty((3, 3))
    quat_to_matrix(q / np.linalg.norm(q), r)
    return r


@njit(cache=True, inline='always')
def _product(aw, ax, ay, az, bw, bx, by, bz):
    """The Hamilton product a b of two quaternions."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@njit(cache=True, inline='always')
def _turn(q, dw, dx, dy, dz):
    """q <- d q, renormalised (in place)."""
    nw, nx, ny, nz = _product(dw, dx, dy, dz, q[0], q[1], q[2], q[3])
    norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    q[0], q[1], q[2], q[3] = nw / norm, nx / norm, ny / norm, nz / norm


@njit(cache=True, inline='always')
def extrapolate(q, last):
    """q <- (q last^-1) q, and last <- the old q: repeat the last step's change
    of a unit quaternion (q, the latest; last, the one before).

    Shape matching warm-starts each cluster's rotation this way, so that the
    start is off only by how the change varies from step to step. Starting from
    the last rotation instead lags a steadily turning cluster by a step's turn,
    which the few iterations never quite remove: it acts as a drag (a bar
    spinning once a second against its rest shape kept 17% of its angular
    momentum after 1 s with 3 iterations, 97% with 8; with this start 99.6%
    and 100.0%). Extrapolating from the rotation, not from the angular
    velocity, is also right for a lagged reference, which turns with the body."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    dw, dx, dy, dz = _product(w, x, y, z, last[0], -last[1], -last[2], -last[3])  # q last^-1 (conjugate)
    last[0], last[1], last[2], last[3] = w, x, y, z
    _turn(q, dw, dx, dy, dz)


@njit(cache=True, inline='always')
def sym_cofactors(a, b, c, xy, xz, yz):
    """The cofactors 00, 01, 02, 11, 12, 22 and the determinant of the symmetric matrix with diagonal a, b, c
    and off-diagonal entries xy, xz, yz (its inverse is cofactor / det)."""
    c00 = b * c - yz * yz
    c01 = xz * yz - xy * c
    c02 = xy * yz - xz * b
    det = a * c00 + xy * c01 + xz * c02
    return c00, c01, c02, a * c - xz * xz, xy * xz - a * yz, a * b - xy * xy, det


@njit(cache=True, inline='always')
def _newton_step(a, r, trace, gx, gy, gz):
    """The axis-angle H^-1 g for the gradient g of tr(R^T A) at R, H = (tr P) I - sym P, P = A R^T; the
    paper's g / |tr P| where H is not safely positive definite (A collinear, or far from the answer). Steps
    longer than MAX_TURN radians are shortened to it."""
    p00 = a[0, 0] * r[0, 0] + a[0, 1] * r[0, 1] + a[0, 2] * r[0, 2]
    p11 = a[1, 0] * r[1, 0] + a[1, 1] * r[1, 1] + a[1, 2] * r[1, 2]
    p22 = a[2, 0] * r[2, 0] + a[2, 1] * r[2, 1] + a[2, 2] * r[2, 2]
    p01 = 0.5 * (a[0, 0] * r[1, 0] + a[0, 1] * r[1, 1] + a[0, 2] * r[1, 2]
                 + a[1, 0] * r[0, 0] + a[1, 1] * r[0, 1] + a[1, 2] * r[0, 2])
    p02 = 0.5 * (a[0, 0] * r[2, 0] + a[0, 1] * r[2, 1] + a[0, 2] * r[2, 2]
                 + a[2, 0] * r[0, 0] + a[2, 1] * r[0, 1] + a[2, 2] * r[0, 2])
    p12 = 0.5 * (a[1, 0] * r[2, 0] + a[1, 1] * r[2, 1] + a[1, 2] * r[2, 2]
                 + a[2, 0] * r[1, 0] + a[2, 1] * r[1, 1] + a[2, 2] * r[1, 2])
    h00 = trace - p00
    c00, c01, c02, c11, c12, c22, det = sym_cofactors(h00, trace - p11, trace - p22, -p01, -p02, -p12)
    if h00 > 0.0 and c22 > 0.0 and det > PD_MARGIN * trace * trace * trace:  # Sylvester, with a margin
        ox = (c00 * gx + c01 * gy + c02 * gz) / det
        oy = (c01 * gx + c11 * gy + c12 * gz) / det
        oz = (c02 * gx + c12 * gy + c22 * gz) / det
    else:
        inv = 1.0 / (abs(trace) + 1.0e-9)
        ox, oy, oz = gx * inv, gy * inv, gz * inv
    angle = math.sqrt(ox * ox + oy * oy + oz * oz)
    if angle > MAX_TURN:
        ox, oy, oz = ox * MAX_TURN / angle, oy * MAX_TURN / angle, oz * MAX_TURN / angle
    return ox, oy, oz


@njit(cache=True)
def extract_rotation(a, q, r, max_iter, tol):
    """Improve unit quaternion q (in place) toward the rotation of a; write R into r.

    a: 3 x 3 matrix; q: length-4 float64 (w, x, y, z), the warm start;
    r: 3 x 3 output. Returns the number of iterations used."""
    it = 0
    for it in range(max_iter):
        quat_to_matrix(q, r)
        # omega = sum_k r_k x a_k / (|sum_k r_k . a_k| + eps), r_k and a_k columns
        ox = 0.0
        oy = 0.0
        oz = 0.0
        dot = 0.0
        for k in range(3):
            rx, ry, rz = r[0, k], r[1, k], r[2, k]
            ax, ay, az = a[0, k], a[1, k], a[2, k]
            ox += ry * az - rz * ay
            oy += rz * ax - rx * az
            oz += rx * ay - ry * ax
            dot += rx * ax + ry * ay + rz * az
        ox, oy, oz = _newton_step(a, r, dot, ox, oy, oz)
        angle = math.sqrt(ox * ox + oy * oy + oz * oz)
        if angle < tol:
            return it
        s = math.sin(0.5 * angle) / angle
        _turn(q, math.cos(0.5 * angle), ox * s, oy * s, oz * s)
    quat_to_matrix(q, r)
    return it + 1
