"""Rigid poses over a step: where a collider is at any moment of it and how fast each of its points moves.

A step takes a collider from its pose at the step's start to the one it
should have at the step's end (a timed pose list, a commanded pose, or the
last pose moved on by a commanded twist). In between it moves at a constant
linear velocity of its origin and a constant angular velocity, which is what
linear interpolation of the position and slerp of the rotation are: so the
velocity a particle in contact feels is the one that the pose change implies."""
import math

import numpy as np


def unit_quaternion(q, what='orientation'):
    """q = (w, x, y, z) as a unit float64 array; ValueError for a zero or non-finite one."""
    q = np.asarray(q, dtype=np.float64)
    norm = float(np.linalg.norm(q)) if q.shape == (4,) else math.nan
    if not math.isfinite(norm) or norm < 1e-9:
        raise ValueError(f'{what} {tuple(np.ravel(q))} is not a rotation: give a non-zero, finite quaternion '
                         '[w, x, y, z]')
    return q / norm


def multiply(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def conjugate(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def rotation_vector(q):
    """The axis times angle (rad) of unit quaternion q, the short way round."""
    q = q if q[0] >= 0.0 else -q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-15:
        return 2.0 * q[1:]  # small angle: sin(a/2) ~ a/2
    return q[1:] / s * 2.0 * math.atan2(s, q[0])


def from_rotation_vector(r):
    angle = float(np.linalg.norm(r))
    if angle < 1e-15:
        return unit_quaternion(np.array([1.0, *(0.5 * r)]))
    return np.array([math.cos(0.5 * angle), *(math.sin(0.5 * angle) / angle * r)])


def slerp(q0, q1, s):
    """Rotation a share s of the way from q0 to q1 (the short way), as a unit quaternion."""
    turn = rotation_vector(multiply(q1, conjugate(q0)))
    return multiply(from_rotation_vector(s * turn), q0)


def velocities(p0, q0, p1, q1, dt):
    """(linear velocity of the origin, angular velocity), m/s and rad/s, that take pose 0 to pose 1 in dt."""
    return (p1 - p0) / dt, rotation_vector(multiply(q1, conjugate(q0))) / dt


def advanced(p, q, linear, angular, dt):
    """The pose a twist (world-frame linear and angular velocity) reaches from (p, q) in dt."""
    return p + dt * np.asarray(linear), multiply(from_rotation_vector(dt * np.asarray(angular)), q)


def on_path(times, positions, orientations, t):
    """The pose of a timed pose list at time t: held before the first and after the last, else position
    linearly and rotation by slerp between the two around t."""
    if t <= times[0]:
        return positions[0].copy(), orientations[0].copy()
    if t >= times[-1]:
        return positions[-1].copy(), orientations[-1].copy()
    k = int(np.searchsorted(times, t, side='right')) - 1
    s = (t - times[k]) / (times[k + 1] - times[k])
    return positions[k] + s * (positions[k + 1] - positions[k]), slerp(orientations[k], orientations[k + 1], s)
