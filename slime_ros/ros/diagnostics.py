"""sim_node's health on /diagnostics, about once a second (a steady-clock timer, so a busy machine or a
paused run does not hold it back), recorded with the rest: the simulation (the real-time factor asked and
made, how far behind, substeps, the health guard's redone steps), the keyframes (loading, ahead, late,
unreachable, rejected), the mesh worker, the colliders' and camera's commands, the recordings. A part is
WARN while something in it needs the user (behind the clock, a rejection, a late keyframe, a step waiting
for a mesh) within the last period, ERROR once the run failed its health check."""
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from slime_ros.topics.diagnostic_messages import diagnostic_array
from slime_ros.topics.outputs import type_name

TOPIC = '/diagnostics'
PERIOD = 1.0  # s of steady wall time
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # what the diagnostic aggregator subscribes with


class Health:
    """Publishes one DiagnosticArray now and one every PERIOD (poll); each part's figures are totals over the run, its
    level is from what changed since the array before."""

    def __init__(self, node):
        self.node = node
        self.publisher = node.create_publisher(DiagnosticArray, TOPIC, QOS)
        self.last = self._counts()
        self.sent = 0
        self.due = time.monotonic()
        self.poll()
        node.create_timer(PERIOD / 10, self.poll, clock=node.steady)

    def poll(self):
        """Publish if the period is over: called by a timer and after every step, so that a tick that takes
        several steps (catching up with the clock) does not hold the array back by its length."""
        now = time.monotonic()
        if now >= self.due:
            self.due = max(self.due + PERIOD, now + 0.5 * PERIOD)
            self.publish()

    def _counts(self):
        """The run's monotone counters, and the wall time they were read at."""
        n = self.node
        return {'wall': time.perf_counter(), 'steps': n.episodes.steps, 'seconds': n.episodes.seconds,
                'redone': n.steps_redone, 'rejected': n.counts['rejected'], 'late': n.notices['keyframe_late'],
                'unreachable': n.notices['keyframe_unreachable'], 'restarts': n.worker.restarts,
                'commands_rejected': n.commands['rejected'], 'camera_rejected': n.camera_poses['rejected']}

    def publish(self):
        """Never raises: a failure to report is logged, and the node goes on."""
        try:
            now = self._counts()
            change = {k: now[k] - self.last[k] for k in now}
            self.last = now
            parts = [self._simulation(change), self._keyframes(change), self._worker(change)]
            if self.node.sim.colliders is not None or self.node.views is not None and self.node.views.camera:
                parts.append(self._commands(change))
            parts.append(self._recording())
            msg = diagnostic_array(self.node.get_name(), parts, self.node.get_clock().now().to_msg())
            data = serialize_message(msg)
            self.publisher.publish(data)
            self.node.log.message(TOPIC, type_name(msg), data, self.node.outputs.time, QOS)
            self.sent += 1
        except Exception as exc:  # the health report must never stop the simulation
            self.node.get_logger().error(f'/diagnostics failed: {exc!r}', throttle_duration_sec=10.0)

    def _simulation(self, change):
        n = self.node
        made = change['seconds'] / change['wall'] if change['wall'] > 0 else 0.0
        behind = max(0.0, n.behind())
        values = {'episode': n.episodes.number, 'step': n.outputs.step, 'steps': n.episodes.steps,
                  'time': n.outputs.time, 'paused': n.paused, 'real_time_factor_asked': n.rtf,
                  'real_time_factor_made': made, 'behind_seconds': behind, 'substeps': n.substeps,
                  'steps_redone': n.steps_redone, 'particles': n.sim.model.count,
                  'bodies': len(n.sim.scene.bodies), 'bodies_spawned': len(n.spawner.spawned()),
                  'integrator': n.sim.scene.time.integrator,
                  'materials': ', '.join(f'{k}: {name}' for k, name in enumerate(n.sim.material_names))}
        if n.unstable is not None:
            return 'simulation', 'error', f'stopped: the health check failed ({n.unstable.get("effect")})', values
        if n.paused:
            return 'simulation', 'ok', f'paused at step {n.outputs.step} of episode {n.episodes.number}', values
        if n._was_behind or behind > 2 * n.sim.dt and change['steps'] > 0:
            return 'simulation', 'warn', (f'behind the clock: {made:.3f} of real time made, {n.rtf:g} asked, '
                                          f'{behind:.3f} s behind'), values
        if change['redone']:
            return 'simulation', 'warn', f"the health guard redid {change['redone']} step(s) with more substeps", values
        asked = 'as fast as possible' if n.rtf == 0 else f'{n.rtf:g} asked'
        return 'simulation', 'ok', f'running: {made:.3f} of real time made ({asked})', values

    def _keyframes(self, change):
        n = self.node
        ahead = n.sim.keyframes_ahead()
        values = {'loading': len(n.loading), 'ahead': len(ahead), 'accepted': n.counts['accepted'],
                  'rejected': n.counts['rejected'], 'reached': n.reached_count, 'late': n.notices['keyframe_late'],
                  'unreachable': n.notices['keyframe_unreachable']}
        news = [f'{change[k]} {k}' for k in ('rejected', 'late', 'unreachable') if change[k]]
        if news:
            return 'keyframes', 'warn', f"{', '.join(news)} since the last report (see ~/status)", values
        return 'keyframes', 'ok', f'{len(ahead)} ahead, {len(n.loading)} loading', values

    def _worker(self, change):
        n = self.node
        waiting = n._wait[0] if n._wait is not None else ''
        values = {'jobs': n.worker.pending(), 'restarts': n.worker.restarts, 'mesh_waits': n.mesh_waits,
                  'waiting_for': waiting, 'max_mesh_seconds': n.worker.seconds}
        if waiting:
            return 'mesh worker', 'warn', f'the step waits for keyframe {waiting!r}: its mesh is in the worker', values
        if change['restarts']:
            return 'mesh worker', 'warn', (f"restarted {change['restarts']} time(s): a job went over its time or "
                                           'memory (see ~/status)'), values
        return 'mesh worker', 'ok', f'{n.worker.pending()} job(s)', values

    def _commands(self, change):
        n = self.node
        values = {'collider_accepted': n.commands['accepted'], 'collider_rejected': n.commands['rejected'],
                  'camera_accepted': n.camera_poses['accepted'], 'camera_rejected': n.camera_poses['rejected']}
        refused = change['commands_rejected'] + change['camera_rejected']
        if refused:
            return 'commands', 'warn', f'{refused} pose(s) or twist(s) refused since the last report (see ~/status)', \
                values
        return 'commands', 'ok', f"{n.commands['accepted'] + n.camera_poses['accepted']} accepted", values

    def _recording(self):
        paths = {k: v for k, v in self.node.log.paths().items() if v}
        values = {**{f'{k}_path': v for k, v in paths.items()}, **self.node.log.sizes()}
        if not paths:
            return 'recording', 'ok', 'not recording', values
        return 'recording', 'ok', ', '.join(f'{k} {v}' for k, v in paths.items()), values
