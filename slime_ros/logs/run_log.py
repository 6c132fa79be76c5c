"""The files one run leaves: an MCAP log of the messages it emits and a rerun
`.rrd`, either or both. sim_node and slime-sim feed it the same way (`frame`);
the node also publishes the bytes it hands over here."""
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import serialize_message

from slime_ros.logs.mcap_settings import CHUNK_BYTES
from slime_ros.logs.recording import McapRecorder, qos_profile
from slime_ros.topics.outputs import resolve, topic_table, type_name
from slime_ros.topics.surface_messages import Serialized
from solver.frame import KeyframeReleased, KeyframeStarted


def serialized(outputs, frame):
    """(topic key, type name, bytes) of each of a frame's messages."""
    return [(key, type_name(msg), serialize_message(msg)) for key, msg in outputs.messages(frame)]


class RunLog:
    """`radius`: the particles' drawn radius in rerun, m; `topics`: topic key -> the absolute name it is
    recorded under (default: as a node named outputs.NODE_NAME without a namespace names them); `colliders`:
    the colliders effect's describe(), for their topics and their rerun entities; `views`: outputs.view_keys of
    the run (its surface and camera topics, and the rerun layout that shows them); `layout`: the view_keys the
    rerun layout shows, where they differ (a node that may publish a surface later but does not at start)."""

    def __init__(self, mcap=None, rrd=None, compression='zstd', chunk_size=CHUNK_BYTES, speed_scale=1.0,
                 radius=0.005, topics=None, colliders=(), views=(), layout=None):
        self.mcap = McapRecorder(mcap, compression, chunk_size) if mcap else None
        self.rerun = None
        if rrd:
            from slime_ros.logs.rerun_recording import RerunRecorder  # rerun is only needed when asked for
            self.rerun = RerunRecorder(rrd, speed_scale, colliders=[c['name'] for c in colliders],
                                       views=views if layout is None else layout)
        self.shapes = colliders
        self.radius = radius
        self.table = topic_table([c['name'] for c in colliders], views)
        self.topics = topics or {key: resolve(name) for key, (name, _, _) in self.table.items()}
        self.offset, self.step_offset = 0.0, 0  # where the episode being recorded starts (new_episode)

    def new_episode(self, number, steps, seconds):
        """Episode `number` starts (sim_node's ~/reset sends the clock back to 0): from here on a message at
        simulated time t is recorded at `seconds` + t and a frame's step n at `steps` + n, so that the log's
        times keep rising and the episodes follow each other; rerun also gets an `episode` timeline."""
        self.offset, self.step_offset = seconds, steps
        if self.rerun is not None:
            self.rerun.episode(number, steps, seconds)

    def sizes(self):
        """What the recordings hold so far: bytes (and the MCAP's chunks) on disk."""
        out = {}
        if self.mcap is not None:
            out.update(mcap_bytes=self.mcap.bytes_written(), mcap_chunks=self.mcap.chunks, mcap_messages=self.mcap.count)
        if self.rerun is not None:
            out['rrd_bytes'] = self.rerun.bytes_written()
        return out

    def paths(self):
        return {'mcap': self.mcap.path if self.mcap else None, 'rrd': self.rerun.path if self.rerun else None}

    def message(self, topic, type_name, data, t, qos):
        """Record serialized bytes at simulation time t (seconds), offered with `qos` (an rclpy QoSProfile)."""
        if self.mcap is not None:
            self.mcap.write(topic, type_name, data, int(round((self.offset + t) * 1e9)),
                            qos_profile(reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
                                        transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL))

    def record(self, key, type_name, data, t):
        """Record the bytes of one of the run's own topics (a TOPICS key)."""
        self.message(self.topics[key], type_name, data, t, self.table[key][2])

    def emit(self, key, msg, t, publish=None):
        """Serialize one message once, record the bytes, and hand them to `publish(key, data)` if given: recorded
        first, so that a publish a shutdown interrupts loses nothing from the log."""
        data = msg.data if isinstance(msg, Serialized) else serialize_message(msg)
        self.record(key, type_name(msg), data, t)
        if publish is not None:
            publish(key, data)

    def frame(self, outputs, frame, publish=None):
        """Everything of one frame: its messages (built by `outputs`, a StepOutputs) and its rerun entities;
        the cloud, published and recorded, only when outputs.cloud_due (the node's publish_rate)."""
        cloud = outputs.cloud_due(frame)
        for key, msg in outputs.messages(frame, cloud):
            self.emit(key, msg, frame.time, publish)
        self.rerun_frame(frame, cloud)

    def rerun_frame(self, frame, cloud=True):
        """The frame's rerun entities: the slime by speed (if `cloud`), the energy and RMS, the colliders, the
        surface and the camera's image when due, a keyframe that started or was released."""
        if self.rerun is None:
            return
        step, t = self.step_offset + frame.step, self.offset + frame.time
        if cloud:
            self.rerun.points(step, t, frame.positions, frame.fields['speed'], self.radius,
                              frame.fields.get('material'), frame.materials)
        values = {'kinetic_energy': frame.kinetic_energy}
        if frame.metrics:
            values['rms'] = frame.metrics['rms']
        self.rerun.scalars(step, t, **values)
        reports = frame.reports.get('colliders')
        if reports:
            from slime_ros.topics.collider_messages import markers
            self.rerun.colliders(step, t, markers(self.shapes, reports, 'world', frame.time),
                                 {r.name: (r.force, r.torque) for r in reports})
        if 'surface' in frame.reports:
            self.rerun.surface(step, t, frame.reports['surface'])
        if 'camera' in frame.reports:
            self.rerun.camera(step, t, frame.reports['camera'])
        for event in frame.events:
            if isinstance(event, KeyframeStarted):
                from slime_ros.logs.rerun_recording import posed_mesh
                mesh = posed_mesh(event.outline, event.orientation, event.targets.mean(axis=0))
                self.rerun.keyframe(step, t, event.targets, self.radius, mesh, event.body)
            elif isinstance(event, KeyframeReleased):
                self.rerun.keyframe_released(step, t, event.body)

    def finish(self):
        for part in (self.mcap, self.rerun):
            if part is not None:
                part.finish()
