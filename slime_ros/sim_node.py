"""sim_node: steps the slime solver and publishes it to ROS 2.

    ros2 run slime_ros sim_node [--ros-args --params-file config/sim_node.yaml]

Each tick of a steady-clock timer takes one solver step and publishes
`points` (PointCloud2), `/clock` (simulation time, so `use_sim_time` nodes
follow), `~/kinetic_energy` (Float64, J), `~/rms` (Float64, metres, to the
keyframe in force) and, when a keyframe starts, `~/keyframe_points`
(latched). With `record_mcap` / `record_rrd` the run goes to an MCAP log
(the very bytes published, and every keyframe marker received) and a rerun
file. Keyframes arrive as visualization_msgs/Marker (MESH_RESOURCE) on
`keyframes` (reliable + transient_local, so ones sent before the node starts
are kept); every accepted or rejected keyframe, the step rate, instability
warnings and a failed health check (which stops the node with exit code 1)
go to `~/status` as JSON strings. The node never dies of a bad message: it
logs the reason, says it on the status topic and keeps simulating."""
import json
import os
import sys
import time

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker

from slime_ros import messages
from slime_ros.outputs import LATCHED, STREAM, TOPICS, StepOutputs, message_class, type_name
from slime_ros.recording import COMPRESSION
from slime_ros.run_log import RunLog
from solver.health import UnstableError
from solver.keyframes.keyframe import METHODS, KeyframeError
from solver.scene import SceneError, load_scene
from solver.simulation import Simulation

SHARE = os.path.join(sys.prefix, 'share', 'slime_ros')
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def default_config(*parts):
    """A file under config/: the installed share directory first, else the source tree."""
    for base in (os.path.join(SHARE, 'config'), os.path.join(REPO, 'config')):
        path = os.path.join(base, *parts)
        if os.path.exists(path):
            return path
    return os.path.join(REPO, 'config', *parts)




def _describe(text, read_only=False, low=None, high=None, integer=False):
    d = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    return d


def parameters():
    """(name, default, descriptor) of every parameter; config/sim_node.yaml lists the same."""
    d = _describe
    return [
        ('scene', default_config('scenes', 'default.yaml'), d('scene file (YAML)', read_only=True)),
        ('topic', 'points', d('PointCloud2 topic of the slime', read_only=True)),
        ('keyframe_topic', 'keyframes', d('Marker topic keyframes arrive on', read_only=True)),
        ('frame_id', 'world', d('frame_id of everything published')),
        ('alpha', -1.0, d('equation 1 blend, 1 = fluid, 0 = elastic (-1: the scene value)', low=-1.0, high=1.0)),
        ('control_method', '', d(f"keyframe method: {', '.join(METHODS)} ('' = the scene's)")),
        ('control_beta', -1.0, d('blend beta, equation 3 (-1: the scene value)', low=-1.0, high=1.0)),
        ('control_speed', -1.0, d('direct speed k, m/s, equation 2 (-1: the scene value)', low=-1.0, high=100.0)),
        ('real_time_factor', 1.0, d('simulated seconds per wall second; 0 = as fast as possible', low=0.0,
                                    high=100.0)),
        ('max_steps', 0, d('stop after this many steps (0 = run until shut down)', low=0, high=10**9, integer=True)),
        ('allowed_mesh_roots', [default_config('meshes'), os.getcwd()],
         d('keyframe meshes are read only below these directories', read_only=True)),
        ('max_mesh_bytes', 50_000_000, d('largest keyframe mesh file, bytes', low=1, high=10**10, integer=True)),
        ('status_every', 50, d('publish a status line every this many steps', low=1, high=10**6, integer=True)),
        ('summary_path', '', d("write a JSON summary here at shutdown ('' = none)", read_only=True)),
        ('record_mcap', '', d("record every published topic and every keyframe marker received to this MCAP "
                              "file ('' = none)", read_only=True)),
        ('record_compression', 'zstd', d(f"MCAP chunk compression: {', '.join(COMPRESSION)}", read_only=True)),
        ('record_chunk_bytes', 1 << 20, d('MCAP chunk size (uncompressed bytes): a crash loses at most one chunk',
                                          read_only=True, low=1024, high=1 << 30, integer=True)),
        ('record_rrd', '', d("record the slime, keyframes, RMS and kinetic energy to this rerun .rrd file "
                             "('' = none)", read_only=True)),
    ]


class SimNode(Node):
    def __init__(self):
        super().__init__('slime_sim')
        for name, default, descriptor in parameters():
            self.declare_parameter(name, default, descriptor)
        try:
            self.sim = Simulation(load_scene(self.get_parameter('scene').value))
        except SceneError as exc:
            raise SystemExit(f'sim_node: {exc}') from None
        self._apply({name: self.get_parameter(name).value
                     for name in ('alpha', 'control_method', 'control_beta', 'control_speed')})
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.warm_up_seconds = self.sim.warm_up()
        names = {key: name for key, (name, _, _) in TOPICS.items()}
        names['points'] = self.get_parameter('topic').value
        self.pubs = {key: self.create_publisher(message_class(kind), names[key], LATCHED if latched else STREAM)
                     for key, (_, kind, latched) in TOPICS.items()}
        self.create_subscription(Marker, self.get_parameter('keyframe_topic').value, self._on_marker, LATCHED)
        compression = self.get_parameter('record_compression').value
        if compression not in COMPRESSION:
            raise SystemExit(f"sim_node: record_compression must be one of {', '.join(COMPRESSION)}, "
                             f"got {compression!r}")
        self.log = RunLog(self.get_parameter('record_mcap').value, self.get_parameter('record_rrd').value,
                          compression, self.get_parameter('record_chunk_bytes').value)
        self.outputs = StepOutputs(self.sim, self.get_parameter('frame_id').value)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = None
        self._schedule_timer()
        self._tick_started = time.perf_counter()
        self.started = None  # wall time of the first step
        self._warned = -10**9  # step of the last CFL warning
        self.rejected, self.accepted = [], []
        self.unstable = None  # the health report that stopped the node
        self.status('started', particles=self.sim.model.count, warm_up_seconds=self.warm_up_seconds,
                    effects=list(self.sim.effects))

    # -- parameters -------------------------------------------------------------------------------
    def _apply(self, values):
        """Apply parameter values to the simulation; raise ValueError with the reason if invalid."""
        if 'alpha' in values and values['alpha'] >= 0.0:
            self.sim.set_alpha(values['alpha'])
        control = {}
        if values.get('control_method'):
            if values['control_method'] not in METHODS:
                raise ValueError(f"control_method must be one of {', '.join(METHODS)}")
            control['method'] = values['control_method']
        if values.get('control_beta', -1.0) >= 0.0:
            control['beta'] = values['control_beta']
        if values.get('control_speed', -1.0) > 0.0:
            control['speed'] = values['control_speed']
        if control:
            self.sim.set_control(**control)

    def _on_set_parameters(self, params):
        values = {p.name: p.value for p in params}
        try:
            self._apply(values)
        except (ValueError, SceneError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if 'real_time_factor' in values:
            self._schedule_timer(values['real_time_factor'])
        return SetParametersResult(successful=True)

    def _schedule_timer(self, rtf=None):
        rtf = self.get_parameter('real_time_factor').value if rtf is None else rtf
        if self.timer is not None:
            self.destroy_timer(self.timer)
        period = self.sim.dt / rtf if rtf > 0 else 0.0
        self.timer = self.create_timer(period, self._tick, clock=self.steady)

    # -- input ------------------------------------------------------------------------------------
    def _on_marker(self, marker):
        self.log.message('/' + self.get_parameter('keyframe_topic').value.lstrip('/'), type_name(marker),
                         serialize_message(marker), self.sim.time, latched=True)
        try:
            action, arg = messages.marker_to_request(marker, self.get_parameter('allowed_mesh_roots').value,
                                                     self.sim.dt, self.get_parameter('max_mesh_bytes').value)
            if action == 'clear':
                self.sim.clear_keyframes()
            elif action == 'delete':
                self.sim.remove_keyframe(arg)
            else:
                info = self.sim.add_keyframe(arg)
                self.accepted.append(arg.id)
                self.status('keyframe_accepted', id=arg.id, target_time=arg.target_time(self.sim.dt),
                            volume_ratio=info['volume_ratio'])
                return
            self.status(f'keyframe_{action}', id=arg)
        except KeyframeError as exc:
            self._reject(marker, str(exc))
        except Exception as exc:  # a bad message must never stop the simulation
            self.get_logger().error(f'keyframe {marker.ns}/{marker.id} failed unexpectedly: {exc!r}')
            self._reject(marker, f'keyframe {marker.ns}/{marker.id!r} could not be used: {exc!r}')

    def _reject(self, marker, reason):
        self.rejected.append(reason)
        self.get_logger().warning(f'keyframe rejected: {reason}')
        self.status('keyframe_rejected', id=f'{marker.ns}/{marker.id}', reason=reason)

    # -- output -----------------------------------------------------------------------------------
    def send(self, key, msg):
        """Publish, and record the very bytes published (stamped with simulation time)."""
        data = serialize_message(msg)
        publisher = self.pubs[key]
        publisher.publish(data)
        self.log.message(publisher.topic_name, type_name(msg), data, self.sim.time, TOPICS[key][2])

    def status(self, event, **fields):
        self.send('status', self.outputs.status(event, **fields))

    def _tick(self):
        if self.started is None:
            self.started = time.perf_counter()
        try:
            frame = self.sim.step()
        except UnstableError as exc:
            self.unstable = exc.report
            self.status('unstable', reason=f'{exc}; stopping', report=exc.report)
            self.get_logger().error(f'unstable at {exc}; stopping')
            self.pubs['status'].wait_for_all_acked(Duration(seconds=2.0))  # the last word reaches who listens
            self._stop(1)
        self.outputs.frame_id = self.get_parameter('frame_id').value
        started = self.outputs.keyframe_started()
        for key, msg in self.outputs.messages(frame, started):
            self.send(key, msg)
        self.log.step(self.sim, frame, started, self.outputs.kinetic_energy)
        every = self.get_parameter('status_every').value
        cfl = float(frame.fields['speed'].max()) * self.sim.dt / self.sim.model.spacing
        if cfl > 0.5 and frame.step - self._warned >= every:
            self._warned = frame.step
            self.status('warning', reason=f'CFL number {cfl:.2f} > 0.5: particles move over half a spacing per '
                        'step; the run may blow up (lower time.dt, or set time.cfl)')
        if frame.step % every == 0:
            now = time.perf_counter()
            self.status('running', steps_per_second=every / (now - self._tick_started),
                        max_speed=float(frame.fields['speed'].max()), **frame.metrics)
            self._tick_started = now
        limit = self.get_parameter('max_steps').value
        if limit and frame.step >= limit:
            self._stop()

    def _stop(self, code=0):
        self.timer.cancel()
        raise SystemExit(code)

    def summary(self):
        control = self.sim.control
        wall = time.perf_counter() - self.started if self.started is not None else 0.0
        return {'steps': self.sim.step_index, 'simulated_seconds': self.sim.time, 'wall_seconds': wall,
                'simulated_seconds_per_wall_second': self.sim.time / wall if wall > 0 else None,
                'particles': self.sim.model.count, 'warm_up_seconds': self.warm_up_seconds,
                'keyframes_accepted': self.accepted, 'keyframes_rejected': self.rejected,
                'keyframes_reached': control.reached if control is not None else [],
                'recording': self.log.paths(), 'unstable': self.unstable, 'steps_redone': self.sim.retries}


def report(summary, path):
    """Print the closing summary; write it as JSON to `path` unless that is ''."""
    rate = summary['simulated_seconds_per_wall_second']
    print(f"sim_node: {summary['steps']} steps of {summary['particles']} particles, "
          f"{summary['simulated_seconds']:.3f} s simulated"
          + (f', {rate:.3f} simulated s per wall s' if rate else ''), flush=True)
    for hit in summary['keyframes_reached']:
        print(f"  keyframe {hit['keyframe']!r} at step {hit['step']}: RMS {hit['rms_spacings']:.2f} spacings, "
              f"Chamfer {hit['chamfer_spacings']:.2f} spacings", flush=True)
    if summary['keyframes_rejected']:
        print(f"  {len(summary['keyframes_rejected'])} keyframe(s) rejected (see ~/status)", flush=True)
    for kind, file in summary['recording'].items():
        if file:
            print(f"  {kind}: {file}", flush=True)
    if path:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, 'w', encoding='utf-8') as f:
            json.dump(summary, f, indent=2)
        print(f'  summary: {path}', flush=True)


def main(args=None):
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = SimNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise  # a real failure; a publish that raced a SIGINT/SIGTERM shutdown is not
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 1
        if not isinstance(stop.code, int):
            print(stop.code, file=sys.stderr)
    finally:
        if node is not None:
            if getattr(node, 'log', None) is not None:
                node.log.finish()
            report(node.summary(), node.get_parameter('summary_path').value)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
