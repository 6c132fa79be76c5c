"""Poses over a step: slerp, the velocities a pose change implies, twists and timed pose lists."""
import math

import numpy as np
import pytest

from solver.colliders import motion
from solver.rotation import rotation_matrix


def about_z(angle):
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def test_slerp_turns_at_a_constant_rate_the_short_way():
    q0, q1 = about_z(0.2), about_z(1.4)
    for s in (0.0, 0.25, 0.5, 1.0):
        assert np.allclose(motion.slerp(q0, q1, s), about_z(0.2 + 1.2 * s))
    assert np.allclose(rotation_matrix(motion.slerp(about_z(0.0), -about_z(0.6), 0.5)),
                       rotation_matrix(about_z(0.3)))  # -q is the same rotation: not the long way round


def test_the_velocities_of_a_pose_change_and_a_twist_undo_each_other():
    rng = np.random.default_rng(2)
    for _ in range(20):
        p0, p1 = rng.normal(size=3), rng.normal(size=3)
        q0, q1 = motion.unit_quaternion(rng.normal(size=4)), motion.unit_quaternion(rng.normal(size=4))
        linear, angular = motion.velocities(p0, q0, p1, q1, 0.02)
        assert np.linalg.norm(angular) * 0.02 <= math.pi + 1e-9
        p, q = motion.advanced(p0, q0, linear, angular, 0.02)
        assert np.allclose(p, p1) and np.allclose(rotation_matrix(q), rotation_matrix(q1))


def test_a_small_turn_gives_its_angular_velocity():
    linear, angular = motion.velocities(np.zeros(3), about_z(0.0), np.zeros(3), about_z(1e-4), 0.01)
    assert np.allclose(angular, [0.0, 0.0, 1e-2]) and np.allclose(linear, 0.0)


def test_a_path_is_held_before_and_after_and_interpolated_between():
    times = np.array([0.0, 1.0, 3.0])
    positions = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 2.0, 0]])
    turns = np.array([about_z(0.0), about_z(0.0), about_z(1.0)])
    p, q = motion.on_path(times, positions, turns, 2.0)
    assert np.allclose(p, [1.0, 1.0, 0.0]) and np.allclose(q, about_z(0.5))
    assert np.allclose(motion.on_path(times, positions, turns, -1.0)[0], 0.0)
    assert np.allclose(motion.on_path(times, positions, turns, 9.0)[0], [1.0, 2.0, 0.0])


@pytest.mark.parametrize('bad', [[0, 0, 0, 0], [1, float('nan'), 0, 0], [1, 0, 0]])
def test_a_quaternion_that_is_no_rotation_is_refused(bad):
    with pytest.raises(ValueError, match='not a rotation'):
        motion.unit_quaternion(bad)
