"""Pure conversions between solver objects and ROS messages (no node, no graph).

- Frame -> sensor_msgs/PointCloud2: float32 x, y, z, speed, density (left
  out where the scene has no SPH: no field is ever all NaN) and uint32 body,
  one point per particle in step-0 order; `is_dense` only when every value
  is finite. The byte buffer is filled
  from the packed numpy array through a memoryview (array('B').frombytes),
  which is 50-100x faster than assigning a list or an array.
- visualization_msgs/Marker (MESH_RESOURCE) -> Keyframe: the mesh path or
  file:// URI, checked to lie below an allowed root (no URL is ever fetched);
  pose and scale; the target time from header.stamp, or a step index written
  as `step:240` in the marker's text; the body it steers as `body:1` (an
  index) or `body:balls/3` (a spawned body's ns/id), also in the text (none:
  every particle); ns/id as the keyframe id.
- KeyframeStarted -> the target Marker the node publishes: the file itself,
  posed where the keyframe particles are (RViz and Foxglove draw it).
"""
import math
import os
import pathlib
import re
import stat
from array import array
from urllib.parse import unquote, urlparse

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import PointCloud2, PointField
from visualization_msgs.msg import Marker

from solver.keyframes.keyframe import Keyframe, KeyframeError

WORD = re.compile(r'(step|body)\s*:\s*(\S+)')  # a keyframe marker's text: step:N and body:B
WORDS = re.compile(r'\s*(?:(?:step|body)\s*:\s*\S+\s*)*')
MAX_NAME = 256   # longest marker ns and text accepted (they name the keyframe in every status line)
MAX_URI = 4096   # longest mesh_resource (PATH_MAX)
MAX_ITEMS = 1024  # longest points, colors, texture or embedded mesh data accepted (a keyframe uses none)

FLOAT, UINT = PointField.FLOAT32, PointField.UINT32
# every field a slime_ros cloud may carry, in this order; a cloud leaves out the ones it has no value for
FIELDS = (('x', FLOAT), ('y', FLOAT), ('z', FLOAT), ('speed', FLOAT), ('density', FLOAT), ('body', UINT),
          ('material', UINT))  # material: an index in the run's material names (/diagnostics' `materials`)
KINDS = dict(FIELDS)
NUMPY = {FLOAT: np.float32, UINT: np.uint32}
TARGET = ('keyframe_target', 0)  # ns and id of the target marker: one at a time, each start replaces it (one
# per body its keyframes address: id 1 + the body's index)
TARGET_COLOR = (0.47, 0.78, 0.47, 0.5)


def point_dtype(names):
    """The packed point layout of the named fields (FIELDS names, in FIELDS order)."""
    return np.dtype([(name, NUMPY[KINDS[name]]) for name in names])


def stamp(seconds):
    """builtin_interfaces/Time for a simulation time in seconds (integer nanoseconds, no drift)."""
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(t):
    return t.sec + t.nanosec * 1e-9


def cloud(columns, frame_id, t):
    """A PointCloud2 of per-point columns (FIELDS name -> (N,) values), packed in FIELDS order."""
    names = [name for name, _ in FIELDS if name in columns]
    layout = point_dtype(names)
    points = np.empty(len(columns['x']), dtype=layout)
    for name in names:
        points[name] = columns[name]
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp(t)
    msg.height = 1
    msg.width = len(points)
    msg.fields = [PointField(name=name, offset=layout.fields[name][1], datatype=KINDS[name], count=1)
                  for name in names]
    msg.is_bigendian = False
    msg.point_step = layout.itemsize
    msg.row_step = msg.point_step * msg.width
    buf = array('B')
    buf.frombytes(memoryview(points).cast('B'))
    msg.data = buf
    msg.is_dense = bool(all(np.isfinite(points[name]).all() for name in names if KINDS[name] == FLOAT))
    return msg


def frame_to_cloud(frame, frame_id):
    """The slime: x, y, z, speed, density (only where the scene has SPH), body and material (an index in
    frame.materials) of every particle, as far as the frame has them."""
    x, y, z = frame.positions.T
    columns = {'x': x, 'y': y, 'z': z, 'speed': frame.fields['speed'], 'body': frame.fields['body']}
    columns.update({key: frame.fields[key] for key in ('density', 'material') if key in frame.fields})
    return cloud(columns, frame_id, frame.time)


def positions_to_cloud(positions, body, frame_id, t):
    """Keyframe particles: x, y, z and the body of the particle each one is paired with."""
    x, y, z = np.asarray(positions, dtype=np.float32).T
    return cloud({'x': x, 'y': y, 'z': z, 'body': body}, frame_id, t)


def cloud_to_array(msg):
    """The structured array back from a PointCloud2 this module wrote (whichever of FIELDS it carries)."""
    names = [f.name for f in msg.fields]
    known = [name for name, _ in FIELDS if name in names]
    if (names != known or any(f.datatype != KINDS[f.name] for f in msg.fields)
            or msg.point_step != point_dtype(names).itemsize):
        raise ValueError(f'not a slime_ros cloud: fields {names}, point_step {msg.point_step}')
    return np.frombuffer(bytes(msg.data), dtype=point_dtype(names), count=msg.width * msg.height)


def target_marker(event, frame_id, t):
    """A started keyframe's mesh where the body is steered to (solver.frame.KeyframeStarted): MESH_RESOURCE of
    the file as a file:// URI, posed and scaled so that the file lies on the keyframe particles; the
    keyframe's id in `text`."""
    marker = _target(Marker.ADD, frame_id, t, event.body)
    marker.type = Marker.MESH_RESOURCE
    marker.mesh_resource = pathlib.Path(os.path.abspath(event.mesh)).as_uri()
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = event.mesh_position
    w, x, y, z = np.asarray(event.orientation, np.float64) / np.linalg.norm(event.orientation)
    q = marker.pose.orientation
    q.w, q.x, q.y, q.z = float(w), float(x), float(y), float(z)
    marker.scale.x = marker.scale.y = marker.scale.z = float(event.mesh_scale)
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = TARGET_COLOR
    marker.text = event.id
    return marker


def target_removed(frame_id, t, body=None):
    """DELETE of the target marker: the body is no longer steered to it."""
    return _target(Marker.DELETE, frame_id, t, body)


def target_body(marker):
    """The body a target marker is for (target_marker), None: every particle."""
    return None if marker.id == TARGET[1] else marker.id - 1


def _target(action, frame_id, t, body):
    marker = Marker(ns=TARGET[0], id=TARGET[1] if body is None else 1 + body, action=action)
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp(t)
    return marker


def local_path(uri):
    """The real path of a mesh_resource (a local path or file:// URI); KeyframeError for any other scheme."""
    parsed = urlparse(uri)
    if parsed.scheme not in ('', 'file'):
        raise KeyframeError(f'mesh_resource {uri!r}: only local paths and file:// URIs are read '
                            f'(scheme {parsed.scheme!r} is refused; nothing is ever fetched)')
    return os.path.realpath(unquote(parsed.path) if parsed.scheme == 'file' else uri)


def mesh_path(uri, allowed_roots):
    """The local file a marker's mesh_resource names, if it lies below an allowed root."""
    path = local_path(uri)
    roots = [os.path.realpath(r) for r in allowed_roots]
    if not any(os.path.commonpath([path, r]) == r for r in roots):
        raise KeyframeError(f'mesh_resource {uri!r} is outside the allowed roots ({", ".join(roots)}); '
                            'move it there or extend the allowed_mesh_roots parameter')
    return path


def mesh_file(uri, allowed_roots, max_bytes, what):
    """The regular file below an allowed root, of at most max_bytes, that a marker's mesh_resource names;
    KeyframeError beginning with `what` (the keyframe or body it is for) otherwise."""
    path = mesh_path(uri, allowed_roots)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise KeyframeError(f'{what}: mesh {path!r} does not exist or cannot be read ({exc.strerror}); '
                            'give a local file path') from None
    if not stat.S_ISREG(info.st_mode):
        raise KeyframeError(f'{what}: mesh {path!r} is not a regular file (a FIFO, device, socket or '
                            'directory); only regular files are read')
    if info.st_size > max_bytes:
        raise KeyframeError(f'{what}: mesh file is {info.st_size} bytes, over max_mesh_bytes = {max_bytes}')
    return path


def uniform_scale(marker, what):
    """The marker's scale, one number; KeyframeError unless x = y = z, finite."""
    scale = (marker.scale.x, marker.scale.y, marker.scale.z)
    if not all(math.isfinite(s) for s in scale) or max(scale) - min(scale) > 1e-9 * max(abs(s) for s in scale):
        raise KeyframeError(f'{what}: scale {scale} must be finite and uniform (x = y = z)')
    return scale[0]


def check_size(marker, kind='keyframe'):
    """KeyframeError if a field of the marker is too long to be a keyframe (or a spawned body: `kind`), checked
    before anything is copied: a hostile sender's megabytes are never kept."""
    for name, value, limit in (('ns', marker.ns, MAX_NAME), ('text', marker.text, MAX_NAME),
                               ('mesh_resource', marker.mesh_resource, MAX_URI),
                               ('points', marker.points, MAX_ITEMS), ('colors', marker.colors, MAX_ITEMS),
                               ('uv_coordinates', marker.uv_coordinates, MAX_ITEMS),
                               ('texture.data', marker.texture.data, MAX_ITEMS),
                               ('mesh_file.data', marker.mesh_file.data, MAX_ITEMS)):
        if len(value) > limit:
            unit = 'characters' if isinstance(value, str) else 'items'
            raise KeyframeError(f'{kind} {marker.ns[:32]!r}/{marker.id}: marker {name} has {len(value)} {unit}, '
                                f'over {limit}; a {kind} marker names its mesh by path (keep {name} short)')


def marker_to_request(marker, allowed_roots, dt, max_bytes, body_index=None):
    """('add', Keyframe) | ('delete', id) | ('clear', namespace or None: every keyframe) from a Marker, or
    KeyframeError. A DELETEALL with a namespace clears only that namespace, as the Marker convention has it.
    `body_index(name)`: the index of the body a `body:` word names (KeyframeError if none)."""
    check_size(marker)
    kf_id = f'{marker.ns}/{marker.id}'
    if marker.action == Marker.DELETEALL:
        return 'clear', marker.ns or None
    if marker.action == Marker.DELETE:
        return 'delete', kf_id
    if marker.action not in (Marker.ADD, Marker.MODIFY):
        raise KeyframeError(f'keyframe {kf_id!r}: unknown marker action {marker.action}')
    if marker.type != Marker.MESH_RESOURCE:
        raise KeyframeError(f'keyframe {kf_id!r}: marker type {marker.type} is not MESH_RESOURCE '
                            f'({Marker.MESH_RESOURCE})')
    path = mesh_file(marker.mesh_resource, allowed_roots, max_bytes, f'keyframe {kf_id!r}')
    scale = uniform_scale(marker, f'keyframe {kf_id!r}')
    words = _text_words(marker.text, kf_id)
    step = int(words['step']) if 'step' in words else None
    target = None if step is not None else seconds(marker.header.stamp)
    body = None
    if 'body' in words:
        body = (body_index or _index)(words['body'])
    p, q = marker.pose.position, marker.pose.orientation
    return 'add', Keyframe(kf_id, path, step=step, time=target, position=(p.x, p.y, p.z),
                           orientation=(q.w, q.x, q.y, q.z), scale=scale, body=body)


def _index(name):
    if not name.isdigit():
        raise KeyframeError(f'body {name!r} is not an index (0 is the first body)')
    return int(name)


def _text_words(text, kf_id):
    """A keyframe marker's text: 'step:N' and 'body:B' words (spaces around the colon allowed), each at most once
    (empty: neither)."""
    pairs = WORD.findall(text)
    keys = [key for key, _ in pairs]
    if (not WORDS.fullmatch(text) or len(set(keys)) != len(keys)
            or any(key == 'step' and not value.isdigit() for key, value in pairs)):
        raise KeyframeError(f"keyframe {kf_id!r}: text {text!r} is not 'step:N' and/or 'body:B' (B a body's "
                            'index or a spawned ns/id); leave it empty to use header.stamp as the target time '
                            'and steer every particle')
    return dict(pairs)
