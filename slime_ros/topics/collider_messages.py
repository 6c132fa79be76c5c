"""Colliders as ROS messages (pure conversions, no node): their shapes as markers, the wrench the slime puts
on each, and the poses and twists other nodes send to move them.

Markers (visualization_msgs/MarkerArray on `~/colliders`): one per shape, ns the collider's name (a capsule is
a cylinder and two spheres); a plane is drawn as a 2 m square 1 mm thick under its surface; a mesh as its file
(MESH_RESOURCE, file:// URI). Wrenches (geometry_msgs/WrenchStamped on `~/colliders/<name>/wrench`): the force
(N) and torque (N m, about the collider's origin) the slime put on it over the step, in the node's frame."""
import pathlib

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3, Wrench, WrenchStamped
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from slime_ros.topics.messages import stamp
from solver.rotation import rotation_matrix

COLOR = ColorRGBA(r=0.62, g=0.64, b=0.7, a=0.6)
PLANE_SIZE, PLANE_THICKNESS = 2.0, 0.001  # m, how a plane is drawn


class CommandError(ValueError):
    """A pose or twist message the node cannot use as it is (its frame, its layout)."""


def _pose(position, orientation):
    w, x, y, z = (float(c) for c in orientation)
    return Pose(position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=Quaternion(w=w, x=x, y=y, z=z))


def _parts(shape):
    """(marker type, offset along the local z axis, scale) of each part a shape is drawn with."""
    kind, dims = shape['shape'], shape.get('dimensions')
    if kind == 'sphere':
        return [(Marker.SPHERE, 0.0, (2 * dims[0],) * 3)]
    if kind == 'box':
        return [(Marker.CUBE, 0.0, tuple(2 * d for d in dims))]
    if kind == 'cylinder':
        return [(Marker.CYLINDER, 0.0, (2 * dims[0], 2 * dims[0], 2 * dims[1]))]
    if kind == 'capsule':
        ball = (2 * dims[0],) * 3
        return [(Marker.CYLINDER, 0.0, (2 * dims[0], 2 * dims[0], 2 * dims[1])),
                (Marker.SPHERE, dims[1], ball), (Marker.SPHERE, -dims[1], ball)]
    if kind == 'plane':
        return [(Marker.CUBE, -0.5 * PLANE_THICKNESS, (PLANE_SIZE, PLANE_SIZE, PLANE_THICKNESS))]
    return [(Marker.MESH_RESOURCE, 0.0, (shape['scale'],) * 3)]


def markers(shapes, reports, frame_id, t):
    """The MarkerArray of every collider at its pose after the step (`shapes`: the effect's describe())."""
    header = Header(stamp=stamp(t), frame_id=frame_id)
    out = MarkerArray()
    for shape, report in zip(shapes, reports):
        turn = rotation_matrix(report.orientation)
        for k, (kind, offset, scale) in enumerate(_parts(shape)):
            m = Marker(header=header, ns=report.name, id=k, type=kind, action=Marker.ADD, color=COLOR,
                       pose=_pose(np.asarray(report.position) + offset * turn[:, 2], report.orientation),
                       scale=Vector3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2])))
            if kind == Marker.MESH_RESOURCE:
                m.mesh_resource = pathlib.Path(shape['mesh']).resolve().as_uri()
            out.markers.append(m)
    return out


def wrench(report, frame_id, t):
    force, torque = (Vector3(x=float(a), y=float(b), z=float(c)) for a, b, c in (report.force, report.torque))
    return WrenchStamped(header=Header(stamp=stamp(t), frame_id=frame_id), wrench=Wrench(force=force, torque=torque))


def _frame(header, frame_id, what):
    if header.frame_id not in (frame_id, '/' + frame_id):
        raise CommandError(f"{what} is in frame {header.frame_id!r}, but the node works in {frame_id!r} "
                           '(its frame_id parameter; it does not look up transforms): send it in that frame')


def pose_command(msg, frame_id):
    """(position, orientation w x y z) of a geometry_msgs/PoseStamped, or CommandError for another frame."""
    _frame(msg.header, frame_id, 'the pose')
    p, q = msg.pose.position, msg.pose.orientation
    return (p.x, p.y, p.z), (q.w, q.x, q.y, q.z)


def twist_command(msg, frame_id):
    """(linear, angular) of a geometry_msgs/TwistStamped, or CommandError for another frame."""
    _frame(msg.header, frame_id, 'the twist')
    a, b = msg.twist.linear, msg.twist.angular
    return (a.x, a.y, a.z), (b.x, b.y, b.z)
