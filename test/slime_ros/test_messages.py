"""Frame <-> PointCloud2 and Marker -> keyframe request, as pure functions."""
import math
import os

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from slime_ros import messages
from solver.frame import Frame
from solver.keyframes.keyframe import KeyframeError

ROOTS = [os.path.abspath('config/meshes')]
STAR = os.path.abspath('config/meshes/star.stl')


def frame(n=1000, nan=False):
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(n, 3)).astype(np.float32)
    if nan:
        pos[7, 1] = np.nan
    fields = {'speed': rng.random(n).astype(np.float32), 'body': np.arange(n, dtype=np.int32) % 3,
              'density': rng.random(n).astype(np.float32)}
    return Frame(12, 0.024, pos, np.zeros_like(pos), fields)


def test_cloud_round_trip_keeps_every_value_and_the_stamp():
    f = frame()
    msg = messages.frame_to_cloud(f, 'world')
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 1000, 24, 24000)
    assert msg.is_dense and not msg.is_bigendian and msg.header.frame_id == 'world'
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 24_000_000)
    back = messages.cloud_to_array(msg)
    assert np.array_equal(np.stack([back['x'], back['y'], back['z']], 1), f.positions)
    assert np.array_equal(back['speed'], f.fields['speed']) and np.array_equal(back['body'], f.fields['body'])


def test_is_dense_only_when_every_value_is_finite_and_density_is_nan_without_sph():
    assert not messages.frame_to_cloud(frame(nan=True), 'w').is_dense
    f = frame()
    del f.fields['density']
    msg = messages.frame_to_cloud(f, 'w')
    assert np.isnan(messages.cloud_to_array(msg)['density']).all() and not msg.is_dense


def test_stamps_are_exact_nanoseconds():
    t = messages.stamp(1234.567)
    assert (t.sec, t.nanosec) == (1234, 567_000_000) and messages.seconds(t) == pytest.approx(1234.567)


def marker(**kw):
    m = Marker(ns='n', id=3, type=Marker.MESH_RESOURCE, action=Marker.ADD, mesh_resource=STAR, text='step:240')
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 0.5
    for key, value in kw.items():
        setattr(m, key, value)
    return m


def test_marker_becomes_a_keyframe_with_pose_scale_and_step_or_stamp():
    action, kf = messages.marker_to_request(marker(), ROOTS, 0.002, 10**9)
    assert action == 'add' and kf.id == 'n/3' and kf.step == 240 and kf.time is None and kf.scale == 0.5
    stamped = marker(text='')
    stamped.header.stamp = messages.stamp(0.75)
    _, kf = messages.marker_to_request(stamped, ROOTS, 0.002, 10**9)
    assert kf.step is None and kf.time == pytest.approx(0.75)
    _, kf = messages.marker_to_request(marker(mesh_resource='file://' + STAR), ROOTS, 0.002, 10**9)
    assert kf.mesh == os.path.realpath(STAR)
    assert messages.marker_to_request(marker(action=Marker.DELETE), ROOTS, 0.002, 1) == ('delete', 'n/3')
    assert messages.marker_to_request(marker(action=Marker.DELETEALL), ROOTS, 0.002, 1) == ('clear', None)


@pytest.mark.parametrize('kw, words', [
    ({'mesh_resource': 'https://example.com/a.stl'}, 'nothing is ever fetched'),
    ({'mesh_resource': 'package://slime_ros/a.stl'}, 'only local paths'),
    ({'mesh_resource': '/etc/hostname'}, 'outside the allowed roots'),
    ({'mesh_resource': os.path.abspath('config/meshes/../scenes/default.yaml')}, 'outside the allowed roots'),
    ({'type': Marker.CUBE}, 'not MESH_RESOURCE'),
    ({'text': 'tomorrow'}, "is not 'step:N'"),
    ({'action': 7}, 'unknown marker action'),
])
def test_bad_markers_are_refused_with_the_reason(kw, words):
    with pytest.raises(KeyframeError, match=words):
        messages.marker_to_request(marker(**kw), ROOTS, 0.002, 10**9)


def test_non_uniform_nan_scale_and_oversized_files_are_refused():
    m = marker()
    m.scale.y = 0.7
    with pytest.raises(KeyframeError, match='uniform'):
        messages.marker_to_request(m, ROOTS, 0.002, 10**9)
    m = marker()
    m.scale.x = m.scale.y = m.scale.z = math.nan
    with pytest.raises(KeyframeError, match='finite'):
        messages.marker_to_request(m, ROOTS, 0.002, 10**9)
    with pytest.raises(KeyframeError, match='max_mesh_bytes'):
        messages.marker_to_request(marker(), ROOTS, 0.002, 100)

