"""The slime's surface as a visualization_msgs/Marker TRIANGLE_LIST (RViz and Foxglove draw it), and back.

A surface of 15k faces is 45k geometry_msgs/Point: built as rclpy objects that takes longer than the
reconstruction itself, so the marker is written straight to CDR bytes with numpy (the layout rclpy writes:
test_surface_messages deserializes them with rclpy into the marker rclpy builds field by field) and published
and recorded as such."""
import struct
from dataclasses import dataclass

import numpy as np

from slime_ros.topics.speed_colours import STILL, speed_colors

MARKER = 'visualization_msgs/msg/Marker'
TRIANGLE_LIST, ADD = 11, 0
FAST_SPEED = 1.0  # m/s drawn full red, as rerun draws the particles (its speed_scale's default)
PLAIN = (*(STILL / 255.0).tolist(), 1.0)  # the marker's colour, for a viewer that ignores `colors`


@dataclass(frozen=True)
class Serialized:
    """A message already serialized: RunLog records and sim_node publishes its bytes as they are."""
    type_name: str
    data: bytes


class _Cdr:
    """Little-endian CDR (what rmw_fastrtps writes): each primitive aligned to its size from the payload start."""

    def __init__(self):
        self.parts, self.size = [], 0

    def raw(self, data, align=1):
        pad = -self.size % align
        if pad:
            self.parts.append(b'\0' * pad)
        self.parts.append(data)
        self.size += pad + len(data)

    def pack(self, fmt, *values, align):
        self.raw(struct.pack('<' + fmt, *values), align)

    def string(self, text):
        data = text.encode() + b'\0'
        self.pack('I', len(data), align=4)
        self.raw(data)

    def array(self, values, align):
        """A sequence of fixed-size elements, each `values` row: its count, then the rows."""
        self.pack('I', len(values), align=4)
        if len(values):
            self.raw(np.ascontiguousarray(values).tobytes(), align)

    def bytes(self):
        return b'\x00\x01\x00\x00' + b''.join(self.parts)


def _header(cdr, stamp_ns, frame_id):
    cdr.pack('iI', stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000, align=4)
    cdr.string(frame_id)


def speed_colours(speed):
    """RGBA floats per vertex, on the speed scale rerun uses (speed_colours.speed_colors), opaque."""
    rgb = speed_colors(speed, FAST_SPEED).astype(np.float32) / 255.0
    return np.hstack([rgb, np.ones((len(rgb), 1), np.float32)])


def surface_marker(surface, frame_id, t, ns='slime_surface'):
    """The Surface as a Marker TRIANGLE_LIST at simulated time t (s), each corner coloured by its speed."""
    corners = surface.faces.reshape(-1).astype(np.int64)
    points = surface.vertices[corners].astype('<f8')
    colours = speed_colours(surface.speed)[corners].astype('<f4')
    cdr = _Cdr()
    _header(cdr, int(round(t * 1e9)), frame_id)
    cdr.string(ns)
    cdr.pack('iii', 0, TRIANGLE_LIST, ADD, align=4)
    cdr.pack('7d', 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, align=8)  # pose: identity (x, y, z, w)
    cdr.pack('3d', 1.0, 1.0, 1.0, align=8)                      # scale
    cdr.pack('4f', *PLAIN, align=4)                            # colour, when a viewer ignores `colors`
    cdr.pack('iI', 0, 0, align=4)                              # lifetime: forever (the next one replaces it)
    cdr.pack('?', False, align=1)                              # frame_locked
    cdr.array(points, 8)
    cdr.array(colours, 4)
    cdr.string('')                                             # texture_resource
    _header(cdr, 0, '')                                        # texture: a CompressedImage, empty
    cdr.string('')
    cdr.array(np.zeros(0, np.uint8), 1)
    cdr.array(np.zeros((0, 2), '<f4'), 4)                      # uv_coordinates
    cdr.string('')                                             # text
    cdr.string('')                                             # mesh_resource
    cdr.string('')                                             # mesh_file: filename, data
    cdr.array(np.zeros(0, np.uint8), 1)
    cdr.pack('?', False, align=1)                              # mesh_use_embedded_materials
    return Serialized(MARKER, cdr.bytes())


def marker_mesh(points):
    """(vertices (V, 3), faces (F, 3), first) of a TRIANGLE_LIST's points (3F, 3), corners at one place merged
    (what a consumer that wants a mesh, not a triangle soup, does with the marker); `first`: the corner each
    vertex came from (to pick its colour)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    vertices, first, index = np.unique(points, axis=0, return_index=True, return_inverse=True)
    return vertices, index.reshape(-1, 3), first


def decoded_mesh(marker):
    """(vertices, faces, RGBA colours per vertex) of a decoded ~/surface marker (rclpy or mcap_ros2)."""
    points = np.array([(p.x, p.y, p.z) for p in marker.points], dtype=np.float64).reshape(-1, 3)
    vertices, faces, first = marker_mesh(points)
    colours = np.array([(c.r, c.g, c.b, c.a) for c in marker.colors], dtype=np.float32).reshape(-1, 4)
    return vertices, faces, colours[first] if len(colours) == len(points) else None
