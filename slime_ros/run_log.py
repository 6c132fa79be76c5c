"""The files one run leaves: an MCAP log of the messages it emits and a rerun
`.rrd`, either or both. sim_node and slime-sim feed it the same way; the node
also publishes the bytes it hands over here."""
from rclpy.qos import DurabilityPolicy

from slime_ros.recording import McapRecorder, qos_profile


class RunLog:
    def __init__(self, mcap=None, rrd=None, compression='zstd', chunk_size=1 << 20, speed_scale=1.0):
        self.mcap = McapRecorder(mcap, compression, chunk_size) if mcap else None
        self.rerun = None
        if rrd:
            from slime_ros.rerun_recording import RerunRecorder  # rerun is only needed when asked for
            self.rerun = RerunRecorder(rrd, speed_scale)

    def paths(self):
        return {'mcap': self.mcap.path if self.mcap else None, 'rrd': self.rerun.path if self.rerun else None}

    def message(self, topic, type_name, data, t, qos):
        """Record serialized bytes at simulation time t (seconds), offered with `qos` (an rclpy QoSProfile)."""
        if self.mcap is not None:
            latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            self.mcap.write(topic, type_name, data, int(round(t * 1e9)),
                            qos_profile(transient_local=latched, depth=qos.depth))

    def step(self, sim, frame, started, energy):
        """rerun entities for one frame; `started` is the keyframe entry whose segment began, or None;
        `energy` the kinetic energy (J) the step's messages carry."""
        if self.rerun is None:
            return
        radius = 0.5 * sim.model.spacing
        self.rerun.points(frame.step, frame.time, frame.positions, frame.fields['speed'], radius)
        values = {'kinetic_energy': energy}
        if frame.metrics:
            values['rms'] = frame.metrics['rms']
        self.rerun.scalars(frame.step, frame.time, **values)
        if started is not None:
            from slime_ros.rerun_recording import posed_mesh
            targets = sim.control.targets
            mesh = posed_mesh(started.outline, started.keyframe.orientation, targets.mean(axis=0))
            self.rerun.keyframe(frame.step, frame.time, targets, radius, mesh)

    def finish(self):
        for part in (self.mcap, self.rerun):
            if part is not None:
                part.finish()
