"""sim_node's /diagnostics through a listener: the first array at start, one about every second after, a part
at WARN while something in it needs the user (a rejected keyframe, a refused collider pose) and back to OK after,
the paused simulation told as such, and every array recorded in the MCAP log."""
import signal

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String
from std_srvs.srv import SetBool

from rosgraph import SMALL, Inbox, call, marker, spin_until, statuses
from slime_ros.logs import mcap_log
from slime_ros.topics.outputs import LATCHED

HAND = SMALL + """  colliders:
    shapes:
      - {name: hand, shape: sphere, radius: 0.03, position: [0.0, 0.0, 0.2]}
"""


def parts(array):
    return {s.name.split(': ', 1)[1]: s for s in array.status}


def stamp(array):
    return array.header.stamp.sec + 1e-9 * array.header.stamp.nanosec


def test_diagnostics_come_each_second_warn_on_what_needs_the_user_and_are_recorded(ros, sim_node, tmp_path):
    diagnostics = Inbox(ros, DiagnosticArray, '/diagnostics', 100)
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = sim_node(f'record_mcap:={tmp_path / "run.mcap"}', text=HAND)
    assert spin_until(ros, lambda: statuses(status, 'started') and len(diagnostics.items) >= 1)
    assert spin_until(ros, lambda: len(diagnostics.items) >= 4)
    times = [stamp(a) for a in diagnostics.items]
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert all(0.5 < g < 2.0 for g in gaps), gaps  # about once a second
    first = parts(diagnostics.items[-1])
    assert set(first) == {'simulation', 'keyframes', 'mesh worker', 'commands', 'recording'}
    assert {v.key: v.value for v in first['simulation'].values}['real_time_factor_asked'] == '0.5'
    assert first['keyframes'].level == first['commands'].level == DiagnosticStatus.OK
    assert str(tmp_path / 'run.mcap') in first['recording'].message

    ros.create_publisher(type(marker()), 'keyframes', LATCHED).publish(marker(path='/nope/missing.stl', mid=3))
    bad = PoseStamped()
    bad.header.frame_id = 'elsewhere'  # not the node's frame: refused
    ros.create_publisher(PoseStamped, 'colliders/hand/pose', 10).publish(bad)
    assert spin_until(ros, lambda: statuses(status, 'keyframe_rejected') and statuses(status, 'collider_rejected'))
    seen = len(diagnostics.items)
    assert spin_until(ros, lambda: any(parts(a)['keyframes'].level == DiagnosticStatus.WARN
                                       for a in diagnostics.items[seen - 1:]), 5)
    warned = next(a for a in diagnostics.items[seen - 1:] if parts(a)['keyframes'].level == DiagnosticStatus.WARN)
    assert '1 rejected' in parts(warned)['keyframes'].message
    assert spin_until(ros, lambda: any(parts(a)['commands'].level == DiagnosticStatus.WARN
                                       for a in diagnostics.items[seen - 1:]), 5)
    after = diagnostics.items.index(warned) + 1
    assert spin_until(ros, lambda: len(diagnostics.items) > after + 1)
    assert parts(diagnostics.items[after + 1])['keyframes'].level == DiagnosticStatus.OK  # nothing new since

    assert call(ros, SetBool, 'pause', SetBool.Request(data=True)).success
    seen = len(diagnostics.items)
    assert spin_until(ros, lambda: len(diagnostics.items) >= seen + 2)
    held = parts(diagnostics.items[-1])['simulation']
    assert held.level == DiagnosticStatus.OK and held.message.startswith('paused at step')
    assert {v.key: v.value for v in held.values}['real_time_factor_made'] == '0'

    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    recorded = list(mcap_log.messages(str(tmp_path / 'run.mcap'), ['/diagnostics']))
    assert len(recorded) >= len(diagnostics.items) - 1
    assert {s.name for _, s, _ in recorded} == {'diagnostic_msgs/msg/DiagnosticArray'}
