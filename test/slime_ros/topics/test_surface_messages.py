"""~/surface's Marker, written straight to CDR: the message rclpy itself would write, decoded back into the
closed mesh it was made from."""
import numpy as np
import pytest
import trimesh
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from slime_ros.topics.surface_messages import PLAIN, decoded_mesh, speed_colours, surface_marker
from solver.surface.reconstruct import Surface, pieces_of


def surface_of(mesh, speed):
    v, f = np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)
    return Surface(v, f, pieces_of(f, len(v)), np.asarray(speed, np.float32), 0.01)


def built_by_rclpy(surface, frame_id, t):
    """The same marker, field by field, as rclpy objects."""
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9))
    m.ns, m.type, m.action = 'slime_surface', Marker.TRIANGLE_LIST, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color = ColorRGBA(r=PLAIN[0], g=PLAIN[1], b=PLAIN[2], a=PLAIN[3])
    colours = speed_colours(surface.speed)
    for k in surface.faces.reshape(-1):
        x, y, z = (float(c) for c in surface.vertices[k])
        m.points.append(Point(x=x, y=y, z=z))
        r, g, b, a = (float(c) for c in colours[k])
        m.colors.append(ColorRGBA(r=r, g=g, b=b, a=a))
    return m


@pytest.mark.parametrize('faces', [0, 1, 80])
def test_the_bytes_are_the_marker_rclpy_writes(faces, rng):
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.05)  # 80 faces
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:faces], process=False)
    surface = surface_of(mesh, rng.uniform(0.0, 2.0, len(mesh.vertices)))
    ours = surface_marker(surface, 'odom', 12.345678901)
    want = built_by_rclpy(surface, 'odom', 12.345678901)
    assert ours.type_name == 'visualization_msgs/msg/Marker'
    theirs = serialize_message(want)
    assert len(ours.data) == len(theirs)  # the same layout (rclpy leaves its padding bytes unset: not compared)
    assert deserialize_message(ours.data, Marker) == deserialize_message(theirs, Marker)  # float32 fields as sent


def test_the_marker_decodes_back_into_the_closed_mesh_of_its_volume():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.07)
    msg = deserialize_message(surface_marker(surface_of(mesh, np.zeros(len(mesh.vertices))), 'world', 0.5).data,
                              Marker)
    vertices, faces, colours = decoded_mesh(msg)
    back = trimesh.Trimesh(vertices, faces, process=False)
    assert back.is_watertight and len(faces) == len(mesh.faces)
    assert back.volume == pytest.approx(mesh.volume, rel=1e-5)  # float32 vertices
    assert np.allclose(colours, PLAIN, atol=1 / 255)  # at rest: the still colour


def test_speed_colours_run_from_still_to_fast_and_clip():
    c = speed_colours(np.array([0.0, 0.5, 1.0, 7.0, np.nan]))
    assert np.allclose(c[0], PLAIN, atol=1 / 255) and np.allclose(c[2], c[3]) and np.allclose(c[4], c[0])
    assert c[0, 2] > c[1, 2] > c[2, 2] and c[0, 0] < c[1, 0] < c[2, 0]  # blue fades, red grows
