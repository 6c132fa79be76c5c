"""sim_node against hostile or careless clients: every way a keyframe marker
or a parameter once froze, exhausted or crashed the node, tried through the
real node with this test's own rclpy client. What must hold each time: a
verdict with a reason, clouds that keep coming, memory that stays bounded,
and a clean exit."""
import json
import math
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest
import trimesh
import yaml
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from rosgraph import SMALL, STAR, STAR_SCALE, Inbox, marker, open_sheet, spin_until, statuses
from slime_ros.topics.outputs import LATCHED

DT = 0.002
RTF = 0.04  # one output step = 50 ms of wall time: gaps can be measured against it on a busy machine
# the longest gap between clouds a test accepts: 6 output steps, a loaded machine's margin (an EPYC, quiet,
# measured 2.05 with a FIFO sent, over the 2 this bound once was); a node that waited for a mesh would show
# seconds, a FIFO forever. The quiet machine's figures are bench/bench_keyframe_load.py's.
GAP_BOUND = 6 * DT / RTF
CUBE_OBJ = """# a 5 m cube in 425 bytes
v -2.5 -2.5 -2.5
v 2.5 -2.5 -2.5
v 2.5 2.5 -2.5
v -2.5 2.5 -2.5
v -2.5 -2.5 2.5
v 2.5 -2.5 2.5
v 2.5 2.5 2.5
v -2.5 2.5 2.5
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
"""


class Arrivals:
    """Wall-clock arrival time of every cloud, for the longest gap between two."""

    def __init__(self, node, topic='points'):
        self.times = []
        self.sub = node.create_subscription(PointCloud2, topic, lambda _: self.times.append(time.monotonic()), 100)

    def longest_gap(self, since):
        t = [x for x in self.times if x >= since]
        return max(b - a for a, b in zip(t, t[1:])) if len(t) > 1 else math.inf


def start(tmp_path, *params, scene=SMALL, rtf=RTF, cwd=None, roots=None, env=None):
    """sim_node on `scene` (a -p given twice counts once, so each is given here once); roots None: the
    test's directory, [] the node's default; env: its environment (None: this process's)."""
    path = tmp_path / 'scene.yaml'
    path.write_text(scene)
    roots = [str(tmp_path)] if roots is None else roots
    args = [sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={path}',
            '-p', f'real_time_factor:={rtf}', '-p', f'summary_path:={tmp_path / "summary.json"}',
            '-p', 'status_every:=10']
    if roots:
        args += ['-p', f'allowed_mesh_roots:={json.dumps(roots)}']
    for p in params:
        args += ['-p', p]
    out = open(tmp_path / f'node-{time.monotonic_ns()}.out', 'w+')  # files, not pipes: never full
    err = open(tmp_path / f'node-{time.monotonic_ns()}.err', 'w+')
    proc = subprocess.Popen(args, stdout=out, stderr=err, text=True, cwd=cwd or os.getcwd(), env=env)
    proc.out, proc.err = out, err
    return proc


def output(proc):
    """(stdout, stderr) of a node that has exited."""
    for f in (proc.out, proc.err):
        f.flush()
        f.seek(0)
    return proc.out.read(), proc.err.read()


@pytest.fixture
def nodes():
    procs = []
    yield procs
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


def stop(proc, sig=signal.SIGINT):
    proc.send_signal(sig)
    code = proc.wait(timeout=30)
    return (code, *output(proc))


def verdict(status, kf_id):
    """The accepted or rejected status event of a keyframe id, or None."""
    for event in ('keyframe_accepted', 'keyframe_rejected'):
        for s in statuses(status, event):
            if s['id'] == kf_id:
                return s
    return None


def wait_verdict(ros, status, kf_id, timeout=60):
    assert spin_until(ros, lambda: verdict(status, kf_id) is not None, timeout), f'no verdict for {kf_id}'
    return verdict(status, kf_id)


def running_node(ros, tmp_path, nodes, *params, first=90, **kw):
    """The node started and publishing (5 clouds within `first` s), its status inbox, clouds and a keyframe
    publisher matched to it."""
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clouds = Arrivals(ros)
    nodes.append(start(tmp_path, *params, **kw))
    assert spin_until(ros, lambda: len(clouds.times) >= 5, first), output(nodes[-1])[1] if nodes[-1].poll() is not None else ''
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    # matched before anything is sent: what a depth-100 writer publishes before that is its own loss
    assert spin_until(ros, lambda: pub.get_subscription_count() > 0, 30)
    return status, clouds, pub


def future_step(status):
    """A step about a minute ahead of the node, so that only the fault under test is wrong."""
    return max([json.loads(m.data)['step'] for m in status.items] or [0]) + 30_000


# -- crash ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize('rtf', ['1e-9', '2e-13'])
def test_a_tiny_real_time_factor_at_start_is_one_line_and_exit_2(tmp_path, nodes, rtf):
    proc = start(tmp_path, rtf=rtf)
    nodes.append(proc)
    code = proc.wait(timeout=120)
    err = output(proc)[1]
    assert code == 2 and 'real_time_factor must be 0' in err and 'Traceback' not in err, err
    assert len(err.strip().splitlines()) == 1, err


def set_atomically(ros, **values):
    client = ros.create_client(SetParametersAtomically, '/slime_sim/set_parameters_atomically')
    assert client.wait_for_service(timeout_sec=30)
    params = []
    for name, value in values.items():
        if isinstance(value, str):
            pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
        params.append(Parameter(name=name, value=pv))
    future = client.call_async(SetParametersAtomically.Request(parameters=params))
    assert spin_until(ros, future.done)
    ros.destroy_client(client)
    return future.result().result


def latest_status(ros, status):
    # twice: the first wait may only drain statuses queued while the parameter call was pending (published
    # before the change); the second gets ones published after it
    for _ in range(2):
        count = len(statuses(status, 'running'))
        assert spin_until(ros, lambda: len(statuses(status, 'running')) >= count + 2)
    return statuses(status, 'running')[-1]


def latest_weights(ros, status):
    return latest_status(ros, status)['weights']


def weights_become(ros, status, sph):
    """Whether the statuses come to show equation 1's SPH weight `sph` (within 30 s: a loaded machine's backlog
    of statuses published before the change drains first) and keep showing it."""
    shows = lambda: statuses(status, 'running')[-1]['weights']['sph'] == pytest.approx(sph)  # noqa: E731
    return spin_until(ros, shows, 30) and latest_weights(ros, status)['sph'] == pytest.approx(sph)


def test_parameters_are_all_or_nothing_and_minus_one_restores_the_scene(ros, tmp_path, nodes):
    status, clouds, _ = running_node(ros, tmp_path, nodes, rtf='1.0')
    scene = {'sph': 0.2, 'shape_matching': 0.8}
    assert latest_weights(ros, status) == pytest.approx(scene)
    refused = set_atomically(ros, alpha=1.0, control_method='x')
    assert not refused.successful and 'control_method' in refused.reason
    assert latest_weights(ros, status)['sph'] == pytest.approx(0.2)  # nothing of the refused set applied
    assert set_atomically(ros, alpha=1.0).successful
    assert weights_become(ros, status, 1.0)
    assert set_atomically(ros, alpha=-1.0).successful
    assert weights_become(ros, status, 0.2)  # the scene's again
    assert latest_status(ros, status)['liveliness'] == 0.0  # the scene has no control block: the key's default
    assert set_atomically(ros, control_liveliness=0.25).successful
    assert spin_until(ros, lambda: statuses(status, 'running')[-1]['liveliness'] == 0.25, 30)
    assert set_atomically(ros, control_liveliness=-1.0).successful
    assert spin_until(ros, lambda: statuses(status, 'running')[-1]['liveliness'] == 0.0, 30)
    for name, value, words in [('alpha', -0.5, "alpha must be -1 (the scene's) or in [0, 1]"),
                               ('real_time_factor', 1e-9, 'real_time_factor must be 0'),
                               ('real_time_factor', 2e-13, 'real_time_factor must be 0'),
                               ('control_speed', -0.5, 'control_speed must be -1'),
                               ('control_beta', -0.5, 'control_beta must be -1'),
                               ('control_liveliness', -0.5, "control_liveliness must be -1 (the scene's) or in [0, 1]"),
                               ('control_liveliness', float('nan'), 'control_liveliness')]:
        result = set_atomically(ros, **{name: value})
        assert not result.successful and words in result.reason, (name, result.reason)
    before = len(clouds.times)
    assert spin_until(ros, lambda: len(clouds.times) >= before + 20)  # still stepping at its factor
    assert stop(nodes[0])[0] == 0


@pytest.mark.parametrize('param, words', [('', "expecting type 'DOUBLE'"),
                                          ('max_steps:=-5', 'max_steps'),
                                          ('alpha:=-0.5', 'alpha must be -1'),
                                          ('record_compression:=rar', 'record_compression')])
def test_invalid_start_up_values_are_one_clear_line_and_exit_2(tmp_path, nodes, param, words):
    proc = start(tmp_path, *([param] if param else []), rtf=RTF if param else 'fast')
    nodes.append(proc)
    code = proc.wait(timeout=120)
    err = output(proc)[1]
    assert code == 2 and words in err and 'Traceback' not in err, err
    assert len(err.strip().splitlines()) == 1, err


# -- freezes, memory --------------------------------------------------------------------------------------------
def test_a_slow_mesh_loads_in_the_worker_while_clouds_keep_coming_and_is_stopped_at_its_time_limit(
        ros, tmp_path, nodes):
    open_sheet(tmp_path / 'sheet.stl', 120_000)
    status, clouds, pub = running_node(ros, tmp_path, nodes, 'max_mesh_seconds:=4.0')
    sent = time.monotonic()
    pub.publish(marker(path=str(tmp_path / 'sheet.stl'), step=future_step(status), scale=1.0, mid=1))
    assert spin_until(ros, lambda: any(s['keyframes_loading'] for s in statuses(status, 'running')), 10)
    asked = time.monotonic()
    assert set_atomically(ros, frame_id='loading').successful  # parameters are answered during the load
    assert time.monotonic() - asked < 2.0
    got = wait_verdict(ros, status, 'test/1', timeout=60)
    assert got['event'] == 'keyframe_rejected' and 'max_mesh_seconds = 4 s' in got['reason'], got
    assert time.monotonic() - sent >= 4.0
    assert clouds.longest_gap(sent) <= GAP_BOUND
    (tmp_path / 'star.stl').write_bytes(open(STAR, 'rb').read())
    pub.publish(marker(path=str(tmp_path / 'star.stl'), step=future_step(status), mid=2))  # a new worker takes it
    assert wait_verdict(ros, status, 'test/2')['event'] == 'keyframe_accepted'


@pytest.mark.parametrize('wait', [True, False])
def test_the_step_waits_for_a_mesh_still_in_the_worker_as_its_target_time_comes_near(ros, tmp_path, nodes, wait):
    """A keyframe due 20-30 steps ahead (1-1.5 s of wall time here) whose open mesh takes seconds of CPU in the
    worker: the step waits for it (simulated time stands still) and it is accepted before its time; with
    wait_for_meshes false its time passes in the worker and it is refused, saying so."""
    open_sheet(tmp_path / 'sheet.stl', 50_000)
    status, clouds, pub = running_node(ros, tmp_path, nodes, f'wait_for_meshes:={str(wait).lower()}')
    target = max(json.loads(m.data)['step'] for m in status.items) + 30  # the node is at most 10 steps on
    pub.publish(marker(path=str(tmp_path / 'sheet.stl'), step=target, scale=1.0, mid=5))
    got = wait_verdict(ros, status, 'test/5', timeout=120)
    code, _, err = stop(nodes[-1])
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert code == 0 and 'Traceback' not in err, err
    waits = [s for s in statuses(status, 'waiting_for_mesh') if s['id'] == 'test/5']
    if wait:
        assert got['event'] == 'keyframe_accepted' and got['step'] < target, got
        assert waits and waits[0]['step'] < target and 'its target time' in waits[0]['reason'], waits
        assert summary['mesh_waits'] >= 1 and summary['mesh_wait_seconds'] > 0.2, summary
    else:
        assert got['event'] == 'keyframe_rejected' and 'passed while its mesh was in the worker' in got['reason'], got
        assert not waits and summary['mesh_waits'] == 0


@pytest.mark.parametrize('cache', ['warm', 'cold'])
def test_a_keyframe_sent_while_every_core_is_busy_is_accepted_and_reached(ros, tmp_path, nodes, cache):
    """A worker under SCHED_IDLE never ran beside other busy processes, and its wall-clock limit refused
    every keyframe for the mesh's cost. Here as many busy processes as cores, and (cold) an empty kernel
    cache for the node and its worker: accepted and reached all the same (the times are
    bench/bench_keyframe_busy.py's)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'numba')) if cache == 'cold' else None
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(os.cpu_count())]
    try:
        status, clouds, pub = running_node(ros, tmp_path, nodes, rtf='0.1', env=env, first=600)
        (tmp_path / 'star.stl').write_bytes(open(STAR, 'rb').read())
        target = max(json.loads(m.data)['step'] for m in status.items) + 1000  # 20 s ahead at 50 steps a second
        pub.publish(marker(path=str(tmp_path / 'star.stl'), step=target, mid=3))
        got = wait_verdict(ros, status, 'test/3', timeout=120)
        assert got['event'] == 'keyframe_accepted', got
        assert spin_until(ros, lambda: any(s['keyframe'] == 'test/3' for s in statuses(status, 'keyframe_reached')),
                          180)
        code, _, err = stop(nodes[-1])
        assert code == 0 and 'Traceback' not in err, err
    finally:
        for p in busy:
            p.kill()
            p.wait()


def test_send_keyframe_that_gives_up_on_a_loading_mesh_says_the_node_is_still_loading_it(ros, tmp_path, nodes):
    open_sheet(tmp_path / 'sheet.stl', 120_000)
    status, clouds, pub = running_node(ros, tmp_path, nodes, 'max_mesh_seconds:=60.0')
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.send_keyframe', str(tmp_path / 'sheet.stl'), '--step',
                          str(future_step(status)), '--id', '4', '--timeout', '8'],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and 'is still loading its mesh' in out.stderr, out.stderr


def test_latched_markers_that_are_slow_to_load_never_freeze_a_restarted_node(ros, tmp_path, nodes):
    open_sheet(tmp_path / 'sheet.stl', 120_000)
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    pub.publish(marker(path=str(tmp_path / 'sheet.stl'), step=100_000, scale=1.0, mid=9))  # latched: every node
    for _ in range(2):
        clouds = Arrivals(ros)
        nodes.append(start(tmp_path, 'max_mesh_seconds:=30.0'))
        assert spin_until(ros, lambda: len(clouds.times) >= 5, 90)
        since = clouds.times[0]
        assert spin_until(ros, lambda: len(clouds.times) >= 60, 60)  # 3 s of clouds while the sheet loads
        assert clouds.longest_gap(since) <= GAP_BOUND
        t0 = time.monotonic()
        code, out, err = stop(nodes[-1], signal.SIGTERM)
        assert code == 0 and 'Traceback' not in err, err
        assert time.monotonic() - t0 < 1.5  # SIGTERM honoured within about a second, load or not
        ros.destroy_subscription(clouds.sub)


def test_a_fifo_or_a_gltf_whose_buffer_is_a_fifo_is_refused_without_blocking(ros, tmp_path, nodes):
    os.mkfifo(tmp_path / 'pipe.stl')
    os.mkfifo(tmp_path / 'pipe.bin')
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    box.export(tmp_path / 'box.gltf')  # writes box.gltf with an external buffer file
    doc = json.loads((tmp_path / 'box.gltf').read_text())
    doc['buffers'][0]['uri'] = 'pipe.bin'
    (tmp_path / 'piped.gltf').write_text(json.dumps(doc))
    status, clouds, pub = running_node(ros, tmp_path, nodes)
    sent = time.monotonic()
    later = future_step(status)
    pub.publish(marker(path=str(tmp_path / 'pipe.stl'), step=later, mid=1))
    pub.publish(marker(path=str(tmp_path / 'piped.gltf'), step=later, scale=1.0, mid=2))
    for mid in (1, 2):
        got = wait_verdict(ros, status, f'test/{mid}', timeout=30)
        assert got['event'] == 'keyframe_rejected' and 'not a regular file' in got['reason'], got
    assert time.monotonic() - sent < 20
    # the verdicts can come within one cloud's period of sending (the worker has its kernels loaded): the clouds
    # after them are the gaps to measure
    assert spin_until(ros, lambda: len([t for t in clouds.times if t >= sent]) >= 3, 10)
    assert clouds.longest_gap(sent) <= GAP_BOUND


def peak_rss_mb(pid):
    with open(f'/proc/{pid}/status') as f:
        return next(int(line.split()[1]) for line in f if line.startswith('VmHWM')) / 1024


def reset_peak(pid):
    with open(f'/proc/{pid}/clear_refs', 'w') as f:
        f.write('5')  # VmHWM := VmRSS


@pytest.mark.slow
def test_a_5_m_cube_at_the_default_1_cm_scene_costs_the_body_not_the_mesh(ros, tmp_path, nodes):
    """The default scene (10k particles, 1 cm), its volume limit lifted so that the cube is really
    sampled: 10k keyframe particles over 125 m^3, in the worker, with bounded memory everywhere."""
    (tmp_path / 'cube.obj').write_text(CUBE_OBJ)
    data = yaml.safe_load(open('config/scenes/default.yaml'))
    data['keyframes'][0]['mesh'] = os.path.abspath(STAR)
    data['control']['max_volume_ratio'] = 1.0e6
    scene = yaml.safe_dump(data)
    from solver.scene import load_scene
    period = 0.5  # s of wall time per output step: a 10k step (2 to 4 substeps) fits, worker or not
    rtf = load_scene('config/scenes/default.yaml').time.dt / period
    status, clouds, pub = running_node(ros, tmp_path, nodes, scene=scene, rtf=f'{rtf:.6g}')
    node = psutil.Process(nodes[0].pid)
    assert spin_until(ros, lambda: len(clouds.times) >= 15, 60)
    worker = node.children()[0]
    baseline = {p.pid: p.memory_info().rss / 2**20 for p in (node, worker)}
    for p in (node, worker):
        reset_peak(p.pid)
    sent = time.monotonic()
    pub.publish(marker(path=str(tmp_path / 'cube.obj'), step=future_step(status), scale=1.0, mid=5))
    got = wait_verdict(ros, status, 'test/5', timeout=120)
    assert got['event'] == 'keyframe_accepted' and got['volume_ratio'] > 1e4, got
    assert spin_until(ros, lambda: len([t for t in clouds.times if t >= sent]) >= 3, 10)  # gaps to measure
    assert clouds.longest_gap(sent) <= 2 * period
    assert peak_rss_mb(node.pid) - baseline[node.pid] < 500
    assert peak_rss_mb(worker.pid) - baseline[worker.pid] < 500
    # and a keyframe sampled, paired (1 s each at 10k, in the worker) and reached costs no gap either
    (tmp_path / 'star.stl').write_bytes(open(STAR, 'rb').read())
    sent = time.monotonic()
    target = max(s['step'] for s in statuses(status, 'running')) + 40  # 20 s ahead
    pub.publish(marker(path=str(tmp_path / 'star.stl'), step=target, scale=1.0, mid=6, z=0.062))
    assert spin_until(ros, lambda: any(s['keyframe'] == 'test/6' for s in statuses(status, 'keyframe_reached')), 120), [(json.loads(m.data)['event'], json.loads(m.data)['step'], json.loads(m.data).get('id'), json.loads(m.data).get('reason')) for m in status.items if 'running' not in m.data]
    started = [s for s in statuses(status, 'keyframe_started') if s['id'] == 'test/6']
    assert started and started[0]['step'] < target  # paired in time: the segment ran before the target step
    assert clouds.longest_gap(sent) <= 2 * period
    code, _, err = stop(nodes[0])
    assert code == 0, err


def test_the_volume_limits_refuse_a_huge_or_a_flat_or_a_collinear_mesh(ros, tmp_path, nodes):
    (tmp_path / 'cube.obj').write_text(CUBE_OBJ)
    flat = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], [[0, 1, 2], [0, 2, 3], [0, 2, 1],
                                                                                 [0, 3, 2]], process=False)
    flat.export(tmp_path / 'flat.stl')
    line = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0], [0.1, 1e-9, 0]], [[0, 1, 2], [0, 2, 1], [1, 2, 3],
                                                                                   [1, 3, 2]], process=False)
    line.export(tmp_path / 'line.stl')
    (tmp_path / 'star.stl').write_bytes(open(STAR, 'rb').read())
    status, clouds, pub = running_node(ros, tmp_path, nodes)
    later = future_step(status)
    pub.publish(marker(path=str(tmp_path / 'cube.obj'), step=later, scale=1.0, mid=1))
    pub.publish(marker(path=str(tmp_path / 'star.stl'), step=later, scale=20 * STAR_SCALE, mid=2))  # 8,000 x
    pub.publish(marker(path=str(tmp_path / 'flat.stl'), step=later, scale=1.0, mid=3))
    pub.publish(marker(path=str(tmp_path / 'line.stl'), step=later, scale=1.0, mid=4))
    for mid, words in [(1, 'times the body'), (2, 'times the body'), (3, 'no volume|flat'), (4, 'no volume|flat')]:
        got = wait_verdict(ros, status, f'test/{mid}')
        assert got['event'] == 'keyframe_rejected', got
        assert any(w in got['reason'] for w in words.split('|')), got['reason']


# -- silent loss, bookkeeping -----------------------------------------------------------------------------------
def test_a_burst_of_300_markers_gets_a_verdict_for_every_one(ros, tmp_path, nodes):
    status, clouds, pub = running_node(ros, tmp_path, nodes, 'max_keyframes:=8')
    later = future_step(status)
    (tmp_path / 'star.stl').write_bytes(open(STAR, 'rb').read())
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    status = Inbox(ros, String, '/slime_sim/status', deep)  # this listener must not drop verdicts either
    for mid in range(300):
        path = str(tmp_path / ('star.stl' if mid % 3 == 0 else f'missing{mid}.stl'))
        pub.publish(marker(path=path, step=later + mid, mid=mid))
    ids = {f'test/{mid}' for mid in range(300)}
    assert spin_until(ros, lambda: ids <= {s['id'] for e in ('keyframe_accepted', 'keyframe_rejected')
                                           for s in statuses(status, e)}, 60)
    rejected = statuses(status, 'keyframe_rejected')
    assert sum('too many pending keyframes' in s['reason'] for s in rejected) >= 100 - 8
    assert len(statuses(status, 'keyframe_accepted')) == 8  # max_keyframes, and no more
    assert sum('does not exist' in s['reason'] for s in rejected) == 200
    assert not [s['reason'] for s in rejected if s['reason'].count("keyframe '") > 1]  # named once, not twice
    code, _, err = stop(nodes[0])
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert code == 0 and summary['keyframes_rejected_count'] == 292 and len(summary['keyframes_rejected']) <= 100


def test_over_long_names_are_refused_and_do_not_grow_the_node(ros, tmp_path, nodes):
    status, clouds, pub = running_node(ros, tmp_path, nodes, f'record_mcap:={tmp_path / "run.mcap"}')
    node = psutil.Process(nodes[0].pid)
    before = node.memory_info().rss
    for mid in range(30):
        m = marker(step=future_step(status), mid=mid)
        m.ns = 'n' * 1_000_000
        pub.publish(m)
    assert spin_until(ros, lambda: len(statuses(status, 'keyframe_rejected')) >= 30, 60)
    assert all('over' in s['reason'] and len(s['id']) < 100 for s in statuses(status, 'keyframe_rejected'))
    assert spin_until(ros, lambda: False, 2) is False  # let the middleware hand back what it held
    assert node.memory_info().rss - before < 40 * 2**20  # the old node kept every 1 MB name: +82 MB for 30
    code, _, err = stop(nodes[0])
    assert code == 0 and os.path.getsize(tmp_path / 'run.mcap') < 5_000_000  # the huge markers are not logged


# -- roots, every byte ------------------------------------------------------------------------------------------
def test_roots_default_to_the_package_meshes_and_never_admit_a_system_directory(ros, tmp_path, nodes):
    proc = start(tmp_path, roots=['.'], cwd='/')
    nodes.append(proc)
    code = proc.wait(timeout=120)
    err = output(proc)[1]
    assert code == 2 and 'system directory' in err and 'Traceback' not in err, err
    (tmp_path / 'mine.stl').write_bytes(open(STAR, 'rb').read())
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    nodes.append(start(tmp_path, roots=[], cwd=str(tmp_path)))  # roots=[]: the parameter's default
    assert spin_until(ros, lambda: statuses(status, 'started'), 90)
    roots = statuses(status, 'started')[0]['allowed_mesh_roots']
    assert roots == [os.path.realpath('config/meshes')]  # the working directory is not implied
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    pub.publish(marker(path=str(tmp_path / 'mine.stl'), step=100_000, mid=1))
    pub.publish(marker(path='/etc/passwd', step=100_000, mid=2))
    pub.publish(marker(path=STAR, step=100_000, mid=3))
    assert 'outside the allowed roots' in wait_verdict(ros, status, 'test/1')['reason']
    assert 'outside the allowed roots' in wait_verdict(ros, status, 'test/2')['reason']
    assert wait_verdict(ros, status, 'test/3')['event'] == 'keyframe_accepted'


def test_the_working_directory_when_allowed_is_resolved_once_and_named(ros, tmp_path, nodes):
    (tmp_path / 'mine.stl').write_bytes(open(STAR, 'rb').read())
    status, clouds, pub = running_node(ros, tmp_path, nodes, roots=['.'], cwd=str(tmp_path))
    assert spin_until(ros, lambda: statuses(status, 'started'), 90)  # latched: it may come after the clouds
    assert statuses(status, 'started')[0]['allowed_mesh_roots'] == [os.path.realpath(tmp_path)]
    pub.publish(marker(path=str(tmp_path / 'mine.stl'), step=future_step(status), mid=1))
    assert wait_verdict(ros, status, 'test/1')['event'] == 'keyframe_accepted'


def test_max_mesh_bytes_counts_every_file_a_gltf_pulls_in_and_references_stay_in_the_roots(ros, tmp_path, nodes):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    box.export(tmp_path / 'box.gltf')
    doc = json.loads((tmp_path / 'box.gltf').read_text())
    with open(tmp_path / 'huge.bin', 'wb') as f:
        f.truncate(2 * 10**9)  # sparse: 2 GB that take no disk
    doc['buffers'][0]['uri'] = 'huge.bin'
    (tmp_path / 'huge.gltf').write_text(json.dumps(doc))
    outside = tmp_path.parent / f'{tmp_path.name}-outside.bin'
    outside.write_bytes(b'\0' * 64)
    doc['buffers'][0]['uri'] = f'../{outside.name}'
    (tmp_path / 'escape.gltf').write_text(json.dumps(doc))
    status, clouds, pub = running_node(ros, tmp_path, nodes, 'max_mesh_bytes:=1000000')
    later = future_step(status)
    pub.publish(marker(path=str(tmp_path / 'huge.gltf'), step=later, scale=1.0, mid=1))
    pub.publish(marker(path=str(tmp_path / 'escape.gltf'), step=later, scale=1.0, mid=2))
    pub.publish(marker(path=str(tmp_path / 'box.gltf'), step=later, scale=1.0, mid=3))
    got = wait_verdict(ros, status, 'test/1')
    assert got['event'] == 'keyframe_rejected' and 'over max_mesh_bytes' in got['reason'], got
    got = wait_verdict(ros, status, 'test/2')
    assert got['event'] == 'keyframe_rejected' and 'outside the allowed roots' in got['reason'], got
    assert wait_verdict(ros, status, 'test/3')['event'] == 'keyframe_accepted'


# -- wrong reasons ----------------------------------------------------------------------------------------------
def test_a_latin_1_text_mesh_loads(ros, tmp_path, nodes):
    star = trimesh.load(STAR)
    obj = star.export(file_type='obj')
    (tmp_path / 'latin.obj').write_bytes('# façade, crème brûlée\n'.encode('latin-1') + obj.encode())
    stl = star.export(file_type='stl_ascii')
    stl = stl.decode() if isinstance(stl, bytes) else stl
    (tmp_path / 'latin.stl').write_bytes(stl.replace('solid', 'solid façade', 1).encode('latin-1'))
    status, clouds, pub = running_node(ros, tmp_path, nodes)
    later = future_step(status)
    pub.publish(marker(path=str(tmp_path / 'latin.obj'), step=later, mid=1))
    pub.publish(marker(path=str(tmp_path / 'latin.stl'), step=later, mid=2))
    for mid in (1, 2):
        got = wait_verdict(ros, status, f'test/{mid}')
        assert got['event'] == 'keyframe_accepted', got


# -- signals ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize('delay', [0.1, 0.3, 0.6, 1.0, 1.5, 2.0, 3.5])
def test_sigint_at_any_moment_of_start_up_exits_0_without_a_traceback(tmp_path, nodes, delay):
    proc = start(tmp_path, f'record_mcap:={tmp_path / "run.mcap"}')
    nodes.append(proc)
    time.sleep(delay)
    code, out, err = stop(proc)
    assert code == 0 and 'Traceback' not in err, err
    assert 'stopped before the first step' in out or ' steps of ' in out, out


def test_a_stop_swallowed_by_a_finalizer_is_raised_again_where_it_stops_the_start_up():
    """numba's JIT runs finalizers and C callbacks; a signal handled inside one cannot leave it (Python prints
    "Exception ignored" and carries on): the Stop must come again outside, and nothing be printed."""
    code = ('from slime_ros.ros.sim_node import Signals\n'
            'signals = Signals()\n'
            'class Finalized:\n'
            '    def __del__(self):\n'
            '        signals._handle(2, None)\n'
            'try:\n'
            '    Finalized()\n'
            '    for _ in range(10 ** 8):\n'
            '        pass\n'
            "    print('went on starting')\n"
            'except Signals.Stop:\n'
            "    print('stopped')\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.stdout == 'stopped\n' and out.stderr == '', out.stderr


def test_a_second_sigint_while_shutting_down_is_ignored_and_the_log_is_finished(ros, tmp_path, nodes):
    from slime_ros.logs.mcap_log import summarize
    status, clouds, pub = running_node(ros, tmp_path, nodes, f'record_mcap:={tmp_path / "run.mcap"}',
                                       f'record_rrd:={tmp_path / "run.rrd"}')
    proc = nodes[0]
    proc.send_signal(signal.SIGINT)
    for _ in range(5):
        time.sleep(0.02)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=30)
    out, err = output(proc)
    assert code == 0 and 'Traceback' not in err and 'KeyboardInterrupt' not in err, err
    assert ' steps of ' in out
    assert summarize(str(tmp_path / 'run.mcap'))['topics']['/points']['count'] >= 5


@pytest.mark.parametrize('root, refused', [('/', True), ('/etc', True), ('/etc/ssl', True), ('/usr', True),
                                           ('/root', True), ('/proc/self', True), ('/var', True),
                                           ('/usr/share', False), ('/tmp', False)])
def test_system_directories_are_never_roots(root, refused):
    from slime_ros.ros.node import StartupError, _resolve_roots
    if refused:
        with pytest.raises(StartupError, match='system directory'):
            _resolve_roots([root])
    else:
        assert _resolve_roots([root]) == [os.path.realpath(root)]
