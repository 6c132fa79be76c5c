"""sim_node: steps the slime solver and publishes it to ROS 2.

    ros2 run slime_ros sim_node [--ros-args --params-file config/sim_node.yaml]

Each tick of a steady-clock timer (every dt / real_time_factor) takes one
solver step, or up to CATCH_UP while the run lags the clock it was asked to
keep (the status says by how much, and warns past 2 steps), and publishes
`points` (PointCloud2), `/clock` (simulation time, so `use_sim_time` nodes
follow), `~/kinetic_energy` (Float64, J), `~/rms` (Float64, metres, to the
keyframe in force) and, when a keyframe starts, `~/keyframe_points`
(latched). With `record_mcap` / `record_rrd` the run goes to an MCAP log
(the very bytes published, and every keyframe marker received) and a rerun
file. Keyframes arrive as visualization_msgs/Marker (MESH_RESOURCE) on
`keyframes` (reliable + transient_local, so ones sent before the node starts
are kept); every accepted or rejected keyframe, the step rate, instability
warnings, late and unreachable keyframes and a failed health check go to
`~/status` as JSON strings. A scene's colliders follow the
geometry_msgs/PoseStamped (and TwistStamped) other nodes send on
`colliders/<name>/pose` (`/twist`; `collider_pose_topic`), in the node's
frame_id: a bad one is refused with a reason on `~/status` and the collider
stays as it was; each step publishes `~/colliders` (MarkerArray) and
`~/colliders/<name>/wrench` (WrenchStamped: what the slime puts on it). A failure the keyframe control caused releases
that keyframe (a warning and keyframe_released say so) and the node goes on;
only the physics of the scene itself failing stops it, with exit code 1. The
node never dies of a bad message, nor of a demanding one: it logs the reason,
says it on the status topic and keeps simulating.

Other programs drive it as an environment (slime_ros.ros.episodes): `~/reset`, `~/pause` and `~/step`
(std_srvs); `~/spawn` adds and removes bodies by Marker (slime_ros.ros.spawner); its health goes to
`/diagnostics` about once a second (slime_ros.ros.diagnostics).

Keyframes from other nodes are untrusted: the marker callback only checks the
message and hands the mesh to a worker process (solver.keyframes.worker),
which loads and samples it within a time and memory limit and later pairs
the body with it; the step never waits for a mesh. Every marker gets a
verdict on `~/status`; at most `max_keyframes` are ahead (scheduled, not yet
reached) or loading."""
import json
import os
import sys
import time
import weakref
from collections import Counter, deque
from dataclasses import replace

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker

from slime_ros.logs.mcap_settings import CHUNK_BYTES, COMPRESSIONS, MIN_CHUNK_BYTES
from slime_ros.logs.run_log import RunLog
from slime_ros.topics import collider_messages, messages
from slime_ros.topics.outputs import (LATCHED, NODE_NAME, STREAM, TOPICS, StepOutputs, message_class, topic_table,
                                      type_name, view_keys)
from slime_ros.ros import allocator
from slime_ros.ros.diagnostics import Health
from slime_ros.ros.episodes import Episodes
from slime_ros.ros.spawner import Spawner
from slime_ros.ros.setup_status import StatusProgress
from solver import footprint
from solver.footprint import parse_bytes
from solver.frame import KeyframeReached, Notice, describe_reached
from solver.health import UnstableError
from solver.keyframes import deadline
from solver.keyframes.keyframe import CONTROL, KeyframeError, check, passed
from solver.keyframes.worker import TICK, WAIT_FACTOR, MeshWorker, stat_fields
from solver.quality import PRESETS
from solver.scene import TOP, SceneError, load_scene
from solver.schema import check_field
from solver.simulation import Simulation
from solver.spawn import SpawnError
from solver.surface.settings import scene_surface_rate
from solver.threads import Tuner

# parameters that are scene keys: -1 (or '' for the method) means the scene's value, else the key's range
SCENE_KEYS = {'alpha': TOP.keys['alpha'], 'control_method': CONTROL.keys['method'],
              'control_beta': CONTROL.keys['beta'], 'control_speed': CONTROL.keys['speed'],
              'control_liveliness': CONTROL.keys['liveliness']}
SCENE_VALUED = tuple(SCENE_KEYS)
MIN_RTF = 1e-3             # slower than this, a step would wait longer than half an hour at dt = 2 s
WAIT_SLICE = 0.05          # s the executor blocks at a time while the step waits for the mesh worker
CATCH_UP = 4               # most steps one timer tick takes to catch up with the clock (markers wait no longer)
BEHIND_STEPS = 2           # a warning once the simulation lags the clock real_time_factor asks for by this many steps
                           # at two statuses in a row (a start-up hiccup the catch-up takes back is no warning)
HISTORY = 100              # accepted / rejected / reached keyframes kept for the summary (the counts are kept whole)
# never admitted as mesh roots, whatever the parameter says: these directories and their ancestors
# (a package installed below /usr or a workspace below /root is fine), and anything inside the sealed ones
SYSTEM_DIRS = ('/bin', '/boot', '/dev', '/etc', '/lib', '/proc', '/root', '/run', '/sbin', '/sys', '/usr', '/var')
SEALED_DIRS = ('/boot', '/dev', '/etc', '/proc', '/sys')

SHARE = os.path.join(sys.prefix, 'share', 'slime_ros')
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # REPO/slime_ros/ros/node.py


def _package_share():
    """The package's share directory as the ament index knows it (a colcon install), or None."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        return get_package_share_directory('slime_ros')
    except (ImportError, PackageNotFoundError, ValueError, OSError):  # OSError: no AMENT_PREFIX_PATH
        return None


def default_config(*parts):
    """A file under config/: the installed share directory first, else the source tree."""
    shares = [s for s in (_package_share(), SHARE) if s]
    for base in [os.path.join(s, 'config') for s in shares] + [os.path.join(REPO, 'config')]:
        path = os.path.join(base, *parts)
        if os.path.exists(path):
            return path
    return os.path.join(REPO, 'config', *parts)


class StartupError(ValueError):
    """A start-up value the node cannot run with; main prints it as one line and exits 2."""


def _describe(text, read_only=False, low=None, high=None, integer=False):
    d = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    return d


def _scene_key(name, what):
    """The descriptor of a parameter that stands for a scene key: its range from the scene's schema."""
    field = SCENE_KEYS[name]
    if field.kind == 'choice':
        return _describe(f"{what}: {', '.join(field.choices)} ('' = the scene's)")
    return _describe(f"{what}; -1: the scene value (else {field.describe_range()})", low=-1.0, high=field.high)


def parameters():
    """(name, default, descriptor) of every parameter; config/sim_node.yaml lists the same."""
    d = _describe
    return [
        ('scene', default_config('scenes', 'default.yaml'), d('scene file (YAML)', read_only=True)),
        ('quality', '', d(f"the scene's quality preset in place of its own: {', '.join(PRESETS)} ('' = the "
                          "scene's)", read_only=True)),
        ('topic', 'points', d('PointCloud2 topic of the slime', read_only=True)),
        ('keyframe_topic', 'keyframes', d('Marker topic keyframes arrive on', read_only=True)),
        ('frame_id', 'world', d('frame_id of everything published')),
        ('publish_rate', 0.0, d('clouds per simulated second, published and recorded (the first step of each '
                                '1 / rate); the solver keeps its own step, every other topic every step; '
                                '0 = a cloud every step', low=0.0, high=10000.0)),
        ('alpha', -1.0, _scene_key('alpha', 'equation 1 blend, 1 = fluid, 0 = elastic')),
        ('control_method', '', _scene_key('control_method', 'keyframe method')),
        ('control_beta', -1.0, _scene_key('control_beta', 'blend beta, equation 3')),
        ('control_speed', -1.0, _scene_key('control_speed', 'direct speed k, m/s, equation 2')),
        ('control_liveliness', -1.0, _scene_key('control_liveliness', 'arrival: 0 exact and at rest, 1 equation 4 '
                                                'alone (the slime\'s own motion kept between)')),
        ('real_time_factor', 1.0, d(f'simulated seconds per wall second; 0 = as fast as possible, else at least '
                                    f'{MIN_RTF:g}', low=0.0, high=100.0)),
        ('max_steps', 0, d('stop after this many steps (0 = run until shut down)', low=0, high=10**9, integer=True)),
        ('allowed_mesh_roots', [default_config('meshes')],
         d("keyframe meshes (and the files they reference) are read only below these directories; '.' is the "
           'working directory at start; system directories are refused', read_only=True)),
        ('max_mesh_bytes', 50_000_000, d('largest keyframe mesh, bytes, counting every file it references',
                                         low=1, high=10**10, integer=True)),
        ('max_mesh_seconds', 30.0, d('CPU time a keyframe mesh may take to load and sample (or pair) in the '
                                     f'worker, s; a job that waited {WAIT_FACTOR} times that for the CPU is '
                                     "refused for the machine's load", low=0.1, high=3600.0)),
        ('wait_for_meshes', True, d('the step waits for a keyframe whose mesh or pairing is still in the worker '
                                    'as its target time comes near (under half the time it was sent ahead '
                                    'left), at most max_mesh_seconds of wall time: on a loaded machine the run '
                                    'slows rather than refuses the keyframe; false: it is refused')),
        ('max_mesh_memory_mb', 1024, d('memory the mesh worker may take beyond its own, MiB', read_only=True,
                                       low=64, high=65536, integer=True)),
        ('max_keyframes', 32, d('keyframes ahead (scheduled and not yet reached) or loading at once; more are '
                                'rejected', low=1, high=1000,
                                integer=True)),
        ('keyframe_queue_depth', 1000, d('markers the keyframe subscription holds before the node takes them',
                                         read_only=True, low=1, high=100000, integer=True)),
        ('collider_pose_topic', 'colliders/{name}/pose',
         d("PoseStamped topic each collider follows ({name}: the collider's name in the scene)", read_only=True)),
        ('collider_twist_topic', 'colliders/{name}/twist',
         d('TwistStamped topic each collider moves at until its next pose or twist', read_only=True)),
        ('surface_rate', -1.0, d("surfaces of the slime per simulated second on ~/surface (Marker TRIANGLE_LIST), "
                                 "recorded; -1: the scene's surface.rate (0 without a surface block); 0: off; "
                                 "above 0 in a scene without surface or camera block only from the start",
                                 low=-1.0, high=1000.0)),
        ('camera_file', '', d("a camera file (config/cameras/*.yaml: pose, intrinsics, rate, noise) that gives the "
                              "node a depth camera ('' = the scene's camera block, if it has one)", read_only=True)),
        ('camera_pose_topic', 'camera/pose', d("PoseStamped topic that moves the scene's depth camera (its "
                                               'optical frame, in frame_id)', read_only=True)),
        ('max_memory', '', d("refuse a scene whose estimated memory is over this (e.g. 8G, 500M; '' = the memory "
                             'the machine has available at start)', read_only=True)),
        ('status_every', 50, d('publish a status line every this many steps', low=1, high=10**6, integer=True)),
        ('summary_path', '', d("write a JSON summary here at shutdown ('' = none)", read_only=True)),
        ('record_mcap', '', d("record every published topic and every keyframe marker received to this MCAP "
                              "file ('' = none)", read_only=True)),
        ('record_compression', COMPRESSIONS[0], d(f"MCAP chunk compression: {', '.join(COMPRESSIONS)}",
                                                  read_only=True)),
        ('record_chunk_bytes', CHUNK_BYTES, d('MCAP chunk size (uncompressed bytes): a crash loses at most one chunk',
                                              read_only=True, low=MIN_CHUNK_BYTES, high=1 << 30, integer=True)),
        ('record_rrd', '', d("record the slime, keyframes, RMS and kinetic energy to this rerun .rrd file "
                             "('' = none)", read_only=True)),
    ]


def _resolve_roots(roots):
    """Real paths of the mesh roots, '.' being the working directory now; StartupError for a system one."""
    resolved = []
    for root in roots:
        real = os.path.realpath(root)
        if not os.path.isdir(real):
            raise StartupError(f'allowed_mesh_roots: {root!r} is not a directory')
        holds_system = real == '/' or any(os.path.commonpath([real, d]) == real for d in SYSTEM_DIRS)
        inside_system = any(os.path.commonpath([real, d]) == d for d in SEALED_DIRS)
        if holds_system or inside_system:
            raise StartupError(f'allowed_mesh_roots: {root!r} resolves to {real!r}, a system directory (or one '
                               'holding them); give a directory of meshes')
        resolved.append(real)
    return resolved


class SimNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        for name, default, descriptor in parameters():
            self.declare_parameter(name, default, descriptor)
        name, kind, qos = TOPICS['status']  # before the build: its long parts are told on it (setup_status)
        self.status_publisher = self.create_publisher(message_class(kind), name, qos)
        try:
            scene = load_scene(self.get_parameter('scene').value, self.get_parameter('quality').value or None)
            self.footprint = self._estimate(scene)
            self.sim = Simulation(scene, StatusProgress(self.status_publisher))
            self.views = self._views(scene, self.get_parameter('surface_rate').value,
                                     self.get_parameter('camera_file').value)
        except SceneError as exc:
            raise StartupError(str(exc)) from None
        except KeyframeError as exc:  # a scene keyframe these bodies cannot take (its volume, its mesh)
            raise StartupError(f'{scene.source}: {exc}') from None
        self._scene_control = self.sim.control_settings()
        self.timer = self.worker = self.log = None
        self.roots = _resolve_roots(self.get_parameter('allowed_mesh_roots').value)
        compression = self.get_parameter('record_compression').value
        if compression not in COMPRESSIONS:
            raise StartupError(f"record_compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        try:
            changes = self._check(self._given())
        except (ValueError, SceneError) as exc:
            raise StartupError(f'{exc} (at start-up)') from None
        self._apply(changes)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.loading = {}  # keyframe id -> (Keyframe, worker job, simulation time sent) while its mesh is sampled
        self._wait = None  # (keyframe id, worker job, wall time) while the step waits for that job
        self._waited_enough = weakref.WeakSet()  # jobs the step waited max_mesh_seconds for, and waits no more
        self.worker = MeshWorker(self.get_parameter('max_mesh_seconds').value,
                                 self.get_parameter('max_mesh_memory_mb').value << 20).start()
        self.sim.control_pairing(self.worker.pair)
        self.tuner = Tuner()
        self.warm_up_seconds = self.sim.warm_up()
        self.prepare_seconds = self.sim.prepare()  # before the clock: the first step does not start behind
        self.sim.keep_start()  # what ~/reset goes back to
        shapes = self.sim.colliders.describe() if self.sim.colliders is not None else ()
        camera = self.views.camera if self.views is not None else None
        views = view_keys(self.views is not None, camera)  # ~/surface whenever there are views: the rate is live
        table = topic_table([c['name'] for c in shapes], views)
        names = {key: name for key, (name, _, _) in table.items()}
        names['points'] = self.get_parameter('topic').value
        self.pubs = {key: self.status_publisher if key == 'status' else
                     self.create_publisher(message_class(kind), names[key], qos) for key, (_, kind, qos) in table.items()}
        inbox = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.get_parameter('keyframe_queue_depth').value,
                           reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(Marker, self.get_parameter('keyframe_topic').value, self._on_marker, inbox)
        self.spawner = Spawner(self, inbox)
        self.log = RunLog(self.get_parameter('record_mcap').value, self.get_parameter('record_rrd').value,
                          compression, self.get_parameter('record_chunk_bytes').value,
                          radius=0.5 * self.sim.model.spacing,
                          topics={key: pub.topic_name for key, pub in self.pubs.items()}, colliders=shapes,
                          views=views, layout=view_keys(self.views is not None and self.views.surface_rate > 0, camera))
        self.outputs = StepOutputs(self.get_parameter('frame_id').value, colliders=shapes)
        self.commands = {'accepted': 0, 'rejected': 0}  # collider poses and twists
        self.commands_rejected = deque(maxlen=HISTORY)
        self.refused_at = {}  # 'collider <name>' or 'camera' -> the step of its last *_rejected status
        self.camera_poses = {'accepted': 0, 'rejected': 0}
        self._subscribe_colliders(shapes)
        if self.views is not None and self.views.camera is not None:
            from geometry_msgs.msg import PoseStamped
            topic = self.get_parameter('camera_pose_topic').value
            self.create_subscription(PoseStamped, topic, lambda msg, t=self.resolve_topic_name(topic):
                                     self._on_camera_pose(t, msg), STREAM)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.paused = False  # ~/pause
        self._schedule_timer()
        self.create_timer(0.02, self._collect_meshes, clock=self.steady)
        self.create_timer(allocator.TRIM_EVERY, allocator.trim, clock=self.steady)
        self._tick_started = time.perf_counter()
        self.started = None  # wall time of the first step
        self.first_cloud_seconds = None  # since the process started: imports, build, warm-up, the first step
        self.reached, self.steps_redone = deque(maxlen=HISTORY), 0  # from the frames' events (the last ones)
        self.reached_count = 0
        self.seconds = {'step': 0.0, 'views': 0.0, 'output': 0.0, 'mesh_waits': 0.0}  # wall time in the solver, the
        # surface and camera, publishing and recording, and waiting for the mesh worker
        self.mesh_waits = 0
        self.rejected, self.accepted = deque(maxlen=HISTORY), deque(maxlen=HISTORY)
        self.counts = {'accepted': 0, 'rejected': 0}
        self.unstable = None  # the health report that stopped the node
        self.notices = Counter()  # the frames' notices by kind (keyframe_late, keyframe_unreachable, warning ...)
        self.substeps = 0  # of the last step
        self.episodes = Episodes(self)
        self.status('started', particles=self.sim.model.count, warm_up_seconds=self.warm_up_seconds,
                    prepare_seconds=self.prepare_seconds, quality=self.sim.scene.quality,
                    integrator=self.sim.scene.time.integrator, effects=self.sim.effect_names(),
                    allowed_mesh_roots=self.roots, estimate=self.footprint.summary())
        self.health = Health(self)  # publishes the first /diagnostics now, then once a second

    # -- parameters -------------------------------------------------------------------------------
    def _given(self):
        """Every parameter's value, but those that stand for a scene key and say 'the scene's' (-1 or '')."""
        given = {name: self.get_parameter(name).value for name, _, _ in parameters()}
        return {k: v for k, v in given.items() if v not in (-1.0, '') or k not in SCENE_VALUED}

    def _estimate(self, scene):
        """The scene's footprint (told in the started status, not logged: a start-up refused for another value
        stays one line); TooBig (a SceneError) over max_memory or the memory available."""
        text = self.get_parameter('max_memory').value
        try:
            limit = parse_bytes(text) if text else None
        except ValueError as exc:
            raise StartupError(f'max_memory: {exc}') from None
        fp = footprint.estimate(scene, start_kept=True)  # ~/reset keeps a copy of the first state
        footprint.check(fp, scene, limit, way_out='raise the max_memory parameter')
        return fp

    def _views(self, scene, rate, camera_file):
        """The scene's surface and camera (solver.surface.views; the camera of camera_file if given), or None
        when there is neither and no surface rate is asked: nothing of them is imported then."""
        if not (scene.surface is not None or scene.camera is not None or rate > 0.0 or camera_file):
            return None
        from solver.surface.views import Views
        return Views(scene, self.sim.model, None if rate < 0.0 else rate, camera_file or None)

    def _check(self, values):
        """The changes `values` ask for, all checked; ValueError with the reason if any is invalid.

        -1 (or '' for the method) means the scene's value; alpha None restores the scene's blend."""
        changes, control = {}, {}
        if 'alpha' in values:
            changes['alpha'] = _scene_value('alpha', values['alpha'])
            self.sim.check_alpha(changes['alpha'])
        for name in ('control_method', 'control_beta', 'control_speed', 'control_liveliness'):
            if name in values:
                key = name[len('control_'):]
                value = _scene_value(name, values[name])
                control[key] = self._scene_control[key] if value is None else value
        if control:
            self.sim.check_control(**control)
            changes['control'] = control
        if 'real_time_factor' in values:
            rtf = values['real_time_factor']
            if rtf != 0.0 and not MIN_RTF <= rtf <= 100.0:
                raise ValueError(f'real_time_factor must be 0 (as fast as possible) or in [{MIN_RTF:g}, 100], '
                                 f'got {rtf:g}')
            changes['real_time_factor'] = rtf
        if 'max_mesh_seconds' in values:
            changes['max_mesh_seconds'] = values['max_mesh_seconds']
        if 'surface_rate' in values:
            rate = values['surface_rate']
            if self.views is None and rate > 0.0:
                raise ValueError(f'surface_rate {rate:g}: the node started without a surface (its scene has no surface '
                                 'or camera block and surface_rate was not above 0 at start); start it with '
                                 'surface_rate > 0, or give the scene a surface block')
            changes['surface_rate'] = rate if rate >= 0.0 else scene_surface_rate(self.sim.scene, 0.0)
        return changes

    def _apply(self, changes):
        """Apply checked changes (nothing in them can fail any more)."""
        if 'alpha' in changes:
            self.sim.set_alpha(changes['alpha'])
        if 'control' in changes and changes['control'] != self.sim.control_settings(list(changes['control'])):
            self.sim.set_control(**changes['control'])
        if 'real_time_factor' in changes and self.timer is not None:
            self._schedule_timer(changes['real_time_factor'])
        if 'max_mesh_seconds' in changes and self.worker is not None:
            self.worker.seconds = changes['max_mesh_seconds']
        if 'surface_rate' in changes and self.views is not None:
            self.views.surface_rate = changes['surface_rate']

    def _on_set_parameters(self, params):
        try:
            changes = self._check({p.name: p.value for p in params})
        except (ValueError, SceneError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._apply(changes)
        return SetParametersResult(successful=True)

    def _schedule_timer(self, rtf=None):
        """Step every dt / rtf of steady wall time, from now: the schedule is anchored again."""
        self.rtf = self.get_parameter('real_time_factor').value if rtf is None else rtf
        if self.timer is not None:
            self.destroy_timer(self.timer)
        self._anchor = None  # (wall, simulated) time the schedule counts from, set by the next tick
        self._was_behind = False  # at the last running status
        period = self.sim.dt / self.rtf if self.rtf > 0 else 0.0
        self.timer = self.create_timer(period, self._tick, clock=self.steady)
        if self.paused:
            self.timer.cancel()  # ~/pause false starts it

    def behind(self):
        """Simulated seconds the run lags the clock real_time_factor asks for (0 when as fast as possible)."""
        if self.rtf == 0 or self._anchor is None:
            return 0.0
        wall, simulated = self._anchor
        return (time.perf_counter() - wall) * self.rtf - (self.outputs.time - simulated)

    # -- input ------------------------------------------------------------------------------------
    def _on_marker(self, marker):
        """Check a marker and hand its mesh to the worker; never waits for a mesh, never raises."""
        tag = _tag(marker)
        try:
            messages.check_size(marker)  # before anything is copied: an over-long marker is not recorded either
            self.log.message('/' + self.get_parameter('keyframe_topic').value.lstrip('/'), type_name(marker),
                             serialize_message(marker), self.outputs.time, LATCHED)
            action, arg = messages.marker_to_request(marker, self.roots, self.sim.dt,
                                                     self.get_parameter('max_mesh_bytes').value, self.spawner.body_index)
            if action == 'clear':  # arg: the namespace cleared, or None: every keyframe
                inside = (lambda kf_id: True) if arg is None else (lambda kf_id: kf_id.startswith(f'{arg}/'))
                for kf_id in [k for k in self.loading if inside(k)]:
                    self._drop_loading(kf_id, 'cleared (DELETEALL) before its mesh was loaded')
                if arg is None:
                    self.sim.clear_keyframes()
                else:
                    for kf_id in sorted(k for k in self.sim.keyframe_ids() if inside(k)):
                        self.sim.remove_keyframe(kf_id)
            elif action == 'delete':
                if arg in self.loading:
                    self._drop_loading(arg, 'deleted before its mesh was loaded')
                else:
                    self.sim.remove_keyframe(arg)
            else:
                self._load(arg)
                return
            self.status(f'keyframe_{action}', id=arg)
        except KeyframeError as exc:
            self._reject(tag, str(exc))
        except Exception as exc:  # a bad message must never stop the simulation
            self.get_logger().error(f'keyframe {tag} failed unexpectedly: {exc!r}')
            self._reject(tag, f'keyframe {tag} could not be used: {exc!r}')

    def _subscribe_colliders(self, shapes):
        from geometry_msgs.msg import PoseStamped, TwistStamped
        for kind, cls, parameter in (('pose', PoseStamped, 'collider_pose_topic'),
                                     ('twist', TwistStamped, 'collider_twist_topic')):
            pattern = self.get_parameter(parameter).value
            if len(shapes) > 1 and '{name}' not in pattern:
                raise StartupError(f'{parameter} {pattern!r} has no {{name}}: the scene\'s {len(shapes)} colliders '
                                   'would all follow one topic; put {name} where the collider\'s name goes')
            for shape in shapes:
                topic = pattern.replace('{name}', shape['name'])
                self.create_subscription(cls, topic, lambda msg, n=shape['name'], k=kind, t=self.resolve_topic_name(
                    topic): self._on_command(n, k, t, msg), STREAM)

    def _on_command(self, name, kind, topic, msg):
        """A pose or twist for collider `name`: recorded, checked, and used from the next step, or refused with
        a reason on ~/status (the collider stays as it was); never raises."""
        try:
            self.log.message(topic, type_name(msg), serialize_message(msg),
                             self.outputs.time, STREAM)
            frame_id = self.get_parameter('frame_id').value
            if kind == 'pose':
                self.sim.colliders.command_pose(name, *collider_messages.pose_command(msg, frame_id))
            else:
                self.sim.colliders.command_twist(name, *collider_messages.twist_command(msg, frame_id))
            self.commands['accepted'] += 1
        except ValueError as exc:  # ColliderError, CommandError: the message's own fault
            self._refuse_command(name, kind, str(exc))
        except Exception as exc:  # a bad message must never stop the simulation
            self.get_logger().error(f'collider {name!r} {kind} failed unexpectedly: {exc!r}')
            self._refuse_command(name, kind, f'could not be used: {exc!r}')

    def _on_camera_pose(self, topic, msg):
        """A new pose for the depth camera: recorded, and used from the next image, or refused with a reason on
        ~/status (camera_rejected, throttled as collider refusals are; the camera stays where it was); never
        raises."""
        try:
            self.log.message(topic, type_name(msg), serialize_message(msg), self.outputs.time, STREAM)
            self.views.camera.command_pose(*collider_messages.pose_command(msg, self.get_parameter('frame_id').value))
            self.camera_poses['accepted'] += 1
        except ValueError as exc:  # CameraError, CommandError
            self._refuse('camera', str(exc), 'camera_rejected', self.camera_poses)
        except Exception as exc:  # a bad message must never stop the simulation
            self.get_logger().error(f'camera pose failed unexpectedly: {exc!r}')
            self._refuse('camera', f'could not be used: {exc!r}', 'camera_rejected', self.camera_poses)

    def _refuse_command(self, name, kind, reason):
        self._refuse(f'collider {name}', reason, 'collider_rejected', self.commands, collider=name, kind=kind)

    def _refuse(self, key, reason, event, counts, **fields):
        """Count and keep the reason; ~/status gets the first refusal of each collider (or the camera) in each
        `status_every` steps (a client streaming bad poses must not flood its history: the rest are in the
        running status's counts and the summary's last reasons)."""
        counts['rejected'] += 1
        self.commands_rejected.append(reason)
        self.get_logger().warning(f'{key}: refused: {reason}', throttle_duration_sec=0.1)
        last = self.refused_at.get(key)
        if last is None or self.episodes.steps - last >= self.get_parameter('status_every').value:
            self.refused_at[key] = self.episodes.steps
            self.status(event, reason=reason, **fields)

    def _load(self, kf):
        check(kf, self.outputs.time, self.sim.dt)
        self.sim.check_keyframe_body(kf.body)  # before its mesh is read: refused at once
        if kf.id in self.loading:
            self._drop_loading(kf.id, 'replaced by a newer marker with the same id before its mesh was loaded')
        busy = len(self.loading) + len(self.sim.keyframes_ahead() - {kf.id})  # the ones reached count no more
        limit = self.get_parameter('max_keyframes').value
        if busy >= limit:
            raise KeyframeError(f'keyframe {kf.id!r}: too many pending keyframes ({busy} ahead or loading, '
                                f'max_keyframes = {limit}); wait for verdicts, delete some or raise max_keyframes')
        limits = replace(self.sim.keyframe_limits(), max_bytes=self.get_parameter('max_mesh_bytes').value,
                         roots=tuple(self.roots))
        job = self.worker.sample(kf, self.sim.keyframe_count(kf.body), self.sim.model.spacing, limits)
        self.loading[kf.id] = (kf, job, self.outputs.time)
        self.status('keyframe_loading', id=kf.id, target_time=kf.target_time(self.sim.dt))

    def _drop_loading(self, kf_id, reason):
        kf, job, _ = self.loading.pop(kf_id)
        self.worker.cancel(job)
        self._reject(kf_id, f'keyframe {kf_id!r}: {reason}')

    def _collect_meshes(self):
        """Schedule the keyframes whose meshes the worker has sampled; reject the ones it could not."""
        self.worker.poll()
        self.spawner.collect()
        for kf_id, (kf, job, _) in list(self.loading.items()):
            if passed(kf, self.outputs.time, self.sim.dt):  # done too late, or still at work: no use any more
                self._drop_loading(kf_id, f'its target time {kf.target_time(self.sim.dt):.6g} s passed while its mesh was in the worker '
                                          f'({job.figures()}); send it with a later time, or when the machine is '
                                          'less busy')
                continue
            if not job.done():
                continue
            del self.loading[kf_id]
            if self._wait is not None and self._wait[1] is job:
                self._end_wait()  # the step waited for it: counted now, even if the node stops before the next step
            try:
                sampled = job.result()
            except KeyframeError as exc:  # the worker's reasons are about the mesh: name the keyframe
                self._reject(kf_id, f'keyframe {kf_id!r}: {exc}')
                continue
            try:
                info = self.sim.add_keyframe(kf, sampled)
            except KeyframeError as exc:  # the schedule's reasons name it already
                self._reject(kf_id, str(exc))
                continue
            self.accepted.append(kf_id)
            self.counts['accepted'] += 1
            self.status('keyframe_accepted', id=kf_id, target_time=kf.target_time(self.sim.dt),
                        volume_ratio=info['volume_ratio'])

    def _reject(self, tag, reason):
        self.rejected.append(reason)
        self.counts['rejected'] += 1
        # at most ten lines a second: a flood of bad markers must not flood (or, through a full pipe, stall) the log
        self.get_logger().warning(f'keyframe rejected: {reason}', throttle_duration_sec=0.1)
        self.status('keyframe_rejected', id=tag, reason=reason)

    # -- output -----------------------------------------------------------------------------------
    def _publish(self, key, data):
        self.pubs[key].publish(data)

    def status(self, event, **fields):
        """Publish a status line, and record the very bytes published (stamped with simulation time)."""
        self.log.emit('status', self.outputs.status(event, **fields), self.outputs.time, self._publish)

    def _tick(self):
        """One step, or a few while the run lags its clock (a timer skips the periods it missed, so a late step
        would otherwise be lost for good)."""
        if self.started is None:
            self.started = time.perf_counter()
        if self._waiting_for_meshes():
            return
        if self._anchor is None:
            self._anchor = (time.perf_counter(), self.outputs.time)
        for _ in range(CATCH_UP):
            self._step()
            if self.behind() < self.sim.dt:
                break

    def _waiting_for_meshes(self):
        """Whether the step waits for the mesh worker (solver.keyframes.deadline): the nearest keyframe whose
        mesh or pairing is in it as its target time comes near, for at most max_mesh_seconds of wall time.
        Blocks up to WAIT_SLICE for the job, so that a waiting run spins no core; the clock real_time_factor
        asks for starts again after a wait (simulated time stood still)."""
        pairing = self.sim.pairing_in_worker()
        jobs = [(kf, asked, job) for kf, job, asked in self.loading.values()] + ([pairing] if pairing else [])
        if not self.get_parameter('wait_for_meshes').value:
            jobs = []
        now, dt = self.outputs.time, self.sim.dt
        timed = ((kf.target_time(dt), kf.id, asked, job) for kf, asked, job in jobs)
        due = sorted(((target, kf_id, job) for target, kf_id, asked, job in timed
                      if job not in self._waited_enough and not job.done() and deadline.due(target, asked, now, dt)),
                     key=lambda d: d[0])
        wall = time.perf_counter()
        if self._wait is not None and (not due or due[0][2] is not self._wait[1]):
            self._end_wait()
        if not due:
            return False
        target, kf_id, job = due[0]
        bound = self.get_parameter('max_mesh_seconds').value
        if self._wait is None:
            self._wait = (kf_id, job, wall)
            self.mesh_waits += 1
            self.status('waiting_for_mesh', id=kf_id, target_time=target,
                        reason=f'the step waits for keyframe {kf_id!r}: its mesh work is in the worker '
                               f'({job.figures()}) and its target time {target:.6g} s is near (now {now:.6g} s)')
        elif wall - self._wait[2] > bound:
            self._waited_enough.add(job)
            self.status('warning', reason=f'the step waited {wall - self._wait[2]:.1f} s (max_mesh_seconds) for '
                        f'keyframe {kf_id!r} and goes on ({job.figures()})')
            return self._waiting_for_meshes()
        self.worker.wait(WAIT_SLICE)
        return True

    def _end_wait(self):
        """The step waits for the mesh worker no more (the job came back, or ~/pause, ~/reset)."""
        if self._wait is not None:
            self.seconds['mesh_waits'] += time.perf_counter() - self._wait[2]
            self._wait, self._anchor = None, None

    def _step(self):
        # while the mesh worker holds a core, one solver thread: two OpenMP threads beside a busy
        # process wait for each other at every parallel region (steps several times slower)
        self.tuner.choose(1 if self.worker.pending() else None)
        began = time.perf_counter()
        try:
            frame = self._solver_step()
        except UnstableError as exc:
            self.unstable = exc.report
            self.status('unstable', reason=f'{exc}; stopping', report=exc.report)
            self.get_logger().error(f'unstable at {exc}; stopping')
            self.health.publish()  # its simulation part at ERROR
            self.pubs['status'].wait_for_all_acked(Duration(seconds=2.0))  # the last word reaches who listens
            self._stop(1)
        stepped = time.perf_counter()
        self.tuner.record(stepped - began, frame.substeps)
        self._add_views(frame)
        viewed = time.perf_counter()
        self.outputs.frame_id = self.get_parameter('frame_id').value
        self.outputs.publish_rate = self.get_parameter('publish_rate').value
        self.log.frame(self.outputs, frame, self._publish)
        if self.first_cloud_seconds is None:
            self.first_cloud_seconds = seconds_since_start()
        self.seconds['step'] += stepped - began
        self.seconds['views'] += viewed - stepped
        self.seconds['output'] += time.perf_counter() - viewed
        reached = [e.fields() for e in frame.events if isinstance(e, KeyframeReached)]
        self.reached.extend(reached)
        self.reached_count += len(reached)
        self.steps_redone += frame.redone
        self.substeps = frame.substeps
        self.notices.update(e.kind for e in frame.events if isinstance(e, Notice))
        every, steps = self.get_parameter('status_every').value, self.episodes.steps
        if steps % every == 0:
            self._report_rate(every, frame)
        self.health.poll()
        limit = self.get_parameter('max_steps').value
        if limit and steps >= limit:
            self._stop()

    def _solver_step(self):
        """sim.step(); a spawn of the scene's that cannot be done (outside the walls, in a collider) is skipped
        with a warning and the step taken without it: the node goes on (slime-sim stops there)."""
        try:
            return self.sim.step()
        except SpawnError as exc:
            self.status('warning', reason=f"one of the scene's spawns was skipped at {self.outputs.time:.6g} s: {exc}")
            return self.sim.step()

    def _add_views(self, frame):
        """The surface and camera due on this frame; a failure of either (splashsurf's Rust panics are
        BaseExceptions) is a warning and the frame goes out without them: the simulation goes on."""
        if self.views is None:
            return
        try:
            self.views.add(frame)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:
            frame.reports.pop('surface', None)
            frame.reports.pop('camera', None)
            self.status('warning', reason=f'the surface or camera failed at step {frame.step} and was skipped: {exc!r}')

    def _report_rate(self, every, frame):
        """The running status with the achieved real-time factor; a warning while the run lags its clock
        at two statuses in a row: a lag the catch-up did not take back in a whole window."""
        now = time.perf_counter()
        rate = every / (now - self._tick_started)
        achieved, behind = rate * self.sim.dt, self.behind()
        self._tick_started = now
        self.status('running', steps_per_second=rate, real_time_factor=achieved, real_time_factor_asked=self.rtf,
                    behind_seconds=max(0.0, behind), max_speed=float(frame.fields['speed'].max()),
                    weights=self.sim.weights(), keyframes_loading=len(self.loading),
                    liveliness=self.sim.control_settings(['liveliness'])['liveliness'], **frame.metrics,
                    **_collider_status(frame, self.sim.model.spacing, self.commands),
                    **({'camera_poses': dict(self.camera_poses)} if self.views is not None and self.views.camera else {}))
        was_behind, self._was_behind = self._was_behind, behind > BEHIND_STEPS * self.sim.dt
        if was_behind and self._was_behind:
            self.status('warning', reason=f'behind the clock: real_time_factor {self.rtf:g} asked, {achieved:.3f} '
                        f'made over the last {every} steps ({1000 / rate:.1f} ms a step against '
                        f'{1000 * self.sim.dt / self.rtf:.1f} ms), {behind:.3f} simulated s behind; lower '
                        'real_time_factor (0: as fast as possible), or give the scene fewer particles or more cores',
                        real_time_factor=achieved, real_time_factor_asked=self.rtf, behind_seconds=behind)

    def _stop(self, code=0):
        self.timer.cancel()
        raise SystemExit(code)

    def summary(self):
        wall = time.perf_counter() - self.started if self.started is not None else 0.0
        steps, simulated = self.episodes.steps, self.episodes.seconds
        return {'steps': steps, 'simulated_seconds': simulated, 'wall_seconds': wall, 'episodes': self.episodes.number,
                'simulated_seconds_per_wall_second': simulated / wall if wall > 0 else None,
                'particles': self.sim.model.count, 'estimate': self.footprint.summary(),
                'warm_up_seconds': self.warm_up_seconds, 'prepare_seconds': self.prepare_seconds,
                'first_cloud_seconds': self.first_cloud_seconds,
                'steps_by_thread_count': {str(k): v for k, v in sorted(self.tuner.used.items())},
                'step_seconds': self.seconds['step'], 'views_seconds': self.seconds['views'],
                'mesh_waits': self.mesh_waits, 'mesh_wait_seconds': self.seconds['mesh_waits'],
                'output_seconds': self.seconds['output'], 'views': self.views.summary() if self.views else None,
                'keyframes_accepted_count': self.counts['accepted'], 'keyframes_rejected_count': self.counts['rejected'],
                'keyframes_accepted': list(self.accepted), 'keyframes_rejected': list(self.rejected),
                'keyframes_reached': list(self.reached), 'keyframes_reached_count': self.reached_count,
                'recording': self.log.paths(), 'unstable': self.unstable, 'steps_redone': self.steps_redone,
                'collider_commands': dict(self.commands), 'collider_commands_rejected': list(self.commands_rejected),
                'bodies': len(self.sim.scene.bodies), 'bodies_spawned': self.spawner.spawned(),
                'spawn_counts': dict(self.spawner.counts)}

    def close(self):
        """Finish the recordings and stop the mesh worker; safe to call twice."""
        if self.log is not None:
            self.log.finish()
        if self.worker is not None:
            self.worker.close()


def seconds_since_start():
    """Wall seconds since this process started (its start time in /proc, in clock ticks since boot)."""
    ticks = int(stat_fields()[19])  # field 22 of stat(5), starttime
    return time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / TICK


def _scene_value(name, value):
    """A parameter that stands for a scene key: None for the scene's own value (-1, or ''), else the value
    checked against the key's range (ValueError naming both ways out)."""
    if value in (-1.0, ''):
        return None
    field = SCENE_KEYS[name]
    try:
        return check_field(value, field, 'parameter', name)
    except SceneError:
        allowed = ', '.join(field.choices) if field.kind == 'choice' else f'in {field.describe_range()}'
        sentinel = "''" if field.kind == 'choice' else '-1'
        raise ValueError(f"{name} must be {sentinel} (the scene's) or {allowed}, got {value!r}") from None


def _collider_status(frame, spacing, commands):
    """The running status's colliders: each one's pose, the force on it, the deepest particle left inside."""
    reports = frame.reports.get('colliders')
    if not reports:
        return {}
    return {'collider_commands': dict(commands),
            'colliders': {r.name: {'position': list(r.position), 'force': list(r.force),
                                   'penetration_spacings': r.penetration / spacing} for r in reports}}


def _tag(marker):
    """ns/id of a marker for messages, a long ns cut short."""
    ns = marker.ns if len(marker.ns) <= 64 else marker.ns[:64] + '...'
    return f'{ns}/{marker.id}'


def report(summary, path):
    """Print the closing summary; write it as JSON to `path` unless that is ''."""
    rate = summary['simulated_seconds_per_wall_second']
    if summary['steps'] == 0:
        print('sim_node: stopped before the first step', flush=True)
    else:
        print(f"sim_node: {summary['steps']} steps of {summary['particles']} particles, "
              f"{summary['simulated_seconds']:.3f} s simulated"
              + (f', {rate:.3f} simulated s per wall s' if rate else ''), flush=True)
        print(f"  first cloud {summary['first_cloud_seconds']:.1f} s after the process started "
              f"(JIT warm-up {summary['warm_up_seconds']:.1f} s of it, the first step's set-up "
              f"{summary['prepare_seconds']:.1f} s)", flush=True)
        busy = summary['step_seconds'] + summary['output_seconds']
        if busy > 0:
            print(f"  solver {summary['step_seconds']:.2f} s, publishing and recording {summary['output_seconds']:.2f} s "
                  f"({100 * summary['output_seconds'] / busy:.0f}% of the two)", flush=True)
    for hit in summary['keyframes_reached']:
        print(f'  {describe_reached(hit)}', flush=True)
    if summary['keyframes_rejected_count']:
        print(f"  {summary['keyframes_rejected_count']} keyframe(s) rejected (see ~/status)", flush=True)
    for kind, file in summary['recording'].items():
        if file:
            print(f"  {kind}: {file}", flush=True)
    if path:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, 'w', encoding='utf-8') as f:
            json.dump(summary, f, indent=2)
        print(f'  summary: {path}', flush=True)


def run(args, signals):
    """The node's life: start, spin until a signal, max_steps or a failure, then finish. Returns the exit
    code. `signals` (sim_node.Signals) turns SIGINT/SIGTERM into a stop at any moment."""
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    code = 0
    interrupted = False
    try:
        try:
            node = SimNode()
        except (StartupError, ParameterException) as exc:
            print(f'sim_node: {exc}', file=sys.stderr, flush=True)
            code = 2
            return code
        signals.running()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException, signals.Stop):
        interrupted = True
    except RCLError:  # before Exception, its base
        if rclpy.ok():
            raise  # a real failure; a publish that raced a SIGINT/SIGTERM shutdown is not
        interrupted = True
    except Exception:
        if not signals.arrived or signals.state == 'running':
            raise
        interrupted = True  # a signal during the build, wrapped by whatever it interrupted
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 1
        if not isinstance(stop.code, int):
            print(stop.code, file=sys.stderr)
    finally:
        signals.stopping()
        if node is None and interrupted:
            print('sim_node: stopped before the first step', flush=True)
        if node is not None:
            node.close()
            if getattr(node, 'outputs', None) is not None:  # built far enough to have a summary
                report(node.summary(), node.get_parameter('summary_path').value)
            else:
                print('sim_node: stopped before the first step', flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
