"""sim_node's ~/reset, ~/pause and ~/step through rclpy clients against a running node: a reset episode is the
first one bit for bit (one thread) and the recordings keep every episode apart; pause holds /clock, step takes
exactly one step and says which; requests at bad moments (a step while running, a reset while a keyframe loads,
a pause while paused) answer clearly and change nothing they should not."""
import json
import signal
import subprocess
import sys

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from rosgraph import Inbox, call, marker, open_sheet, spin_until, statuses
from simhelpers import rerun_verify, rrd_rows
from slime_ros.logs import mcap_log
from slime_ros.topics.outputs import LATCHED

STEPS = 12  # compared in each episode


def stop(proc):
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


def step(ros, n=1):
    """n ~/step calls; the last response."""
    for _ in range(n):
        got = call(ros, Trigger, 'step', Trigger.Request())
        assert got.success, got.message
    return got


def logged(path, topic):
    """(log time ns, decoded message, raw bytes) of one topic of an MCAP log, in log-time order."""
    return [(m.log_time, mcap_log.decode(s, m), m.data) for _, s, m in mcap_log.messages(path, [topic])]


def test_a_reset_episode_is_the_first_bit_for_bit_and_the_recordings_keep_the_episodes_apart(
        ros, sim_node, tmp_path, monkeypatch):
    """Episode 1 runs from the start; paused, reset, STEPS steps (episode 2); a keyframe sent and stepped to;
    reset again, STEPS steps (episode 3): the clouds of the three episodes' first STEPS steps are the same
    bytes, the keyframe is gone with its episode, the log's times keep rising and its summary, the replay
    tool and the rerun file tell the episodes apart."""
    monkeypatch.setenv('NUMBA_NUM_THREADS', '1')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = sim_node(f'record_mcap:={tmp_path / "run.mcap"}', f'record_rrd:={tmp_path / "run.rrd"}', rtf='0.5')
    assert spin_until(ros, lambda: any(s['step'] >= 2 * STEPS for s in statuses(status, 'running')))  # episode 1
    assert call(ros, SetBool, 'pause', SetBool.Request(data=True)).success
    reset = call(ros, Trigger, 'reset', Trigger.Request())
    assert reset.success and 'episode 2' in reset.message and 'paused' in reset.message, reset.message
    assert 'step 1 at 0.002 s of episode 2' in step(ros).message
    step(ros, STEPS - 1)
    pub = ros.create_publisher(type(marker()), 'keyframes', LATCHED)
    pub.publish(marker(step=40))
    assert spin_until(ros, lambda: statuses(status, 'keyframe_accepted'))
    step(ros, 10)
    assert call(ros, Trigger, 'reset', Trigger.Request()).success
    step(ros, STEPS)
    code, _, err = stop(proc)
    assert code == 0 and 'Traceback' not in err, err

    run = tmp_path / 'run.mcap'
    resets = statuses(status, 'reset')
    assert [r['episode'] for r in resets] == [2, 3] and resets[0]['paused'] and resets[1]['previous_steps'] == 22
    starts = [t for t, msg, _ in logged(run, '/slime_sim/status') if json.loads(msg.data)['event'] == 'reset']
    clouds = logged(run, '/points')
    # each cloud's points as bytes (x, y, z, speed, density, body); the serialized message is not compared: rclpy
    # leaves the CDR alignment padding after each field name unset, so it differs from message to message
    episodes = [[bytes(msg.data) for t, msg, _ in clouds if lo <= t < hi]
                for lo, hi in zip([0] + starts, starts + [2**63])]
    assert [len(e) for e in episodes[1:]] == [STEPS + 10, STEPS]
    assert episodes[0][:STEPS] == episodes[1][:STEPS] == episodes[2][:STEPS]
    assert episodes[1][-1] != episodes[0][STEPS + 9]  # the keyframe steered episode 2 on (and not 3)
    clock = [(t, msg.clock.sec * 10**9 + msg.clock.nanosec) for t, msg, _ in logged(run, '/clock')]
    assert all(a[0] < b[0] for a, b in zip(clock, clock[1:]))  # the log's times rise through the resets
    assert [c for t, c in clock if t > starts[-1]][:2] == [2_000_000, 4_000_000]  # /clock itself starts over
    info = mcap_log.summarize(str(run))
    assert [e['episode'] for e in info['episodes']] == [1, 2, 3]
    out = subprocess.run([sys.executable, '-m', 'slime_ros.logs.replay', str(run), '--summary'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and '3 episodes' in out.stdout, out.stdout + out.stderr
    passed, text = rerun_verify(tmp_path / 'run.rrd', tmp_path)
    assert passed, text
    rows = rrd_rows(tmp_path / 'run.rrd')
    assert len(rows['/episodes']) >= 1
    mcap_log.to_rerun(str(run), str(tmp_path / 'converted.rrd'))  # the log converted shows them too
    assert len(rrd_rows(tmp_path / 'converted.rrd')['/episodes']) >= 1


def test_pause_holds_the_clock_step_takes_one_and_bad_moments_change_nothing(ros, sim_node):
    clock = Inbox(ros, Clock, '/clock', 100)
    clouds = Inbox(ros, PointCloud2, 'points', 100)
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = sim_node(rtf='0.5')
    assert spin_until(ros, lambda: len(clock.items) >= 10)
    refused = call(ros, Trigger, 'step', Trigger.Request())
    assert not refused.success and '~/pause' in refused.message, refused.message
    assert call(ros, SetBool, 'pause', SetBool.Request(data=True)).success
    again = call(ros, SetBool, 'pause', SetBool.Request(data=True))
    assert again.success and 'already paused' in again.message
    spin_until(ros, lambda: False, 0.5)  # what was in flight arrives
    held = len(clock.items)
    spin_until(ros, lambda: False, 2.0)
    assert len(clock.items) == held  # no step, no /clock while paused
    last = clock.items[-1].clock
    got = step(ros)
    want = last.sec * 10**9 + last.nanosec + 2_000_000
    assert f'at {want * 1e-9:.6g} s' in got.message, (got.message, want)
    stamps = lambda: {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in clouds.items}  # noqa: E731
    assert spin_until(ros, lambda: want in stamps(), 10)
    spin_until(ros, lambda: False, 0.5)
    assert len(clock.items) == held + 1  # exactly one step
    assert call(ros, SetBool, 'pause', SetBool.Request(data=False)).success
    assert spin_until(ros, lambda: len(clock.items) >= held + 20)
    assert spin_until(ros, lambda: statuses(status, 'resumed'))  # a status may come after the answer
    assert [s['event'] for s in statuses(status, 'paused') + statuses(status, 'resumed')] == ['paused', 'resumed']
    assert spin_until(ros, lambda: [s for s in statuses(status, 'running') if s['time'] > want * 1e-9])
    after = [s for s in statuses(status, 'running') if s['time'] > want * 1e-9][0]
    assert after['behind_seconds'] < 0.5  # resumed from its time: no catch-up for the 2.5 s it was held
    code, _, err = stop(proc)
    assert code == 0 and 'Traceback' not in err, err


def test_a_reset_while_a_keyframe_loads_drops_it_with_the_reason_and_the_new_episode_runs(
        ros, sim_node, tmp_path):
    open_sheet(tmp_path / 'sheet.stl', 120_000)  # seconds of CPU in the worker
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clock = Inbox(ros, Clock, '/clock', 100)
    proc = sim_node('max_mesh_seconds:=20.0', f'allowed_mesh_roots:={json.dumps([str(tmp_path)])}', rtf='0.5')
    assert spin_until(ros, lambda: statuses(status, 'running'))
    pub = ros.create_publisher(type(marker()), 'keyframes', LATCHED)
    pub.publish(marker(path=str(tmp_path / 'sheet.stl'), step=20_000, scale=1.0, mid=7))
    assert spin_until(ros, lambda: statuses(status, 'keyframe_loading'))
    got = call(ros, Trigger, 'reset', Trigger.Request())
    assert got.success, got.message
    assert spin_until(ros, lambda: statuses(status, 'reset'))  # the status may come after the answer
    (reset,) = statuses(status, 'reset')
    assert reset['keyframes_dropped'] == ['test/7']
    assert spin_until(ros, lambda: statuses(status, 'keyframe_rejected'))
    (rejected,) = statuses(status, 'keyframe_rejected')
    assert rejected['id'] == 'test/7' and '~/reset' in rejected['reason']
    n = len(clock.items)
    assert spin_until(ros, lambda: len(clock.items) >= n + 20)  # the new episode runs on, not paused
    code, _, err = stop(proc)
    assert code == 0 and 'Traceback' not in err, err
