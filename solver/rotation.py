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
"""
import math

import numpy as np
from numba import njit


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
        inv = 1.0 / (abs(dot) + 1.0e-9)
        ox *= inv
        oy *= inv
        oz *= inv
        angle = math.sqrt(ox * ox + oy * oy + oz * oz)
        if angle < tol:
            return it
        s = math.sin(0.5 * angle) / angle
        _turn(q, math.cos(0.5 * angle), ox * s, oy * s, oz * s)
    quat_to_matrix(q, r)
    return it + 1
