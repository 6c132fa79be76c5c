"""Colliders moved by another node: sim_node follows the PoseStamped and TwistStamped a client sends, refuses
bad ones with a reason on ~/status (the collider stays where it was), publishes each collider's wrench and
markers, and records all of it."""
import math
import signal

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from rosgraph import SMALL, Inbox, spin_until, statuses
from slime_ros.logs import mcap_log
from slime_ros.topics.outputs import LATCHED

HAND = (0.0, 0.0, 0.2)  # where the hand starts: above the ball (radius 4 cm, resting on the floor)
SCENE = SMALL + f"""  colliders:
    shapes:
      - {{name: hand, shape: sphere, radius: 0.03, position: [{HAND[0]}, {HAND[1]}, {HAND[2]}]}}
      - {{name: table, shape: box, size: [0.2, 0.2, 0.02], position: [0.15, 0.0, 0.35]}}
"""


def pose(z, frame='world', q=(1.0, 0.0, 0.0, 0.0), x=0.0):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.z = x, z
    msg.pose.orientation.w, msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z = q
    return msg


def hand_z(markers):
    return next(m.pose.position.z for m in markers.items[-1].markers if m.ns == 'hand')


def test_a_hand_pressed_down_on_the_slime_feels_it_push_back(ros, sim_node, tmp_path):
    """The ball (alpha 0.2) slumps from 10 cm to 3 cm tall in its first simulated second, and when the poses
    arrive depends on the machine: the hand goes down to 5 mm above the floor, into the slime however far it
    has flowed. The push lasts about a tenth of a simulated second, and a listener on a busy machine can miss
    it (a reliable publisher keeping 5 messages overwrites those not yet taken): the force is read from the
    node's log, which holds every wrench published, and the live topic is checked to carry them."""
    bag = tmp_path / 'pressed.mcap'
    wrench = Inbox(ros, WrenchStamped, '/slime_sim/colliders/hand/wrench')
    markers = Inbox(ros, MarkerArray, '/slime_sim/colliders')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    poses = ros.create_publisher(PoseStamped, 'colliders/hand/pose', 10)
    proc = sim_node(f'record_mcap:={bag}', text=SCENE)
    assert spin_until(ros, lambda: statuses(status, 'running') and markers.items)
    assert {m.ns for m in markers.items[-1].markers} == {'hand', 'table'}
    for z in np.linspace(0.2, 0.035, 12):  # 1.5 cm a message, down to 5 mm over the floor
        poses.publish(pose(float(z)))
        spin_until(ros, lambda: False, 0.05)
    assert spin_until(ros, lambda: markers.items and abs(hand_z(markers) - 0.035) < 1e-9)
    seen = len(markers.items)
    assert spin_until(ros, lambda: len(markers.items) > seen + 100)  # 0.2 simulated s: the push is over
    assert wrench.items and {w.header.frame_id for w in wrench.items} == {'world'}
    assert not statuses(status, 'collider_rejected')
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    forces = [mcap_log.decode(s, m).wrench.force for c, s, m in mcap_log.messages(bag, ['/slime_sim/colliders/hand/wrench'])]
    pressed = max(forces, key=lambda f: f.z)
    assert pressed.z > 0.05 and abs(pressed.x) < pressed.z  # N: pushed up


def test_bad_poses_are_refused_with_reasons_and_move_nothing(ros, sim_node):
    markers = Inbox(ros, MarkerArray, '/slime_sim/colliders')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    poses = ros.create_publisher(PoseStamped, 'colliders/hand/pose', 10)
    twists = ros.create_publisher(TwistStamped, 'colliders/hand/twist', 10)
    proc = sim_node(text=SCENE)
    assert spin_until(ros, lambda: statuses(status, 'running') and markers.items)
    fast = TwistStamped()
    fast.header.frame_id = 'world'
    fast.twist.linear.x = 1000.0
    bad = [(poses, pose(0.1, frame='base_link')), (poses, pose(math.nan)), (poses, pose(0.1, q=(0.0, 0.0, 0.0, 0.0))),
           (poses, pose(0.2, x=5.0)), (twists, fast)]
    for k, (publisher, msg) in enumerate(bad):  # a status period apart: ~/status gets one refusal per collider in each
        publisher.publish(msg)
        assert spin_until(ros, lambda: len(statuses(status, 'collider_rejected')) == k + 1)
        seen = len(statuses(status, 'running'))
        assert spin_until(ros, lambda: len(statuses(status, 'running')) > seen + 1)
    reasons = [s['reason'] for s in statuses(status, 'collider_rejected')]
    for part in ("frame 'base_link', but the node works in 'world'", 'not three finite numbers',
                 'not a rotation', 'over max_jump', 'moves it over max_jump'):
        assert any(part in r for r in reasons), (part, reasons)
    assert {s['collider'] for s in statuses(status, 'collider_rejected')} == {'hand'}
    steps = statuses(status, 'running')[-1]['step']
    assert spin_until(ros, lambda: statuses(status, 'running')[-1]['step'] > steps + 20)
    assert hand_z(markers) == HAND[2] and proc.poll() is None
    assert statuses(status, 'running')[-1]['collider_commands'] == {'accepted': 0, 'rejected': 5}


def test_a_stream_of_bad_poses_is_counted_but_does_not_flood_the_status(ros, sim_node):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    poses = ros.create_publisher(PoseStamped, 'colliders/hand/pose', 100)
    proc = sim_node('status_every:=100', text=SCENE)
    assert spin_until(ros, lambda: statuses(status, 'running'))
    for _ in range(40):
        poses.publish(pose(math.nan))
        spin_until(ros, lambda: False, 0.01)
    assert spin_until(ros, lambda: statuses(status, 'running')[-1]['collider_commands']['rejected'] == 40)
    told = len(statuses(status, 'collider_rejected'))
    assert 1 <= told <= 20 and proc.poll() is None, told


def test_a_twist_moves_the_hand_until_a_pose_stops_it(ros, sim_node):
    markers = Inbox(ros, MarkerArray, '/slime_sim/colliders')
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    twists = ros.create_publisher(TwistStamped, 'colliders/hand/twist', 10)
    poses = ros.create_publisher(PoseStamped, 'colliders/hand/pose', 10)
    sim_node(text=SCENE)
    assert spin_until(ros, lambda: statuses(status, 'running') and markers.items)
    up = TwistStamped()
    up.header.frame_id = 'world'
    up.twist.linear.z = 0.5
    twists.publish(up)
    assert spin_until(ros, lambda: hand_z(markers) > HAND[2] + 0.02)
    poses.publish(pose(0.3))
    assert spin_until(ros, lambda: abs(hand_z(markers) - 0.3) < 1e-9)
    seen = len(markers.items)
    assert spin_until(ros, lambda: len(markers.items) > seen + 10) and abs(hand_z(markers) - 0.3) < 1e-9


def test_the_log_holds_the_poses_received_and_the_markers_and_wrenches_published(ros, sim_node, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag = tmp_path / 'colliders.mcap'
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    poses = ros.create_publisher(PoseStamped, 'colliders/hand/pose', 10)
    proc = sim_node(f'record_mcap:={bag}', 'max_steps:=400', rtf='0.05', text=SCENE)  # 16 s
    assert spin_until(ros, lambda: statuses(status, 'running'))
    for z in (0.19, 0.18, 0.17):
        poses.publish(pose(z))
        spin_until(ros, lambda: False, 0.1)
    assert proc.wait(timeout=120) == 0, proc.stderr.read()
    with open(bag, 'rb') as f:
        decoded = [(c.topic, d) for _, c, _, d in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages()]
    topics = {t for t, _ in decoded}
    assert {'/colliders/hand/pose', '/slime_sim/colliders', '/slime_sim/colliders/hand/wrench',
            '/slime_sim/colliders/table/wrench'} <= topics
    assert sorted(round(d.pose.position.z, 6) for t, d in decoded if t == '/colliders/hand/pose') == [0.17, 0.18, 0.19]
    assert sum(1 for t, _ in decoded if t == '/slime_sim/colliders/hand/wrench') == 400


def test_send_pose_moves_a_collider_and_reports_the_force_or_the_refusal(ros, sim_node):
    import subprocess
    import sys
    markers = Inbox(ros, MarkerArray, '/slime_sim/colliders')
    sim_node(text=SCENE)
    assert spin_until(ros, lambda: markers.items)

    def send(*args):
        return subprocess.run([sys.executable, '-m', 'slime_ros.ros.send_pose', *args, '--timeout', '60'],
                              capture_output=True, text=True, timeout=120)

    down = send('hand', '0', '0', '0.035', '--seconds', '0.5')  # 5 mm over the floor: into the slumped ball
    assert down.returncode == 0 and 'hand at (0.0, 0.0, 0.035)' in down.stdout, down.stderr
    pressed = float(down.stdout.split('N')[0].split()[-1])  # the mean force's z
    assert pressed > 0.0  # the slime under it pushes it up
    assert spin_until(ros, lambda: abs(hand_z(markers) - 0.035) < 1e-9)
    far = send('hand', '0', '0', '0.07', '--frame', 'map', '--seconds', '0')
    assert far.returncode == 1 and "frame 'map'" in far.stderr
    missing = send('foot', '0', '0', '0', '--timeout', '2')
    assert missing.returncode == 2 and "no collider 'foot'" in missing.stderr
