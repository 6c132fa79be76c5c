"""The keyframe schedule: add, replace, remove, clear; bad keyframes refused, the schedule kept."""
import math

import pytest

from solver.keyframes.keyframe import Keyframe, KeyframeError
from solver.keyframes.schedule import Schedule

STAR, TORUS = 'config/meshes/star.stl', 'config/meshes/torus.stl'


def schedule():
    return Schedule(count=500, spacing=0.01, dt=0.002)


def test_add_replace_remove_clear_keep_time_order():
    s = schedule()
    s.add(Keyframe('b', TORUS, step=200), now=0.0)
    s.add(Keyframe('a', STAR, step=100), now=0.0)
    assert [e.keyframe.id for e in s.ordered()] == ['a', 'b']
    s.add(Keyframe('a', STAR, step=300), now=0.0)  # same id: replaced, now after b
    assert [e.keyframe.id for e in s.ordered()] == ['b', 'a'] and len(s) == 2
    s.remove('b')
    assert [e.keyframe.id for e in s.ordered()] == ['a']
    with pytest.raises(KeyframeError, match="no keyframe 'b'; scheduled: a"):
        s.remove('b')
    s.clear()
    assert len(s) == 0


def test_sampling_is_cached_by_file_and_parameters():
    s = schedule()
    s.add(Keyframe('a', STAR, step=100), now=0.0)
    s.add(Keyframe('b', STAR, step=200), now=0.0)  # same mesh and scale: no new sampling
    assert s.cache.hits == 1
    s.add(Keyframe('c', STAR, step=300, scale=1.2), now=0.0)
    assert s.cache.hits == 1


def test_step_and_time_are_both_accepted():
    s = schedule()
    s.add(Keyframe('by-step', STAR, step=100), now=0.0)
    s.add(Keyframe('by-time', STAR, time=0.1), now=0.0)
    assert [e.keyframe.target_time(0.002) for e in s.ordered()] == [0.1, pytest.approx(0.2)]


@pytest.mark.parametrize('kf, words', [
    (Keyframe('past', STAR, step=10), 'not after the current time'),
    (Keyframe('now', STAR, time=0.1), 'not after the current time'),
    (Keyframe('both', STAR, step=300, time=1.0), 'exactly one of step or time'),
    (Keyframe('none', STAR), 'exactly one of step or time'),
    (Keyframe('nan', STAR, step=300, position=(0.0, math.nan, 0.0)), 'finite'),
    (Keyframe('inf', STAR, step=300, orientation=(math.inf, 0, 0, 0)), 'finite'),
    (Keyframe('zeroq', STAR, step=300, orientation=(0, 0, 0, 0)), 'non-zero quaternion'),
    (Keyframe('zero', STAR, step=300, scale=0.0), 'scale must be positive'),
    (Keyframe('missing', 'config/meshes/nope.stl', step=300), 'does not exist'),
    (Keyframe('format', 'README.md', step=300), 'unsupported format'),
    (Keyframe('method', STAR, step=300, method='teleport'), 'not one of direct, blend, reference'),
])
def test_bad_keyframes_are_refused_and_the_schedule_is_unchanged(kf, words):
    s = schedule()
    s.add(Keyframe('keep', STAR, step=400), now=0.0)
    with pytest.raises(KeyframeError) as err:
        s.add(kf, now=0.1)
    assert words in str(err.value) and repr(kf.id) in str(err.value)
    assert [e.keyframe.id for e in s.ordered()] == ['keep']


def test_pose_places_the_centroid_and_turns_the_shape():
    import numpy as np
    s = schedule()
    s.add(Keyframe('turned', STAR, step=100, position=(1.0, 2.0, 3.0), orientation=(0.0, 0.0, 0.0, 1.0)), now=0.0)
    entry = s.ordered()[0]
    world = s.world_particles(entry, centre=np.zeros(3))
    assert np.allclose(world.mean(axis=0), [1, 2, 3], atol=1e-9)
    local = entry.points
    assert np.allclose(world - [1, 2, 3], local * [-1, -1, 1], atol=1e-9)  # 180 degrees about z
