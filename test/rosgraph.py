"""Helpers for tests on a real ROS 2 graph: a small scene, a listener inbox,
spinning until a condition holds, status events, keyframe markers."""
import json
import math
import os
import time

import rclpy
import trimesh
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from visualization_msgs.msg import Marker

from slime_ros.topics import messages

SMALL = """name: small
spacing: 0.01
alpha: 0.2
bodies: [{shape: sphere, center: [0, 0, 0.06], radius: 0.04}]
time: {dt: 0.002}
effects:
  gravity: {}
  sph: {}
  shape_matching: {response_time: 0.0189824, lag_time: 0.1}
  boundary: {box: {min: [-0.3, -0.3, 0], max: [0.3, 0.3, 0.5]}}
"""
STAR = os.path.abspath('config/meshes/star.stl')
STAR_SCALE = (257 * 1e-6 / 0.01) ** (1 / 3)  # the star at the small ball's volume


class Inbox:
    """Messages of one topic, received by the test's listener node."""

    def __init__(self, node, kind, topic, qos=10, raw=False):
        self.items = []  # messages, or their serialized bytes with raw=True
        self.sub = node.create_subscription(kind, topic, self.items.append, qos, raw=raw)


def spin_until(node, condition, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if condition():
            return True
    return False


def statuses(inbox, event):
    return [json.loads(m.data) for m in inbox.items if json.loads(m.data)['event'] == event]


def marker(path=STAR, step=None, stamp=None, scale=STAR_SCALE, ns='test', mid=1, action=Marker.ADD, z=0.03):
    m = Marker(ns=ns, id=mid, type=Marker.MESH_RESOURCE, action=action, mesh_resource=path)
    m.pose.position.z = z
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    if step is not None:
        m.text = f'step:{step}'
    if stamp is not None:
        m.header.stamp = messages.stamp(stamp)
    return m




def unpadded(wire, reference):
    """`wire` (bytes a raw subscription got) without the 0-3 zero bytes of CDR
    alignment the middleware appends to what rclpy's serializer produced."""
    extra = wire[len(reference):]
    return wire[:len(reference)] if len(extra) < 4 and not any(extra) else wire


def call(ros, kind, name, request, timeout=30.0):
    """Call one of sim_node's services (`name` under /slime_sim) and wait for its response."""
    client = ros.create_client(kind, f'/slime_sim/{name}')
    try:
        assert client.wait_for_service(timeout_sec=60), f'no /slime_sim/{name}'
        future = client.call_async(request)
        assert spin_until(ros, future.done, timeout), f'/slime_sim/{name} did not answer in {timeout} s'
        return future.result()
    finally:
        ros.destroy_client(client)


def open_sheet(path, faces):
    """An open mesh (a bumpy half-sphere) with about `faces` triangles: filled by winding numbers, slow."""
    sphere = trimesh.creation.icosphere(subdivisions=int(math.ceil(math.log(faces / 20, 4))), radius=0.04)
    keep = sphere.triangles_center[:, 2] > -0.01
    trimesh.Trimesh(sphere.vertices, sphere.faces[keep]).export(path)


def set_parameter(ros, name, value):
    """Set one of sim_node's parameters (a float or a string) over its service; the SetParametersResult."""
    client = ros.create_client(SetParameters, '/slime_sim/set_parameters')
    assert client.wait_for_service(timeout_sec=30)
    kind = ParameterType.PARAMETER_STRING if isinstance(value, str) else ParameterType.PARAMETER_DOUBLE
    pv = ParameterValue(type=kind, string_value=value) if isinstance(value, str) else \
        ParameterValue(type=kind, double_value=value)
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    assert spin_until(ros, future.done)
    ros.destroy_client(client)
    return future.result().results[0]
