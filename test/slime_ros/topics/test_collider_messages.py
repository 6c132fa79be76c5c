"""Colliders as ROS messages: markers for every shape, wrenches, and the frame check of poses and twists."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from visualization_msgs.msg import Marker

from slime_ros.topics import collider_messages as cm
from solver.effects.colliders import ColliderReport

TURN = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # a quarter turn about x: local z -> world -y


def report(name, position=(0.1, 0.2, 0.3), orientation=(1.0, 0.0, 0.0, 0.0)):
    return ColliderReport(name, position, orientation, (0, 0, 0), (0, 0, 0), (1.5, -2.0, 9.81), (0.1, 0.2, 0.3),
                          12, 0.0, 0.0)


def test_every_shape_is_drawn_at_its_size_and_pose(tmp_path):
    shapes = [{'name': 'ball', 'shape': 'sphere', 'dimensions': [0.05, 0, 0]},
              {'name': 'brick', 'shape': 'box', 'dimensions': [0.1, 0.2, 0.3]},
              {'name': 'can', 'shape': 'cylinder', 'dimensions': [0.04, 0.06, 0]},
              {'name': 'pill', 'shape': 'capsule', 'dimensions': [0.02, 0.05, 0]},
              {'name': 'floor', 'shape': 'plane'},
              {'name': 'tool', 'shape': 'mesh', 'mesh': str(tmp_path / 'tool.stl'), 'scale': 2.0}]
    reports = [report(s['name'], orientation=TURN if s['name'] == 'pill' else (1, 0, 0, 0)) for s in shapes]
    out = cm.markers(shapes, reports, 'world', 1.5).markers
    assert [(m.ns, m.type) for m in out] == [
        ('ball', Marker.SPHERE), ('brick', Marker.CUBE), ('can', Marker.CYLINDER), ('pill', Marker.CYLINDER),
        ('pill', Marker.SPHERE), ('pill', Marker.SPHERE), ('floor', Marker.CUBE), ('tool', Marker.MESH_RESOURCE)]
    scale = {(m.ns, m.id): (m.scale.x, m.scale.y, m.scale.z) for m in out}
    assert scale[('ball', 0)] == pytest.approx((0.1,) * 3) and scale[('brick', 0)] == pytest.approx((0.2, 0.4, 0.6))
    assert scale[('can', 0)] == pytest.approx((0.08, 0.08, 0.12)) and scale[('tool', 0)] == (2.0, 2.0, 2.0)
    caps = [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in out if m.ns == 'pill' and m.id > 0]
    assert np.allclose(caps, [(0.1, 0.2 - 0.05, 0.3), (0.1, 0.2 + 0.05, 0.3)])  # along the turned axis
    floor = next(m for m in out if m.ns == 'floor')
    assert floor.pose.position.z == pytest.approx(0.3 - 0.0005) and floor.scale.z == 0.001  # under its surface
    assert out[-1].mesh_resource == (tmp_path / 'tool.stl').as_uri()
    assert all(m.header.frame_id == 'world' and m.header.stamp.sec == 1 and m.action == Marker.ADD for m in out)


def test_a_wrench_carries_the_reports_force_and_torque():
    w = cm.wrench(report('hand'), 'map', 0.25)
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == (1.5, -2.0, 9.81)
    assert (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) == (0.1, 0.2, 0.3)
    assert w.header.frame_id == 'map' and w.header.stamp.nanosec == 250_000_000


def test_poses_and_twists_are_taken_in_the_nodes_frame_only():
    msg = PoseStamped()
    msg.header.frame_id = '/world'
    msg.pose.position.z, msg.pose.orientation.w = 0.5, 1.0
    assert cm.pose_command(msg, 'world') == ((0.0, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0))
    twist = TwistStamped()
    twist.header.frame_id = 'tool0'
    with pytest.raises(cm.CommandError, match="frame 'tool0', but the node works in 'world'"):
        cm.twist_command(twist, 'world')
    msg.header.frame_id = ''
    with pytest.raises(cm.CommandError, match="frame ''"):
        cm.pose_command(msg, 'world')
