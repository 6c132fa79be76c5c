"""Reading the MCAP logs slime_ros writes: messages in order, a summary, a
rerun conversion, and recovery of a file whose writer was killed.

A finished file is read through its summary and index. A killed writer
leaves no summary: `recover` streams the file record by record (mcap's
non-seeking reader), keeps every complete chunk and rewrites them as a clean,
indexed file; the chunk being written when the process died is the loss."""
import json
import re
import struct

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from slime_ros.logs.recording import McapRecorder, qos_profile
from slime_ros.topics.messages import target_body
from slime_ros.topics.outputs import NODE_NAME
from solver.frame import describe_reached


WRENCH = re.compile(r'/colliders/([^/]+)/wrench$')


class LogError(ValueError):
    """A log cannot be read; the message says why and what to do."""


def message_class(type_name):
    """The rclpy message class of a logged `pkg/msg/Type`, or a LogError."""
    from slime_ros.topics.outputs import message_class as find
    try:
        return find(type_name)
    except ImportError as exc:
        raise LogError(str(exc)) from None


def offered_qos(channel):
    """The first offered QoS profile recorded for a channel (as a dict), or the default one."""
    text = channel.metadata.get('offered_qos_profiles', '')
    profiles = yaml.safe_load(text) if text else None
    return profiles[0] if profiles else qos_profile()


def open_log(path):
    """(reader, summary, open file) of a finished log, the caller closing the file; LogError for a
    missing, foreign or unfinished file."""
    try:
        f = open(path, 'rb')
    except OSError as exc:
        raise LogError(f'cannot open {path}: {exc}') from None
    try:
        reader = make_reader(f)
        summary = reader.get_summary()
    except (McapError, struct.error, ValueError) as exc:
        f.close()
        raise LogError(f'{path} is not a readable MCAP file ({exc}); if its writer was killed, rescue it with '
                       f'`replay {path} --recover FIXED.mcap`') from None
    if summary is None or summary.statistics is None:
        f.close()
        raise LogError(f'{path} has no summary (its writer did not finish); rescue it with '
                       f'`replay {path} --recover FIXED.mcap`')
    return reader, summary, f


def read_summary(path):
    """The summary of a finished log (the file closed again)."""
    _, summary, f = open_log(path)
    f.close()
    return summary


def messages(path, topics=None):
    """(channel, schema, message) of a finished log in log-time order, optionally only some topics."""
    reader, _, f = open_log(path)
    with f:
        yield from ((channel, schema, message)
                    for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True))


def decode(schema, message):
    from rclpy.serialization import deserialize_message
    return deserialize_message(message.data, message_class(schema.name))


def summarize(path):
    """Topics (type, count), message count, duration and the keyframe results a log holds."""
    summary = read_summary(path)
    stats = summary.statistics
    topics = {}
    for cid, channel in sorted(summary.channels.items()):
        topics[channel.topic] = {'type': summary.schemas[channel.schema_id].name,
                                 'count': stats.channel_message_counts.get(cid, 0)}
    reached, episodes = [], [{'episode': 1, 'start_seconds': stats.message_start_time * 1e-9}]
    status = [t for t, info in topics.items() if t.endswith('/status') and info['type'] == 'std_msgs/msg/String']
    if status:
        for _, schema, message in messages(path, status):
            event = json.loads(decode(schema, message).data)
            if event.get('event') == 'keyframe_reached':
                reached.append({**event, 'episode': episodes[-1]['episode']})
            elif event.get('event') == 'reset':
                episodes.append({'episode': event['episode'], 'start_seconds': message.log_time * 1e-9})
    return {'path': path, 'messages': stats.message_count, 'start_ns': stats.message_start_time,
            'end_ns': stats.message_end_time,
            'duration_seconds': (stats.message_end_time - stats.message_start_time) * 1e-9,
            'chunks': stats.chunk_count, 'topics': topics, 'keyframes_reached': reached, 'episodes': episodes}


def print_summary(info):
    print(f"{info['path']}: {info['messages']} messages in {info['chunks']} chunks, "
          f"{info['duration_seconds']:.3f} s ({info['start_ns'] * 1e-9:.3f} to {info['end_ns'] * 1e-9:.3f} s)")
    width = max((len(t) for t in info['topics']), default=0)
    for topic, meta in info['topics'].items():
        print(f"  {topic:<{width}}  {meta['type']:<32} {meta['count']:>7}")
    several = len(info['episodes']) > 1
    if several:
        print(f"  {len(info['episodes'])} episodes (sim_node's ~/reset), starting at "
              + ', '.join(f"{e['start_seconds']:.3f}" for e in info['episodes']) + ' s of the log')
    for hit in info['keyframes_reached']:
        where = f"episode {hit['episode']}: " if several else ''
        print(f'  {where}{describe_reached(hit)}')


def recover(src, dst):
    """Rewrite every message of the complete chunks of `src` (finished or not) into a
    clean file `dst`; returns {'messages', 'last_ns', 'damage'} (damage: why reading stopped, or None)."""
    schemas, channels, out = {}, {}, None
    count, last, damage = 0, None, None
    try:
        with open(src, 'rb') as f:
            out = McapRecorder(dst)
            try:
                for record in StreamReader(f, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels[record.channel_id]
                        schema = schemas[channel.schema_id]
                        out.channel(channel.topic, schema.name, offered_qos(channel), schema.data.decode(),
                                    channel.metadata.get('topic_type_hash'))
                        out.write(channel.topic, schema.name, record.data, record.log_time)
                        count += 1
                        last = record.log_time
            except (McapError, EOFError, struct.error, ValueError, KeyError) as exc:
                damage = f'{type(exc).__name__}: {exc}'
    except OSError as exc:
        raise LogError(f'cannot read {src}: {exc}') from None
    finally:
        if out is not None:
            out.finish()
    return {'messages': count, 'last_ns': last, 'damage': damage}


def nearest_spacing(positions):
    """Median nearest-neighbour distance of a point set (the particle spacing, for drawing)."""
    from scipy.spatial import cKDTree
    if len(positions) < 2:
        return 0.01
    d = cKDTree(positions).query(positions, k=2)[0][:, 1]
    return float(np.median(d))


def material_names(array):
    """The material names in a /diagnostics array's simulation part (`materials`: '0: scene, 1: firm'), or None."""
    for status in array.status:
        for pair in status.values:
            if pair.key == 'materials':
                return [item.split(': ', 1)[-1] for item in pair.value.split(', ')]
    return None


def drawn(path):
    """What a log shows, in order, for the tools that draw it: ('cloud', t, (xyz, speed, material or None)) of
    the slime, ('materials', t, names) when sim_node's /diagnostics names the material field's values anew,
    ('keyframe_points', t, (xyz, None)), ('target', t, Marker) of the keyframe target,
    ('rms' | 'kinetic_energy', t, value), and a scene's colliders: ('colliders', t, MarkerArray) and
    ('wrench', t, (name, force, torque)); the surface ('surface', t, (vertices, faces, RGBA per vertex)) and the
    depth camera's ('camera_pose' | 'camera_info' | 'camera_depth', t, message); ('episode', t, number) where
    sim_node's ~/reset started one; t in seconds (the log's time)."""
    from slime_ros.topics.messages import cloud_to_array
    from slime_ros.topics.surface_messages import decoded_mesh
    known = None
    for channel, schema, message in messages(path):
        t, kind, topic = message.log_time * 1e-9, schema.name, channel.topic
        if kind == 'sensor_msgs/msg/PointCloud2' and topic.endswith('/camera/points'):
            continue  # what the depth image shows, in the camera's frame
        if kind == 'sensor_msgs/msg/PointCloud2':
            points = cloud_to_array(decode(schema, message))
            xyz = np.stack([points['x'], points['y'], points['z']], axis=1)
            if topic.endswith('/keyframe_points'):
                yield 'keyframe_points', t, (xyz, None)
            else:
                names = points.dtype.names
                yield 'cloud', t, (xyz, points['speed'], points['material'] if 'material' in names else None)
        elif kind == 'std_msgs/msg/Float64' and topic.rsplit('/', 1)[-1] in ('rms', 'kinetic_energy'):
            yield topic.rsplit('/', 1)[-1], t, decode(schema, message).data
        elif kind == 'visualization_msgs/msg/Marker' and topic.endswith('/keyframe_target'):
            yield 'target', t, decode(schema, message)
        elif kind == 'visualization_msgs/msg/Marker' and topic.endswith(f'/{NODE_NAME}/surface'):
            yield 'surface', t, decoded_mesh(decode(schema, message))
        elif kind in CAMERA and topic.endswith(f'/{NODE_NAME}/camera/{CAMERA[kind][0]}'):  # not a pose sent to it
            yield CAMERA[kind][1], t, decode(schema, message)
        elif kind == 'visualization_msgs/msg/MarkerArray' and topic.endswith('/colliders'):
            yield 'colliders', t, decode(schema, message)
        elif kind == 'geometry_msgs/msg/WrenchStamped' and WRENCH.search(topic):
            w = decode(schema, message).wrench
            yield 'wrench', t, (WRENCH.search(topic).group(1), (w.force.x, w.force.y, w.force.z),
                                (w.torque.x, w.torque.y, w.torque.z))
        elif kind == 'diagnostic_msgs/msg/DiagnosticArray':
            named = material_names(decode(schema, message))
            if named is not None and named != known:
                known = named
                yield 'materials', t, named
        elif kind == 'std_msgs/msg/String' and topic.endswith(f'/{NODE_NAME}/status'):
            event = json.loads(decode(schema, message).data)
            if event.get('event') == 'reset':
                yield 'episode', t, event['episode']


CAMERA = {'geometry_msgs/msg/PoseStamped': ('pose', 'camera_pose'),  # type: (~/camera/<topic>, what drawn() calls it)
          'sensor_msgs/msg/CameraInfo': ('camera_info', 'camera_info'), 'sensor_msgs/msg/Image': ('depth', 'camera_depth')}


def to_rerun(path, out, speed_scale=1.0):
    """Convert a log to a rerun .rrd: clouds, keyframes (their particles, and the mesh of their target marker
    when its file exists here), RMS and kinetic energy, colliders and their wrenches, the surface and the depth
    camera. Returns the number of clouds."""
    from slime_ros.logs.rerun_recording import RerunRecorder
    names = sorted({m.group(1) for m in (WRENCH.search(c.topic) for c in read_summary(path).channels.values()) if m})
    topics = [c.topic for c in read_summary(path).channels.values()]
    views = tuple(key for key, end in (('surface', '/surface'), ('camera_depth', '/camera/depth'))
                  if any(t.endswith(f'/{NODE_NAME}{end}') for t in topics))
    rec = RerunRecorder(out, speed_scale, colliders=names, views=views)
    clouds, radius, targets = 0, None, None  # the n-th cloud is step n: both writers record every step from 1
    kinds, named = (), False  # the material names; named: /diagnostics gave them
    camera = {}  # the camera's last pose and camera_info: an image is drawn with them
    try:
        for what, t, value in drawn(path):
            if what == 'materials':
                kinds, named = value, True
            elif what in ('cloud', 'keyframe_points'):
                xyz, speed = value[:2]
                if radius is None:
                    radius = 0.5 * nearest_spacing(xyz)
                if what == 'keyframe_points':
                    targets = xyz
                    continue
                clouds += 1
                material = value[2]
                if material is not None and not named and len(material):  # the values stand for the names
                    kinds = [str(k) for k in range(max(int(material.max()) + 1, len(kinds)))]
                rec.points(clouds, t, xyz, speed, radius, material, kinds)
            elif what == 'colliders':
                rec.colliders(clouds, t, markers=value)
            elif what == 'wrench':
                name, force, torque = value
                rec.colliders(clouds, t, wrenches={name: (force, torque)})
            elif what == 'surface':
                rec.surface_mesh(clouds, t, *value)
            elif what in ('camera_pose', 'camera_info', 'camera_depth'):
                camera[what] = value
                if what == 'camera_depth' and len(camera) == 3:
                    rec.camera(clouds, t, depth_image(camera))
            elif what == 'episode':
                rec.episode(value, clouds, t)
            elif what == 'target':
                body = target_body(value)
                if value.action == value.DELETE:
                    rec.keyframe_released(clouds, t, body)
                elif targets is not None:
                    rec.keyframe(clouds, t, targets, radius, marker_mesh(value), body)
            else:
                rec.scalars(clouds, t, **{what: value})
    finally:
        rec.finish()
    return clouds


def depth_image(camera):
    """A solver.surface.views.DepthImage of a logged image, its camera's pose and its CameraInfo."""
    from slime_ros.topics.camera_messages import image_to_array
    from solver.surface.camera import Intrinsics
    from solver.surface.views import DepthImage
    pose, info, msg = camera['camera_pose'].pose, camera['camera_info'], camera['camera_depth']
    p, q, k = pose.position, pose.orientation, info.k
    return DepthImage(image_to_array(msg), np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z]),
                      Intrinsics(info.width, info.height, k[0], k[4], k[2], k[5]), msg.header.frame_id)


def marker_mesh(marker):
    """(vertices, faces) of a target marker's mesh file, scaled and posed as the marker says; None if the
    file is not here (the keyframe particles still show its shape)."""
    from slime_ros.logs.rerun_recording import file_mesh, posed_mesh
    from slime_ros.topics.messages import local_path
    q, p = marker.pose.orientation, marker.pose.position
    try:
        mesh = file_mesh(local_path(marker.mesh_resource))
    except (OSError, ValueError):
        return None
    return posed_mesh(mesh, (q.w, q.x, q.y, q.z), (p.x, p.y, p.z), marker.scale.x)
