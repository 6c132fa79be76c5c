"""Frame <-> PointCloud2 and Marker -> keyframe request, as pure functions."""
import math
import os
from dataclasses import replace

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from slime_ros.topics import messages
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
              'density': rng.random(n).astype(np.float32), 'material': (np.arange(n) % 7 == 0).astype(np.uint32)}
    return Frame(12, 0.024, pos, np.zeros_like(pos), fields)


def test_cloud_round_trip_keeps_every_value_and_the_stamp():
    f = frame()
    msg = messages.frame_to_cloud(f, 'world')
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 1000, 28, 28000)
    assert msg.is_dense and not msg.is_bigendian and msg.header.frame_id == 'world'
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 24_000_000)
    back = messages.cloud_to_array(msg)
    assert np.array_equal(np.stack([back['x'], back['y'], back['z']], 1), f.positions)
    assert np.array_equal(back['speed'], f.fields['speed']) and np.array_equal(back['body'], f.fields['body'])
    assert np.array_equal(back['material'], f.fields['material'])


def test_is_dense_only_when_every_value_is_finite_and_a_scene_without_sph_has_no_density_field():
    assert not messages.frame_to_cloud(frame(nan=True), 'w').is_dense
    f = frame()
    del f.fields['density']
    msg = messages.frame_to_cloud(f, 'w')
    names = ['x', 'y', 'z', 'speed', 'body', 'material']
    assert [m.name for m in msg.fields] == names and msg.point_step == 24 and msg.is_dense
    back = messages.cloud_to_array(msg)
    assert back.dtype.names == tuple(names) and np.array_equal(back['body'], f.fields['body'])


def test_keyframe_particles_carry_position_and_body_only():
    targets = np.random.default_rng(1).normal(size=(50, 3))
    msg = messages.positions_to_cloud(targets, np.arange(50) % 2, 'world', 0.5)
    assert [m.name for m in msg.fields] == ['x', 'y', 'z', 'body'] and msg.is_dense
    back = messages.cloud_to_array(msg)
    assert np.allclose(np.stack([back['x'], back['y'], back['z']], 1), targets, atol=1e-6)
    assert list(back['body'][:4]) == [0, 1, 0, 1]


def test_a_cloud_of_other_fields_is_refused_by_name():
    msg = messages.positions_to_cloud(np.zeros((3, 3)), np.zeros(3), 'w', 0.0)
    msg.fields[3].name = 'intensity'
    with pytest.raises(ValueError, match='intensity'):
        messages.cloud_to_array(msg)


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
    assert messages.marker_to_request(marker(action=Marker.DELETEALL), ROOTS, 0.002, 1) == ('clear', 'n')
    assert messages.marker_to_request(marker(action=Marker.DELETEALL, ns=''), ROOTS, 0.002, 1) == ('clear', None)


def test_a_marker_names_the_body_it_steers_by_index_or_through_the_nodes_names():
    _, kf = messages.marker_to_request(marker(text='step:240 body:2'), ROOTS, 0.002, 10**9)
    assert kf.step == 240 and kf.body == 2
    names = {'balls/1': 3}
    _, kf = messages.marker_to_request(marker(text='body:balls/1'), ROOTS, 0.002, 10**9, names.__getitem__)
    assert kf.step is None and kf.body == 3
    assert messages.marker_to_request(marker(), ROOTS, 0.002, 10**9)[1].body is None  # every particle
    _, kf = messages.marker_to_request(marker(text=' step: 240  body : 1 '), ROOTS, 0.002, 10**9)
    assert (kf.step, kf.body) == (240, 1)  # spaces around the colons, as before bodies were named


@pytest.mark.parametrize('kw, words', [
    ({'mesh_resource': 'https://example.com/a.stl'}, 'nothing is ever fetched'),
    ({'mesh_resource': 'package://slime_ros/a.stl'}, 'only local paths'),
    ({'mesh_resource': '/etc/hostname'}, 'outside the allowed roots'),
    ({'mesh_resource': os.path.abspath('config/meshes/../scenes/default.yaml')}, 'outside the allowed roots'),
    ({'type': Marker.CUBE}, 'not MESH_RESOURCE'),
    ({'text': 'tomorrow'}, "is not 'step:N'"),
    ({'text': 'step:240 step:241'}, "is not 'step:N' and/or 'body:B'"),
    ({'text': 'body:'}, "is not 'step:N' and/or 'body:B'"),
    ({'text': 'body:left'}, "body 'left' is not an index"),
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



def test_the_target_marker_names_the_file_and_puts_it_where_the_keyframe_particles_are(tmp_path):
    import shutil

    from simhelpers import scene

    from solver.keyframes.keyframe import Keyframe
    from solver.simulation import Simulation
    odd = tmp_path / 'a star é #1.stl'  # a name a URI must escape
    shutil.copy(STAR, odd)
    sim = Simulation(scene([{'shape': 'sphere', 'center': [0, 0, 0.06], 'radius': 0.03}],
                           {'gravity': {}, 'shape_matching': {}}, control={'method': 'reference'}))
    sim.add_keyframe(Keyframe('star', str(odd), step=20, position=(0.1, 0.0, 0.05), orientation=(2.0, 0.0, 0.0, 2.0),
                              fit_volume=True))
    (started,) = [e for e in sim.step().events if e.kind == 'keyframe_started']
    m = messages.target_marker(started, 'world', 0.002)
    assert (m.ns, m.id, m.type, m.action, m.text) == ('keyframe_target', 0, Marker.MESH_RESOURCE, Marker.ADD, 'star')
    assert m.mesh_resource.startswith('file:///') and ' ' not in m.mesh_resource
    assert messages.mesh_path(m.mesh_resource, [str(tmp_path)]) == os.path.realpath(odd)
    p, q = m.pose.position, m.pose.orientation
    assert (p.x, p.y, p.z) == pytest.approx(started.mesh_position)
    assert (q.w, q.x, q.y, q.z) == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)))  # normalised
    assert m.scale.x == m.scale.y == m.scale.z == pytest.approx(started.mesh_scale) and m.color.a > 0
    assert (m.header.frame_id, m.header.stamp.nanosec) == ('world', 2_000_000)
    gone = messages.target_removed('world', 0.5)
    assert (gone.ns, gone.id, gone.action) == ('keyframe_target', 0, Marker.DELETE)
    assert messages.target_body(m) is None and messages.target_body(gone) is None
    for body in (0, 3):  # a body's own marker: id 1 + its index, read back by the log's rerun conversion
        own = messages.target_marker(replace(started, body=body), 'world', 0.002)
        gone = messages.target_removed('world', 0.5, body)
        assert own.id == gone.id == 1 + body and messages.target_body(own) == messages.target_body(gone) == body
