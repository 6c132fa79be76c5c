"""visualization_msgs/Marker on sim_node's ~/spawn -> a body to add or remove (no node, no graph).

A body of the scene's material (or of the one `material:<name>` in the marker's text names, one of the
scene's materials): SPHERE (scale: its diameter, x = y = z), CUBE (scale: its edges), CYLINDER
(scale.x = scale.y: its diameter, scale.z: its height; upright) or MESH_RESOURCE (a watertight mesh file
below an allowed root, as keyframe meshes are; scale uniform), centred at pose.position in the node's
frame (header.frame_id empty or frame_id), at rest; the lattice is not turned, so the orientation is the
identity. ns/id names the body; an ADD with a name in use replaces that body. DELETE removes the body,
DELETEALL every spawned one (those of its ns, if it has one), as the Marker convention has it."""
import math
import re

from visualization_msgs.msg import Marker

from slime_ros.topics.messages import check_size, mesh_file, uniform_scale
from solver.spawn import SpawnError

SHAPES = {Marker.SPHERE: 'SPHERE', Marker.CUBE: 'CUBE', Marker.CYLINDER: 'CYLINDER',
          Marker.MESH_RESOURCE: 'MESH_RESOURCE'}
MATERIAL = re.compile(r'\s*material\s*:\s*(\S+)\s*')


def _material(marker, what):
    """The body's material from the marker's text: {} (the scene's own) for no text, {'material': name} for
    `material:<name>` (checked against the scene's materials with the body)."""
    if not marker.text.strip():
        return {}
    found = MATERIAL.fullmatch(marker.text)
    if found is None:
        raise SpawnError(f'{what}: text {marker.text[:64]!r}: give material:<name> (one of the scene\'s materials) '
                         "or no text (the scene's own)")
    return {'material': found.group(1)}


def _scale(marker, what):
    scale = (marker.scale.x, marker.scale.y, marker.scale.z)
    if not all(math.isfinite(s) and s > 0.0 for s in scale):
        raise SpawnError(f'{what}: scale {scale} must be three positive finite numbers (m)')
    return scale


def _identity(marker, what):
    q = marker.pose.orientation
    quat = (q.w, q.x, q.y, q.z)
    unset = not any(quat)  # an orientation left at zero: the identity, as RViz takes it
    if not unset and not (abs(abs(q.w) - 1.0) < 1e-6 and max(abs(q.x), abs(q.y), abs(q.z)) < 1e-6):
        raise SpawnError(f'{what}: orientation (w, x, y, z) = {quat} is not the identity; a body is filled on '
                         'the lattice unturned: send w = 1 (turn a mesh in its file)')


def marker_to_spawn(marker, frame_id, allowed_roots, max_bytes):
    """('add', name, body block) | ('delete', name, None) | ('clear', namespace or None: every spawned body,
    None); SpawnError (or KeyframeError for a mesh file) says why a marker cannot be used."""
    check_size(marker, 'spawn')
    name = f'{marker.ns}/{marker.id}'
    what = f'spawn {name!r}'
    if marker.action == Marker.DELETEALL:
        return 'clear', marker.ns or None, None
    if marker.action == Marker.DELETE:
        return 'delete', name, None
    if marker.action not in (Marker.ADD, Marker.MODIFY):
        raise SpawnError(f'{what}: unknown marker action {marker.action}')
    if marker.type not in SHAPES:
        raise SpawnError(f'{what}: marker type {marker.type} is not one a body is made of: '
                         + ', '.join(f'{label} ({kind})' for kind, label in SHAPES.items()))
    if marker.header.frame_id not in ('', frame_id):
        raise SpawnError(f"{what}: header.frame_id {marker.header.frame_id!r} is not the node's frame "
                         f'{frame_id!r}; send the pose in {frame_id!r} (or leave frame_id empty)')
    _identity(marker, what)
    p = marker.pose.position
    center = [p.x, p.y, p.z]
    material = _material(marker, what)
    if not all(math.isfinite(c) for c in center):
        raise SpawnError(f'{what}: position {tuple(center)} is not three finite numbers')
    if marker.type == Marker.MESH_RESOURCE:
        path = mesh_file(marker.mesh_resource, allowed_roots, max_bytes, what)
        return 'add', name, {'shape': 'mesh', 'mesh': path, 'scale': uniform_scale(marker, what), 'center': center,
                             **material}
    x, y, z = _scale(marker, what)
    if marker.type == Marker.CUBE:
        return 'add', name, {'shape': 'box', 'size': [x, y, z], 'center': center, **material}
    if abs(x - y) > 1e-9 * x or marker.type == Marker.SPHERE and abs(x - z) > 1e-9 * x:
        raise SpawnError(f'{what}: scale {(x, y, z)}: a {SHAPES[marker.type]} body is round: give scale.x = '
                         'scale.y' + (' = scale.z' if marker.type == Marker.SPHERE else '') + ' (its diameter)')
    if marker.type == Marker.SPHERE:
        return 'add', name, {'shape': 'sphere', 'radius': 0.5 * x, 'center': center, **material}
    return 'add', name, {'shape': 'cylinder', 'radius': 0.5 * x, 'height': z, 'center': center, **material}
