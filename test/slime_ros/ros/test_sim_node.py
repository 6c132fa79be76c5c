"""sim_node on a real ROS 2 graph (rclpy from PyPI wheels), isolated per run by
a random ROS_DOMAIN_ID and localhost-only discovery (conftest.py)."""
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, String
from visualization_msgs.msg import Marker

from rosgraph import SMALL, STAR, STAR_SCALE, Inbox, marker, set_parameter, spin_until, statuses
from simhelpers import rerun_verify
from slime_ros.topics import messages
from slime_ros.topics.outputs import LATCHED


def test_publishes_clouds_with_the_declared_layout_stamps_dt_apart_and_clock(ros, sim_node):
    clouds = Inbox(ros, PointCloud2, 'points')
    clock = Inbox(ros, Clock, '/clock')
    sim_node()
    assert spin_until(ros, lambda: len(clouds.items) >= 20 and clock.items)
    msg = clouds.items[-1]
    assert [f.name for f in msg.fields] == ['x', 'y', 'z', 'speed', 'density', 'body', 'material']
    assert msg.height == 1 and msg.width == 257 and msg.is_dense and msg.header.frame_id == 'world'
    points = messages.cloud_to_array(msg)
    assert points['z'].min() >= 0.0 and math.isfinite(float(points['density'].mean()))
    ns = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in clouds.items]
    steps = [b - a for a, b in zip(ns, ns[1:])]
    assert steps and all(s % 2_000_000 == 0 and s > 0 for s in steps)  # dt = 2 ms (a reliable depth-5 queue)
    assert steps.count(2_000_000) >= len(steps) // 2
    times = {c.clock.sec * 10**9 + c.clock.nanosec for c in clock.items}
    assert times & set(ns)


def test_keyframe_from_another_node_makes_the_rms_fall(ros, sim_node):
    rms = Inbox(ros, Float64, '/slime_sim/rms')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    keyframe_points = Inbox(ros, PointCloud2, '/slime_sim/keyframe_points', LATCHED)
    sim_node()
    assert spin_until(ros, lambda: statuses(status, 'running'))
    target = statuses(status, 'running')[-1]['step'] + 3000  # 12 s ahead, whatever discovery or a busy machine took
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    pub.publish(marker(step=target))
    assert spin_until(ros, lambda: statuses(status, 'keyframe_accepted') or statuses(status, 'keyframe_rejected'))
    assert statuses(status, 'keyframe_accepted'), statuses(status, 'keyframe_rejected')
    # its segment starts once the worker has paired it (on a busy machine that may come after the target,
    # which the status says); the RMS is published from then on
    assert spin_until(ros, lambda: statuses(status, 'keyframe_started')), [json.loads(m.data) for m in status.items]
    until = max(target, statuses(status, 'keyframe_started')[0]['step'] + 250)
    assert spin_until(ros, lambda: any(s['step'] >= until for s in statuses(status, 'running')))
    assert spin_until(ros, lambda: len(rms.items) >= 2, 10)
    first, last = rms.items[0].data, rms.items[-1].data
    assert last < 0.5 * first
    assert keyframe_points.items and keyframe_points.items[0].width == 257


def test_bad_keyframes_are_rejected_with_reasons_while_clouds_keep_coming(ros, sim_node, tmp_path):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clouds = Inbox(ros, PointCloud2, 'points')
    sim_node()
    assert spin_until(ros, lambda: len(clouds.items) >= 60)
    outside = tmp_path.parent / 'outside.stl'
    outside.write_bytes(open(STAR, 'rb').read())
    later = 100_000  # far ahead, so that only the fault named is wrong
    bad = {
        'outside the allowed roots': marker(path=str(outside), step=later, mid=1),
        'does not exist': marker(path=os.path.abspath('config/meshes/none.stl'), step=later, mid=2),
        'only local paths': marker(path='http://example.com/star.stl', step=later, mid=3),
        'finite and uniform': marker(scale=math.nan, step=later, mid=4),
        'scale must be positive': marker(scale=0.0, step=later, mid=5),
        'not after the current time': marker(step=1, mid=6),
        "is not 'step:N'": marker(step=None, mid=7),
    }
    bad["is not 'step:N'"].text = 'soon'
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    for m in bad.values():
        pub.publish(m)
    assert spin_until(ros, lambda: len(statuses(status, 'keyframe_rejected')) >= len(bad))
    reasons = [s['reason'] for s in statuses(status, 'keyframe_rejected')]
    for words in bad:
        assert any(words in r for r in reasons), (words, reasons)
    before = len(clouds.items)
    assert spin_until(ros, lambda: len(clouds.items) >= before + 20)  # still simulating


def test_live_parameter_change_takes_effect_and_invalid_ones_are_refused(ros, sim_node):
    clouds = Inbox(ros, PointCloud2, 'points')
    sim_node()
    assert spin_until(ros, lambda: clouds.items)
    assert set_parameter(ros, 'frame_id', 'slime').successful
    assert spin_until(ros, lambda: clouds.items[-1].header.frame_id == 'slime')
    refused = set_parameter(ros, 'alpha', 2.0)
    assert not refused.successful and refused.reason
    refused = set_parameter(ros, 'control_method', 'warp')
    assert not refused.successful and 'direct, blend, reference' in refused.reason
    assert set_parameter(ros, 'alpha', 0.5).successful


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_shut_down_cleanly_and_finish_the_recordings(ros, sim_node, tmp_path, sig):
    from slime_ros.logs.mcap_log import summarize
    clouds = Inbox(ros, PointCloud2, 'points')
    proc = sim_node(f'record_mcap:={tmp_path / "run.mcap"}', f'record_rrd:={tmp_path / "run.rrd"}')
    assert spin_until(ros, lambda: len(clouds.items) >= 10)
    proc.send_signal(sig)
    assert proc.wait(timeout=20) == 0, proc.stderr.read()
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['steps'] >= 10
    steps = summary['steps']  # the signal may land between a step and its publication: one may be missing
    info = summarize(str(tmp_path / 'run.mcap'))  # finished: summary and index are there
    assert steps - 1 <= info['topics']['/points']['count'] <= steps
    from rerun.chunk import RrdReader
    rows = sum(c.num_rows for c in RrdReader(str(tmp_path / 'run.rrd')).stream().collect().stream()
               if c.entity_path == '/slime/points')
    assert steps - 1 <= rows <= steps
    passed, printed = rerun_verify(tmp_path / 'run.rrd', tmp_path)  # the node's file, as make run writes it
    assert passed, printed


def test_max_steps_stops_the_node_with_exit_0_and_tells_its_time_to_the_first_cloud(sim_node, tmp_path):
    began = time.monotonic()
    proc = sim_node('max_steps:=30', rtf='0.0')
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    lived = time.monotonic() - began
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['steps'] == 30
    # from the process's own start: the imports and the warm-up are in it, the run's 30 steps after it are not
    assert summary['warm_up_seconds'] < summary['first_cloud_seconds'] < lived - summary['step_seconds'] / 2
    assert f"first cloud {summary['first_cloud_seconds']:.1f} s after the process started" in proc.stdout.read()


def test_bad_scene_exits_2_with_the_reason(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('spacng: 1\n')
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={bad}'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'spacng: unknown key' in out.stderr and 'Traceback' not in out.stderr


def test_an_unknown_quality_preset_exits_2_naming_the_presets():
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', 'quality:=best'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'Traceback' not in out.stderr
    assert "quality: 'best' is not one of: fast, default, accurate" in out.stderr, out.stderr


def test_executable_is_where_ros2_run_looks_after_pip_install(tmp_path):
    prefix = tmp_path / 'prefix'
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps', '--no-build-isolation',
                    '--ignore-installed',  # else pip uninstalls the developer's editable install first
                    '--prefix', str(prefix), '.'], check=True, capture_output=True, timeout=300)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix),
               PYTHONPATH=str(prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' /
                              'site-packages'),
               PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ['PATH'])
    find = ("from ament_index_python.packages import get_package_prefix; "
            "print(get_package_prefix('slime_ros'))")
    found = subprocess.run([sys.executable, '-c', find], env=env, capture_output=True, text=True, check=True)
    exe = os.path.join(found.stdout.strip(), 'lib', 'slime_ros', 'sim_node')
    assert os.access(exe, os.X_OK)
    scene = tmp_path / 'small.yaml'
    scene.write_text(SMALL)
    out = subprocess.run([exe, '--ros-args', '-p', f'scene:={scene}', '-p', 'max_steps:=5', '-p',
                          'real_time_factor:=0.0'], env=env, capture_output=True, text=True, timeout=120,
                         cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    replay = os.path.join(found.stdout.strip(), 'lib', 'slime_ros', 'replay')
    out = subprocess.run([replay, '--help'], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and '--to-rerun' in out.stdout, out.stderr


def test_help_lists_every_parameter_and_starts_no_node():
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--help'], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout.startswith('usage: sim_node'), out.stderr
    from slime_ros.ros.node import parameters
    assert all(f'  {name} (default ' in out.stdout for name, _, _ in parameters())
    assert 'steps of' not in out.stdout  # the summary a run prints: none ran
    ros_args = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', 'max_steps:=1',
                               '-p', 'real_time_factor:=0.0', '--help'], capture_output=True, text=True, timeout=120)
    assert 'usage: sim_node' not in ros_args.stdout  # after --ros-args, arguments are ROS's


def test_shipped_params_file_loads_and_declares_every_parameter(tmp_path):
    import yaml

    shipped = yaml.safe_load(open('config/sim_node.yaml'))['slime_sim']['ros__parameters']
    params = tmp_path / 'params.yaml'
    shipped.update(max_steps=3, real_time_factor=0.0, summary_path=str(tmp_path / 's.json'),
                   scene=os.path.abspath(shipped['scene']),
                   allowed_mesh_roots=[os.path.abspath(r) for r in shipped['allowed_mesh_roots']])
    params.write_text(yaml.safe_dump({'slime_sim': {'ros__parameters': shipped}}))
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '--params-file', str(params)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads((tmp_path / 's.json').read_text())['steps'] == 3
    from slime_ros.ros.node import parameters
    assert {name for name, _, _ in parameters()} == set(shipped), 'config/sim_node.yaml must list every parameter'


def test_send_keyframe_client_reports_the_nodes_verdict(ros, sim_node):
    clouds = Inbox(ros, PointCloud2, 'points')
    sim_node()
    assert spin_until(ros, lambda: clouds.items)

    def send(*args):
        return subprocess.run([sys.executable, '-m', 'slime_ros.ros.send_keyframe', *args, '--timeout', '60'],
                              capture_output=True, text=True, timeout=120)

    # far ahead: the client's own start-up (seconds on a loaded machine) must not carry the node past it
    ok = send(STAR, '--step', '100000', '--z', '0.03', '--scale', str(STAR_SCALE), '--id', '7')
    assert ok.returncode == 0 and 'keyframe_accepted send_keyframe/7' in ok.stdout, ok.stderr
    bad = send('README.md', '--step', '100000', '--id', '8')
    assert bad.returncode == 1 and 'outside the allowed roots' in bad.stderr  # the working directory is no root
    gone = send('--delete', '--id', '7')
    assert gone.returncode == 0 and 'keyframe_delete' in gone.stdout, gone.stderr
    for ns in ('mine', 'theirs'):  # a DELETEALL with a namespace clears that namespace only
        ok = send(STAR, '--step', '100000', '--z', '0.03', '--scale', str(STAR_SCALE), '--ns', ns, '--id', '1')
        assert ok.returncode == 0 and f'keyframe_accepted {ns}/1' in ok.stdout, ok.stderr
    assert send('--clear', '--ns', 'mine').returncode == 0
    assert send('--delete', '--ns', 'mine', '--id', '1').returncode == 1  # no longer there
    assert send('--delete', '--ns', 'theirs', '--id', '1').returncode == 0  # still there
    ok = send(STAR, '--step', '100000', '--z', '0.03', '--scale', str(STAR_SCALE), '--ns', 'theirs', '--id', '2')
    assert ok.returncode == 0 and send('--clear').returncode == 0  # without one: every namespace
    assert send('--delete', '--ns', 'theirs', '--id', '2').returncode == 1
    usage = send(STAR)
    assert usage.returncode == 2 and '--step or --time' in usage.stderr


def test_send_keyframe_without_a_node_says_none_listened(tmp_path):
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.send_keyframe', STAR, '--step', '100', '--timeout', '2',
                          '--topic', f'nobody_{os.getpid()}'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and 'no node subscribed to' in out.stderr and 'Traceback' not in out.stderr, out.stderr


def test_best_effort_subscribers_get_the_cloud_too(ros, sim_node):
    from rclpy.qos import qos_profile_sensor_data
    clouds = Inbox(ros, PointCloud2, 'points', qos_profile_sensor_data)
    sim_node()
    assert spin_until(ros, lambda: len(clouds.items) >= 5)


def test_keyframes_sent_before_the_node_starts_are_not_lost(ros, sim_node):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    pub.publish(marker(step=100_000, mid=42))  # nobody listens yet
    sim_node()
    assert spin_until(ros, lambda: any(s['id'] == 'test/42' for s in statuses(status, 'keyframe_accepted')))


def test_the_node_records_what_it_publishes_to_mcap(ros, sim_node, tmp_path):
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    bag = tmp_path / 'node.mcap'
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    pub.publish(marker(step=100_000, mid=5))
    # 30 steps in 6 s of wall time (the node keeps that clock, catching up after a slow step): the latched
    # marker must be discovered, sampled and paired in the worker before the run ends, on a busy machine too
    proc = sim_node('max_steps:=30', f'record_mcap:={bag}', rtf='0.01')
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    counts, times = _counts_and_times(bag, '/points')
    assert counts['/points'] == 30 and counts['/clock'] == 30 and counts['/keyframes'] == 1
    assert counts['/slime_sim/status'] >= 2 and 1 <= counts['/slime_sim/rms'] <= 30  # once a keyframe is in
    assert times == [round(k * 0.002 * 1e9) for k in range(1, 31)]
    with AnyReader([Path(bag)]) as reader:
        con = next(c for c in reader.connections if c.topic == '/points')
        first = reader.deserialize(next(raw for c, _, raw in reader.messages([con])), con.msgtype)
        assert first.width == 257
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(bag, 'rb') as f:  # the second reader: mcap_ros2 decodes every message from the schemas in the file
        decoded = [(c.topic, d) for _, c, _, d in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages()]
    assert sum(1 for t, _ in decoded if t == '/points') == 30
    assert all(d.width == 257 for t, d in decoded if t == '/points')
    assert {t for t, _ in decoded} >= {'/points', '/clock', '/keyframes', '/slime_sim/status', '/slime_sim/rms',
                                       '/slime_sim/kinetic_energy', '/slime_sim/keyframe_points'}


def test_publish_rate_thins_the_clouds_and_their_recording_but_no_other_topic(sim_node, tmp_path):
    bag = tmp_path / 'node.mcap'
    proc = sim_node('max_steps:=30', f'record_mcap:={bag}', 'publish_rate:=100.0', rtf='0.0')
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    counts, times = _counts_and_times(bag, '/points')
    assert counts['/clock'] == 30 and counts['/slime_sim/kinetic_energy'] == 30
    # 2 ms steps, 100 clouds a second: the first step of each 10 ms
    assert times == [round(k * 0.002 * 1e9) for k in (1, 5, 10, 15, 20, 25, 30)] and counts['/points'] == 7


def test_a_fast_body_draws_a_cfl_warning_on_the_status_topic(ros, tmp_path):
    fast = tmp_path / 'fast.yaml'
    fast.write_text(SMALL.replace('radius: 0.04}', 'radius: 0.04, velocity: [10, 0, 0]}'))
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = subprocess.Popen([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={fast}',
                             '-p', 'real_time_factor:=0.2'], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert spin_until(ros, lambda: statuses(status, 'warning'))
        assert 'CFL number' in statuses(status, 'warning')[0]['reason']
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)


def test_a_failed_health_check_is_an_unstable_status_with_the_report_and_exit_1(tmp_path):
    """The status is read from the node's own log of what it published: a listener may not have
    been matched yet when a run blows up in its first steps."""
    from slime_ros.logs.mcap_log import decode, messages as logged
    stiff = tmp_path / 'stiff.yaml'
    stiff.write_text(SMALL.replace('time: {dt: 0.002}', 'time: {dt: 0.004}').replace('sph: {}', 'sph: {sound_speed: 30.0}'))
    proc = subprocess.Popen([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={stiff}',
                             '-p', 'real_time_factor:=0.0', '-p', f'summary_path:={tmp_path / "s.json"}',
                             '-p', f'record_mcap:={tmp_path / "run.mcap"}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.wait(timeout=60) == 1, proc.stderr.read()
    events = [json.loads(decode(s, m).data) for _, s, m in logged(str(tmp_path / 'run.mcap'), ['/slime_sim/status'])]
    event = next(e for e in events if e['event'] == 'unstable')
    assert event['report']['check'] in ('speed', 'non-finite') and event['report']['particles']
    assert 'lower time.dt' in event['reason']
    summary = json.loads((tmp_path / 's.json').read_text())
    assert summary['unstable']['step'] == event['report']['step']
    last = [decode(s, m) for _, s, m in logged(str(tmp_path / 'run.mcap'), ['/diagnostics'])][-1]
    simulation = next(s for s in last.status if s.name.endswith(': simulation'))
    assert simulation.level == simulation.ERROR and 'health check failed' in simulation.message


def test_real_time_factor_1_keeps_the_wall_clock_and_says_so(ros, sim_node):
    """A scene far cheaper than real time (10 ms steps of 257 particles): /clock advances with the wall
    clock, and the running status reports the factor made and no lag."""
    clock = Inbox(ros, Clock, '/clock')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    # 0.5 s status windows (status_every 50): one slow step and its catch-up barely move the factor
    sim_node('status_every:=50', rtf='1.0', text=SMALL.replace('time: {dt: 0.002}', 'time: {dt: 0.01}'))
    assert spin_until(ros, lambda: len(clock.items) >= 20)
    start_wall, start_sim = time.monotonic(), _seconds(clock.items[-1].clock)
    assert spin_until(ros, lambda: time.monotonic() - start_wall > 3.0, 10) is True
    simulated = _seconds(clock.items[-1].clock) - start_sim
    assert 0.85 * 3.0 < simulated < 1.15 * 3.0  # the wall clock held, within what spinning the listener adds
    running = statuses(status, 'running')[-3:]
    assert all(abs(s['real_time_factor'] - 1.0) < 0.25 and s['real_time_factor_asked'] == 1.0 for s in running)
    assert all(s['behind_seconds'] < 0.05 for s in running)
    assert not [s for s in statuses(status, 'warning') if 'behind the clock' in s['reason']]


def test_falling_behind_the_clock_is_a_warning_with_the_figures(ros, sim_node):
    """100 times real time at 2 ms steps (50,000 steps a second) cannot be kept: the status says so, with
    the factor made, the one asked and a lag that grows."""
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    sim_node(rtf='100.0')
    behind = lambda: [s for s in statuses(status, 'warning') if 'behind the clock' in s['reason']]  # noqa: E731
    assert spin_until(ros, lambda: len(behind()) >= 3)
    first, last = behind()[0], behind()[-1]
    assert first['real_time_factor_asked'] == 100.0 and 0.0 < first['real_time_factor'] < 100.0
    assert last['behind_seconds'] > first['behind_seconds'] > 2 * 0.002
    assert 'lower real_time_factor' in first['reason']
    assert statuses(status, 'running')[-1]['behind_seconds'] > 0.0


def _counts_and_times(bag, topic):
    """Messages per topic in an MCAP log, and the log times of `topic`'s (rosbags' reader)."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    with AnyReader([Path(bag)]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        return counts, [t for _, t, _ in reader.messages([c for c in reader.connections if c.topic == topic])]


def _seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def test_scene_keyframes_become_latched_target_markers_and_the_log_is_what_ros2_bag_record_writes(ros, sim_node,
                                                                                               tmp_path):
    import pathlib

    import trimesh
    import yaml
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from slime_ros.topics.outputs import TOPICS, resolve
    scene = SMALL + (f'keyframes: [{{id: star, mesh: {STAR}, step: 40, fit_volume: true, position: [0, 0, 0.03],'
                     ' orientation: [0.9239, 0, 0, 0.3827]}]\ncontrol: {method: reference}\n')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = sim_node(f'record_mcap:={tmp_path / "run.mcap"}', text=scene)
    assert spin_until(ros, lambda: statuses(status, 'keyframe_started'))
    target = Inbox(ros, Marker, '/slime_sim/keyframe_target', LATCHED)  # joins after the keyframe started
    points = Inbox(ros, PointCloud2, '/slime_sim/keyframe_points', LATCHED)
    assert spin_until(ros, lambda: target.items and points.items)
    topics = [resolve(name) for name, _, _ in TOPICS.values()]
    assert spin_until(ros, lambda: all(ros.get_publishers_info_by_topic(t) for t in topics))
    graph = {t: ros.get_publishers_info_by_topic(t)[0] for t in topics}  # what ros2 bag record takes
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 0, proc.stderr.read()

    (marker,) = target.items
    assert marker.type == Marker.MESH_RESOURCE and marker.mesh_resource == pathlib.Path(STAR).as_uri()
    assert marker.text == 'star' and marker.header.frame_id == 'world'
    particles = messages.cloud_to_array(points.items[0])
    assert particles.dtype.names == ('x', 'y', 'z', 'body')  # no all-NaN density
    shown = trimesh.load(STAR)  # drawn as RViz draws it: the file, scaled, then posed
    shown.apply_scale(marker.scale.x)
    q, p = marker.pose.orientation, marker.pose.position
    pose = trimesh.transformations.quaternion_matrix([q.w, q.x, q.y, q.z])
    pose[:3, 3] = p.x, p.y, p.z
    shown.apply_transform(pose)
    inside = shown.contains(np.stack([particles['x'], particles['y'], particles['z']], axis=1).astype(np.float64))
    assert inside.mean() > 0.97

    with open(tmp_path / 'run.mcap', 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        logged = [deserialize_message(m.data, Marker) for _, c, m in reader.iter_messages(
            topics=['/slime_sim/keyframe_target'])]
    assert [(m.mesh_resource, m.pose, m.scale) for m in logged] == [(marker.mesh_resource, marker.pose, marker.scale)]
    channels = {c.topic: c for c in summary.channels.values()}
    for topic, info in graph.items():  # rosbag2 (Jazzy) records the publisher's QoS and type hash as the graph has them
        meta = channels[topic].metadata
        assert meta['topic_type_hash'] == str(info.topic_type_hash), topic
        qos, offered = yaml.safe_load(meta['offered_qos_profiles'])[0], info.qos_profile
        duration = {name: {'sec': d.nanoseconds // 10**9, 'nsec': d.nanoseconds % 10**9} for name, d in (
            ('deadline', offered.deadline), ('lifespan', offered.lifespan),
            ('liveliness_lease_duration', offered.liveliness_lease_duration))}
        assert qos == {'history': offered.history.name.lower(), 'depth': offered.depth,
                       'reliability': offered.reliability.name.lower(), 'durability': offered.durability.name.lower(),
                       'liveliness': offered.liveliness.name.lower(),
                       'avoid_ros_namespace_conventions': offered.avoid_ros_namespace_conventions, **duration}, topic


def test_demanding_keyframes_from_another_node_are_reached_late_and_never_stop_it(ros, sim_node):
    """test/stability/test_demanding_keyframes.py's cases sent by an rclpy client, one after another, each
    due 0.15 s of simulated time ahead: far to the side, high above the floor, upside down and away, then a
    chain of three 0.1 s apart. The node says each is late, reaches each, and is still running."""
    import yaml
    from simhelpers import UPSIDE_DOWN, demanding_scene
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    node = sim_node(rtf='0.03', text=yaml.safe_dump(demanding_scene([])))  # 0.15 s ahead = 5 s of wall time
    pub = ros.create_publisher(Marker, 'keyframes', LATCHED)
    scale = (0.9e-3 / 0.01) ** (1 / 3)  # the star at the ball's volume (about 0.9 l)

    def send(mid, ahead, x=0.0, y=0.0, z=0.03, flip=False):
        m = marker(step=max(s['step'] for s in statuses(status, 'running')) + ahead, scale=scale, mid=mid, z=z)
        m.pose.position.x, m.pose.position.y = x, y
        if flip:
            m.pose.orientation.w, m.pose.orientation.x = UPSIDE_DOWN[0], UPSIDE_DOWN[1]
        pub.publish(m)
        return f'test/{mid}'

    def reached_late(ids, timeout=120):
        done = lambda: {s['id'] for s in statuses(status, 'keyframe_reached_late')} >= set(ids)  # noqa: E731
        return spin_until(ros, lambda: done() or statuses(status, 'unstable'), timeout) and done()

    assert spin_until(ros, lambda: statuses(status, 'running'), 60)
    cases = [dict(x=0.45), dict(z=0.6), dict(x=-0.4, flip=True)]
    rounds = []
    for mid, case in enumerate(cases, 1):  # one at a time, each sent when the one before was reached
        rounds.append(send(mid, 9, **case))
        assert reached_late(rounds[-1:]), json.dumps([json.loads(m.data) for m in status.items if 'running' not in m.data])
    chain = [send(4, 9, x=0.4), send(5, 15, x=-0.4, z=0.5), send(6, 21, y=0.4, flip=True)]
    assert reached_late(chain)
    ids = rounds + chain
    late = {s['id'] for s in statuses(status, 'keyframe_late')}
    assert late >= set(ids)  # each announced
    assert {s['id'] for s in statuses(status, 'keyframe_accepted')} >= set(ids)
    assert not statuses(status, 'unstable') and node.poll() is None
    node.send_signal(signal.SIGINT)
    assert node.wait(timeout=30) == 0


def test_a_scene_of_two_materials_publishes_each_particles_material_and_names_them(sim_node, tmp_path):
    """The light slime on the heavy one (config/scenes/layers.yaml) on the node: every cloud's material field
    gives each body's material, /diagnostics names the values, and the log converts to rerun's points by
    material, each class named."""
    from slime_ros.logs import mcap_log
    from simhelpers import rrd_rows
    bag = tmp_path / 'node.mcap'
    with open('config/scenes/layers.yaml', encoding='utf-8') as f:
        text = f.read()
    proc = sim_node('max_steps:=12', f'record_mcap:={bag}', rtf='0.0', text=text)
    assert proc.wait(timeout=120) == 0, proc.stderr.read()
    clouds = [value for what, _, value in mcap_log.drawn(str(bag)) if what == 'cloud']
    named = [value for what, _, value in mcap_log.drawn(str(bag)) if what == 'materials']
    assert len(clouds) == 12 and named[0] == ['scene', 'heavy', 'light']
    xyz, _, material = clouds[-1]
    assert sorted(np.unique(material).tolist()) == [1, 2]
    assert xyz[material == 2, 2].mean() > xyz[material == 1, 2].mean()  # the light one on top
    out = tmp_path / 'converted.rrd'
    assert mcap_log.to_rerun(str(bag), str(out)) == 12
    rows = rrd_rows(out)
    ids = {v for b in rows['/slime/materials'] if 'Points3D:class_ids' in b.schema.names
           for row in b.column('Points3D:class_ids').to_pylist() if row for v in row}
    assert ids == {1, 2}
    labels = [b for b in rows['/slime/materials'] if any('AnnotationContext' in n for n in b.schema.names)]
    assert labels and 'light' in str(labels[0])
