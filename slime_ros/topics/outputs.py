"""What a run emits each step, as (topic key, ROS message) pairs, built from the Frame alone.

sim_node publishes these (and records the published bytes); slime-sim
records the same messages without a ROS graph, so a log from either one
has the same topics, types and QoS and the replay tool treats them alike."""
import importlib
import json

import numpy as np

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String

from slime_ros.topics import camera_messages, collider_messages, messages, surface_messages
from solver.due import Due
from solver.frame import KeyframeReleased, KeyframeStarted

NODE_NAME = 'slime_sim'
STREAM = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # late joiners get the history
# the keyframe in force only: a late joiner draws the last cloud, and a history of 100 would hold 100 x 16 bytes
# a particle (16 MB at 10k particles, 160 MB at 100k) in the node for as long as it runs
LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# the status history is deeper: a burst of keyframe verdicts must not overwrite unacknowledged ones
STATUS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
# key: (topic as the node names it, message type, QoS)
TOPICS = {
    'points': ('points', 'sensor_msgs/msg/PointCloud2', STREAM),
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock', STREAM),
    'rms': ('~/rms', 'std_msgs/msg/Float64', STREAM),
    'kinetic_energy': ('~/kinetic_energy', 'std_msgs/msg/Float64', STREAM),
    'keyframe_points': ('~/keyframe_points', 'sensor_msgs/msg/PointCloud2', LATEST),
    'keyframe_target': ('~/keyframe_target', 'visualization_msgs/msg/Marker', LATCHED),
    'status': ('~/status', 'std_msgs/msg/String', STATUS),
}


def status_message(event, step, time, **fields):
    """A ~/status line: its event, the step and simulated time it belongs to, and its fields, as JSON. An event
    that happened at another step than the line's (a keyframe reached during the frame) names its own in `fields`."""
    return String(data=json.dumps({'event': event, 'step': step, 'time': time, **fields}))


def wrench_key(name):
    return f'wrench:{name}'


VIEWS = {  # what a run shows besides particles (solver.surface.views), when it shows it
    'surface': ('~/surface', 'visualization_msgs/msg/Marker', STREAM),
    'camera_depth': ('~/camera/depth', 'sensor_msgs/msg/Image', STREAM),
    'camera_info': ('~/camera/camera_info', 'sensor_msgs/msg/CameraInfo', STREAM),
    'camera_pose': ('~/camera/pose', 'geometry_msgs/msg/PoseStamped', STREAM),
    'camera_points': ('~/camera/points', 'sensor_msgs/msg/PointCloud2', STREAM),
}


def view_keys(surface=False, camera=None):
    """The VIEWS keys of a run: the surface's if it publishes one, the camera's (a scene's camera block) if it
    has one, its points only if the camera publishes them."""
    keys = ['surface'] if surface else []
    if camera is not None:
        keys += ['camera_depth', 'camera_info', 'camera_pose'] + (['camera_points'] if camera.points else [])
    return tuple(keys)


def topic_table(colliders=(), views=()):
    """TOPICS and, for a scene with colliders (their names), `~/colliders` (their markers) and each one's
    `~/colliders/<name>/wrench`; the VIEWS named in `views`."""
    table = {**TOPICS, **{key: VIEWS[key] for key in views}}
    if not colliders:
        return table
    table['colliders'] = ('~/colliders', 'visualization_msgs/msg/MarkerArray', STREAM)
    for name in colliders:
        table[wrench_key(name)] = (f'~/colliders/{name}/wrench', 'geometry_msgs/msg/WrenchStamped', STREAM)
    return table


def resolve(name, node=NODE_NAME):
    """The absolute topic name rclpy gives `name` in a node called `node` (no namespace)."""
    if name.startswith('~/'):
        return f'/{node}/{name[2:]}'
    return name if name.startswith('/') else '/' + name


def type_name(msg):
    """`pkg/msg/Type` of a message instance (or of a message already serialized)."""
    if isinstance(msg, surface_messages.Serialized):
        return msg.type_name
    kind = type(msg)
    return f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"


def message_class(name):
    """The rclpy message class of `pkg/msg/Type`; ImportError names the type if it is not installed."""
    package, _, kind = name.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), kind)
    except (ImportError, AttributeError) as exc:
        raise ImportError(f'message type {name} is not installed here ({exc}); install its interface package') \
            from None


class StepOutputs:
    """Builds each step's messages from its Frame; status lines carry the step and time of the last frame."""

    def __init__(self, frame_id='world', publish_rate=0.0, colliders=()):
        self.frame_id = frame_id
        self.colliders = colliders  # the colliders effect's describe(): what their markers draw
        self._cloud = Due(publish_rate)  # clouds per simulated second; 0: every step
        self.step, self.time = 0, 0.0

    @property
    def publish_rate(self):
        return self._cloud.rate

    @publish_rate.setter
    def publish_rate(self, rate):
        self._cloud.rate = rate

    def cloud_due(self, frame):
        """Whether this frame's cloud goes out: every frame at publish_rate 0, else the first frame of each
        1 / publish_rate of simulated time (so the rate holds whatever dt is)."""
        return self.publish_rate <= 0.0 or self._cloud(frame.time)

    def status(self, event, **fields):
        return status_message(event, **{'step': self.step, 'time': self.time, **fields})

    def messages(self, frame, cloud=True):
        """[(key, message)] for one frame: the cloud (if `cloud`), the clock, the energy, the RMS, the colliders'
        markers and wrenches, the surface and the camera's image when due, and one
        status line per event (after the keyframe's particles and target marker when one started, after the
        marker's DELETE when one was released)."""
        self.step, self.time = frame.step, frame.time
        out = [('points', messages.frame_to_cloud(frame, self.frame_id))] if cloud else []
        out += [('clock', Clock(clock=messages.stamp(frame.time))),
                ('kinetic_energy', Float64(data=frame.kinetic_energy))]
        if frame.metrics:
            out.append(('rms', Float64(data=frame.metrics['rms'])))
        reports = frame.reports.get('colliders')
        if reports:
            out.append(('colliders', collider_messages.markers(self.colliders, reports, self.frame_id, frame.time)))
            out += [(wrench_key(r.name), collider_messages.wrench(r, self.frame_id, frame.time)) for r in reports]
        surface, image = frame.reports.get('surface'), frame.reports.get('camera')
        if surface is not None:
            out.append(('surface', surface_messages.surface_marker(surface, self.frame_id, frame.time)))
        if image is not None:
            out += [('camera_pose', camera_messages.camera_pose(image, self.frame_id, frame.time)),  # where, what
                    ('camera_info', camera_messages.camera_info(image, frame.time)),  # lens, then the image
                    ('camera_depth', camera_messages.depth_image(image, frame.time))]
            if image.points is not None:
                out.append(('camera_points', camera_messages.visible_points(image, frame.time)))
        for event in frame.events:
            if isinstance(event, KeyframeStarted):
                body = frame.fields['body'] if event.body is None else np.full(len(event.targets), event.body)
                out.append(('keyframe_points', messages.positions_to_cloud(event.targets, body, self.frame_id,
                                                                           frame.time)))
                out.append(('keyframe_target', messages.target_marker(event, self.frame_id, frame.time)))
            elif isinstance(event, KeyframeReleased):
                out.append(('keyframe_target', messages.target_removed(self.frame_id, frame.time, event.body)))
            out.append(('status', self.status(event.kind, **event.fields())))
        return out
