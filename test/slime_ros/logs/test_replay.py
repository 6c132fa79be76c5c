"""The replay tool on a real ROS 2 graph, and a recording node killed with SIGKILL."""
import json
import math
import pathlib
import signal
import subprocess
import sys
import time

import pytest
from mcap.reader import make_reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, String
from visualization_msgs.msg import Marker

from rosgraph import Inbox, spin_until, unpadded
from simhelpers import keyframed_ball, record_keyframed_run
from slime_ros.logs import mcap_log, replay
from slime_ros.topics.outputs import LATCHED

@pytest.fixture(scope='module')
def log(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('replay')
    return record_keyframed_run(tmp, 30, '--mcap', str(tmp / 'run.mcap')) / 'run.mcap'


def recorded(path, topic):
    with open(path, 'rb') as f:
        return [(m.log_time, bytes(m.data)) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def start_replay(path, *args):
    """Deep publisher queues, so that a test listener stalled by a busy machine still gets every message."""
    return subprocess.Popen([sys.executable, '-m', 'slime_ros.logs.replay', str(path), '--wait-for-subscribers', '20',
                             '--depth', '1000', *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_replay_sends_the_recorded_messages_in_order_with_their_timing(ros, log):
    clouds = Inbox(ros, PointCloud2, '/points', 100, raw=True)
    clock = Inbox(ros, Clock, '/clock', 100, raw=True)
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    keyframe = Inbox(ros, PointCloud2, '/slime_sim/keyframe_points', LATCHED, raw=True)
    target = Inbox(ros, Marker, '/slime_sim/keyframe_target', LATCHED)
    arrivals = []
    ros.create_subscription(PointCloud2, '/points', lambda m: arrivals.append(time.monotonic()), 100)
    proc = start_replay(log, '--rate', '0.25', '--topics', '/points', '/clock', '/slime_sim/status',
                        '/slime_sim/keyframe_points', '/slime_sim/keyframe_target')  # 30 steps of 2 ms at a quarter
    # speed: 0.23 s first to last
    assert spin_until(ros, lambda: len(clouds.items) >= 30 and len(clock.items) >= 30, timeout=60)
    assert proc.wait(timeout=30) == 0, proc.stderr.read()
    for topic, inbox in (('/points', clouds), ('/clock', clock)):
        sent = [data for _, data in recorded(log, topic)]
        assert [unpadded(w, r) for w, r in zip(inbox.items, sent)] == sent
    assert [json.loads(m.data)['event'] for m in status.items] == ['keyframe_started', 'keyframe_reached']
    sent = [d for _, d in recorded(log, '/slime_sim/keyframe_points')]
    assert len(sent) == 1 and [unpadded(w, r) for w, r in zip(keyframe.items, sent)] == sent
    assert spin_until(ros, lambda: target.items, timeout=10)
    (marker,) = target.items  # the scene's keyframe: its file, posed by the run
    assert marker.mesh_resource == pathlib.Path(keyframed_ball(30)['keyframes'][0]['mesh']).as_uri()
    assert marker.text == 'star' and marker.scale.x > 0 and marker.pose.orientation.w == 1.0
    assert arrivals[-1] - arrivals[0] >= 0.9 * 29 * 0.002 / 0.25  # never faster than the rate asks
    assert 'replay: ' in proc.stdout.read()


def test_replay_remaps_filters_and_starts_late_with_the_latched_state(ros, log):
    clouds = Inbox(ros, PointCloud2, '/slime/points', 100, raw=True)
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = start_replay(log, '--rate', '0.25', '--start', '0.045', '--remap', '/points:=/slime/points',
                        '--topics', '/points', '/slime_sim/status')
    done = spin_until(ros, lambda: len(clouds.items) >= 7 and len(status.items) >= 2, timeout=60)
    assert done, (len(clouds.items), [json.loads(m.data)['event'] for m in status.items], proc.poll())
    assert proc.wait(timeout=30) == 0, proc.stderr.read()
    late = [data for t, data in recorded(log, '/points') if t >= 2_000_000 + 45_000_000]  # 45 ms after the first
    assert len(late) == 7 and [unpadded(w, r) for w, r in zip(clouds.items, late)] == late  # steps 24..30
    events = [json.loads(m.data)['event'] for m in status.items]
    assert events == ['keyframe_started', 'keyframe_reached']  # both before step 24, sent first


def test_replay_loops_until_interrupted(ros, log):
    clouds = Inbox(ros, PointCloud2, '/points', 1000)
    proc = start_replay(log, '--rate', '1', '--loop', '--topics', '/points')
    assert spin_until(ros, lambda: len(clouds.items) >= 75, timeout=60)  # two and a half passes of 30
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 0, proc.stderr.read()
    stamps = [m.header.stamp.nanosec for m in clouds.items[:61]]
    assert stamps[:30] == stamps[30:60] and stamps[60] == stamps[0]  # each pass starts again from the first


def test_replay_makes_a_clock_for_a_log_without_one(ros, log, tmp_path):
    from slime_ros.logs.recording import McapRecorder
    bare = tmp_path / 'bare.mcap'
    energies = dict(recorded(log, '/slime_sim/kinetic_energy'))
    with McapRecorder(str(bare)) as rec:  # two messages at each time: one clock for each time
        for t, data in recorded(log, '/points')[:5]:
            rec.write('/points', 'sensor_msgs/msg/PointCloud2', data, t)
            rec.write('/slime_sim/kinetic_energy', 'std_msgs/msg/Float64', energies[t], t)
    clock = Inbox(ros, Clock, '/clock', 100)
    energy = Inbox(ros, Float64, '/slime_sim/kinetic_energy', 100)
    proc = start_replay(bare, '--rate', '0')
    assert spin_until(ros, lambda: len(clock.items) >= 5, timeout=60)
    assert proc.wait(timeout=30) == 0
    assert spin_until(ros, lambda: len(energy.items) >= 5, timeout=10)
    assert [c.clock.nanosec for c in clock.items] == [t for t, _ in recorded(log, '/points')[:5]]


def test_replay_summary_conversion_and_errors_from_the_command_line(log, tmp_path, capsys):
    assert replay.main([str(log), '--summary']) == 0
    out = capsys.readouterr().out
    assert '/points' in out and "keyframe 'star' at step 20" in out
    assert replay.main([str(log), '--to-rerun', str(tmp_path / 'r.rrd')]) == 0
    assert '30 clouds' in capsys.readouterr().out and (tmp_path / 'r.rrd').stat().st_size > 0
    assert replay.main([str(tmp_path / 'nope.mcap'), '--summary']) == 1
    assert 'cannot open' in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        replay.main([str(log), '--remap', 'points'])
    assert stop.value.code == 2
    assert 'FROM:=TO' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        replay.main([str(log), '--rate', '-1'])


def test_a_recording_node_killed_with_sigkill_leaves_a_recoverable_log(ros, sim_node, tmp_path):
    """Everything the node published before the kill, but at most about one chunk, is recovered byte for byte."""
    bag = tmp_path / 'killed.mcap'
    chunk = 32768
    clouds = Inbox(ros, PointCloud2, 'points', 1000, raw=True)
    proc = sim_node(f'record_mcap:={bag}', f'record_chunk_bytes:={chunk}', rtf='1.0')
    assert spin_until(ros, lambda: len(clouds.items) >= 60, timeout=90)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    received = list(clouds.items)
    with pytest.raises(mcap_log.LogError, match='--recover'):
        mcap_log.summarize(str(bag))
    result = mcap_log.recover(str(bag), str(tmp_path / 'fixed.mcap'))
    assert result['damage'] is not None
    kept = [data for _, data in recorded(tmp_path / 'fixed.mcap', '/points')]
    # the listener misses the clouds published before discovery matched it: line up on its first one
    first = next((i for i, r in enumerate(kept) if unpadded(received[0], r) == r), None)
    assert first is not None, 'the first cloud received is not in the recovered log'
    kept = kept[first:]
    # the bytes published, in order: each cloud received is in the log, in the order received, but for the
    # open chunk's at the end. The log may hold clouds the listener never got: behind a reliable writer of
    # depth 5 at 500 clouds a second, a listener on a loaded machine can miss one; the log does not.
    found, at = 0, 0
    for wire in received:
        while at < len(kept) and unpadded(wire, kept[at]) != kept[at]:
            at += 1
        if at == len(kept):
            break
        found, at = found + 1, at + 1
    open_chunk = math.ceil(chunk / len(kept[0])) + 1  # most steps a chunk can hold (their clouds alone fill it)
    assert found >= len(received) - open_chunk, (found, len(received), len(kept), open_chunk)


def test_a_topic_recorded_without_its_depth_replays_with_the_nodes_own_or_the_players_default():
    from slime_ros.logs.recording import qos_profile
    from slime_ros.topics.outputs import STATUS, STREAM
    recorded = qos_profile(transient_local=True)  # as rosbag2 records it: depth 0
    assert recorded['depth'] == 0
    assert replay.depth_of('/slime_sim/status', recorded) == STATUS.depth  # every verdict for a late joiner
    assert replay.depth_of('/points', recorded) == STREAM.depth
    assert replay.depth_of('/someone/else', recorded) == 10  # ros2 bag play's
    assert replay.depth_of('/slime_sim/status', {**recorded, 'depth': 7}) == 7  # a depth that was recorded
