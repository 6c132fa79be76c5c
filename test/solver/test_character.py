"""The motion measures of solver/character.py against cases worked by hand."""
import numpy as np
import pytest

from solver import character


def test_internal_speed_ignores_rigid_motion_and_measures_the_rest(rng):
    n = 2000
    m = rng.uniform(0.5, 2.0, size=n)
    x = rng.normal(size=(n, 3)) * [0.2, 0.1, 0.05]
    c = (m[:, None] * x).sum(0) / m.sum()
    rigid = np.array([1.0, -2.0, 0.5]) + np.cross([3.0, -1.0, 2.0], x - c)
    assert character.internal_speed(m, x, rigid) < 1e-9
    # a breathing mode (v = k r) is all internal: its rms speed is k times the rms radius
    breathing = 0.7 * (x - c)
    want = 0.7 * np.sqrt((m * ((x - c) ** 2).sum(1)).sum() / m.sum())
    assert character.internal_speed(m, x, rigid + breathing) == pytest.approx(want, rel=1e-9)


def test_motion_kept_is_the_overlap_of_two_histories():
    free = np.array([0.0, 1.0, 2.0, 1.0])
    assert character.motion_kept(free, free) == 1.0
    assert character.motion_kept(np.zeros(4), free) == 0.0
    assert character.motion_kept(free / 2, free) == pytest.approx(0.5)
    assert character.motion_kept([1.0, 0.0, 0.0, 0.0], free) == pytest.approx(0.0 / 5.0)
    assert character.motion_kept([0.0, 2.0, 2.0, 1.0], free) == pytest.approx(4.0 / 5.0)  # stirred more: lower
    assert character.motion_kept(np.zeros(3), np.zeros(3)) == 1.0


def test_impact_squash_and_spring_back():
    dt = 0.05  # the 0.15 s window is 3 steps after contact
    heights = [0.3, 0.3, 0.3, 0.2, 0.1, 0.15, 0.3]
    lowest = [0.2, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]  # touches at index 2
    squash, spring = character.impact(heights, lowest, spacing=0.01, dt=dt)
    assert squash == pytest.approx(1 - 0.1 / 0.3) and spring == pytest.approx((0.15 - 0.1) / (0.3 - 0.1))
    assert character.impact([0.3] * 4, [0.0] * 4, 0.01, dt) == (0.0, 0.0)  # on the floor from the start


def test_jiggle_compares_the_window_after_the_keyframe():
    dt = 0.1  # 0.3 s: 3 steps
    speed = np.array([5.0, 5.0, 1.0, 1.0, 1.0, 9.0])
    free = np.array([1.0, 1.0, 2.0, 2.0, 2.0, 9.0])
    assert character.jiggle(speed, free, 1, dt) == pytest.approx(0.5)
