"""What a run emits each step, as (topic key, ROS message) pairs.

sim_node publishes these (and records the published bytes); slime-sim
records the same messages without a ROS graph, so a log from either one
has the same topics, types and QoS and the replay tool treats them alike."""
import importlib
import json

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, String

from slime_ros import messages
from solver.metrics import kinetic_energy

NODE_NAME = 'slime_sim'
STREAM = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # late joiners get the history
# the status history is deeper: a burst of keyframe verdicts must not overwrite unacknowledged ones
STATUS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
# key: (topic as the node names it, message type, QoS)
TOPICS = {
    'points': ('points', 'sensor_msgs/msg/PointCloud2', STREAM),
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock', STREAM),
    'rms': ('~/rms', 'std_msgs/msg/Float64', STREAM),
    'kinetic_energy': ('~/kinetic_energy', 'std_msgs/msg/Float64', STREAM),
    'keyframe_points': ('~/keyframe_points', 'sensor_msgs/msg/PointCloud2', LATCHED),
    'status': ('~/status', 'std_msgs/msg/String', STATUS),
}


def resolve(name, node=NODE_NAME):
    """The absolute topic name rclpy gives `name` in a node called `node` (no namespace)."""
    if name.startswith('~/'):
        return f'/{node}/{name[2:]}'
    return name if name.startswith('/') else '/' + name


def type_name(msg):
    """`pkg/msg/Type` of a message instance."""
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
    """Builds each step's messages; remembers which keyframe segment and which
    reached keyframes it has already announced."""

    def __init__(self, sim, frame_id='world'):
        self.sim = sim
        self.frame_id = frame_id
        self._segment = None
        self._reached = 0
        self.kinetic_energy = None  # of the last frame messages() was given

    def status(self, event, **fields):
        sim = self.sim
        return String(data=json.dumps({'event': event, 'step': sim.step_index, 'time': sim.time, **fields}))

    def keyframe_started(self):
        """The keyframe entry whose segment started this step, or None."""
        control = self.sim.control
        if control is None or control.current is None or control.current is self._segment:
            return None
        self._segment = control.current
        return control.current[0]  # a keyframes.schedule.Entry

    def target_positions(self):
        """The keyframe particles in step-0 particle order."""
        control = self.sim.control
        positions = np.empty_like(control.targets)
        positions[self.sim.model.ids] = control.targets
        return positions

    def messages(self, frame, started=None):
        """[(key, message)] for one frame; `started` is keyframe_started()'s answer for this step."""
        sim = self.sim
        self.kinetic_energy = kinetic_energy(sim.model.mass, sim.v)  # for the rerun log too
        out = [('points', messages.frame_to_cloud(frame, self.frame_id)),
               ('clock', Clock(clock=messages.stamp(frame.time))),
               ('kinetic_energy', Float64(data=self.kinetic_energy))]
        if frame.metrics:
            out.append(('rms', Float64(data=frame.metrics['rms'])))
        if started is not None:
            out.append(('keyframe_points', messages.positions_to_cloud(self.target_positions(), self.frame_id,
                                                                       frame.time)))
            kf, info = started.keyframe, started.info
            out.append(('status', self.status('keyframe_started', id=kf.id, target_time=kf.target_time(sim.dt),
                                              mesh=kf.mesh, scale=kf.scale, orientation=list(kf.orientation),
                                              mesh_volume=info.get('mesh_volume'))))
        control = sim.control
        if control is not None:
            while control.notices:
                notice = control.notices.pop(0)
                out.append(('status', self.status(notice.pop('event'), **notice)))
            for hit in control.reached[self._reached:]:
                out.append(('status', self.status('keyframe_reached', **hit)))
            self._reached = len(control.reached)
        return out
