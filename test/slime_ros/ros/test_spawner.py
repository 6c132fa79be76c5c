"""sim_node's ~/spawn through a client: bodies of each shape added at their pose and stepping, a mesh body filled
in the worker, DELETE and DELETEALL by namespace, bodies that cannot be (outside the walls, under a keyframe)
refused with the reason and nothing changed, a spawn while paused stepped by ~/step and gone after ~/reset, a
keyframe steering a spawned body by its ns/id while another is spawned beside it (and dropped with it), and
every spawn marker recorded."""
import json

import numpy as np
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker

from rosgraph import STAR, Inbox, call, marker, spin_until, statuses
from slime_ros.logs import mcap_log
from slime_ros.topics import messages
from slime_ros.topics.outputs import LATCHED

BALL = 257  # particles of the small scene's ball


def body(kind, mid, position, scale, ns='episode', action=Marker.ADD, mesh=''):
    m = Marker(ns=ns, id=mid, type=kind, action=action, mesh_resource=mesh)
    m.scale.x, m.scale.y, m.scale.z = (float(s) for s in scale)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(p) for p in position)
    m.pose.orientation.w = 1.0
    return m


def verdicts(status, name):
    lines = [json.loads(m.data) for m in status.items]
    return [s for s in lines if s.get('id') == name and s['event'] in ('body_spawned', 'body_removed', 'spawn_rejected')]


def wait(ros, status, name, count=1):
    assert spin_until(ros, lambda: len(verdicts(status, name)) >= count, 60), name
    return verdicts(status, name)[count - 1]


def test_bodies_of_each_shape_are_spawned_step_and_are_removed_by_name_and_namespace(ros, sim_node, tmp_path):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clouds = Inbox(ros, PointCloud2, 'points')
    pub = ros.create_publisher(Marker, '/slime_sim/spawn', LATCHED)
    roots = json.dumps([str(tmp_path)])
    (tmp_path / 'star.stl').write_bytes(open(STAR, 'rb').read())
    proc = sim_node(f'record_mcap:={tmp_path / "run.mcap"}', f'allowed_mesh_roots:={roots}')
    assert spin_until(ros, lambda: statuses(status, 'running'))
    pub.publish(body(Marker.SPHERE, 1, (0.15, 0.15, 0.1), (0.06,) * 3))
    pub.publish(body(Marker.CUBE, 2, (-0.15, 0.15, 0.1), (0.05, 0.05, 0.05)))
    pub.publish(body(Marker.CYLINDER, 3, (0.15, -0.15, 0.1), (0.05, 0.05, 0.08), ns='tools'))
    pub.publish(body(Marker.SPHERE, 4, (0.0, 0.0, 0.48), (0.06,) * 3))  # through the lid
    pub.publish(body(Marker.MESH_RESOURCE, 5, (-0.15, -0.15, 0.1), (0.4,) * 3, mesh=str(tmp_path / 'star.stl')))
    got = [wait(ros, status, name) for name in ('episode/1', 'episode/2', 'tools/3', 'episode/4', 'episode/5')]
    assert [g['event'] for g in got] == ['body_spawned'] * 3 + ['spawn_rejected', 'body_spawned'], got
    assert 'outside the walls' in got[3]['reason']
    assert [g['shape'] for g in got if g['event'] == 'body_spawned'] == ['sphere', 'box', 'cylinder', 'mesh']
    assert got[1]['particles'] == 125 and got[4]['particles'] > 100
    total = BALL + sum(g['particles'] for g in got if g['event'] == 'body_spawned')
    assert got[4]['total_particles'] == total
    assert spin_until(ros, lambda: clouds.items and clouds.items[-1].width == total)
    first = messages.cloud_to_array(clouds.items[-1])
    assert set(first['body']) == {0, 1, 2, 3, 4}
    seen = len(clouds.items)
    assert spin_until(ros, lambda: len(clouds.items) > seen + 30)
    later = messages.cloud_to_array(clouds.items[-1])
    cube = later['body'] == 2
    assert later['z'][cube].mean() < 0.1 - 0.02  # spawned centred 10 cm up, it fell with the rest of the run

    pub.publish(body(Marker.SPHERE, 2, (0, 0, 0), (1, 1, 1), action=Marker.DELETE))
    assert wait(ros, status, 'episode/2', 2)['event'] == 'body_removed'
    pub.publish(body(Marker.SPHERE, 9, (0, 0, 0), (1, 1, 1), action=Marker.DELETE))
    assert 'no spawned body' in wait(ros, status, 'episode/9')['reason']
    pub.publish(body(Marker.SPHERE, 0, (0, 0, 0), (1, 1, 1), ns='episode', action=Marker.DELETEALL))
    assert wait(ros, status, 'episode/5', 2)['event'] == 'body_removed'
    assert spin_until(ros, lambda: clouds.items[-1].width == BALL + got[2]['particles'])  # tools/3 stays
    proc.send_signal(2)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    recorded = list(mcap_log.messages(str(tmp_path / 'run.mcap'), ['/slime_sim/spawn']))
    assert len(recorded) == 8


def test_a_spawn_while_paused_is_stepped_by_step_gone_after_reset_and_refused_under_a_keyframe(ros, sim_node):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clouds = Inbox(ros, PointCloud2, 'points', 100)
    pub = ros.create_publisher(Marker, '/slime_sim/spawn', LATCHED)
    proc = sim_node()
    assert spin_until(ros, lambda: statuses(status, 'running'))
    assert call(ros, SetBool, 'pause', SetBool.Request(data=True)).success
    pub.publish(body(Marker.CUBE, 1, (0.15, 0.15, 0.2), (0.05, 0.05, 0.05)))
    assert wait(ros, status, 'episode/1')['event'] == 'body_spawned'
    assert call(ros, Trigger, 'step', Trigger.Request()).success
    assert spin_until(ros, lambda: clouds.items and clouds.items[-1].width == BALL + 125)
    assert call(ros, Trigger, 'reset', Trigger.Request()).success
    assert call(ros, Trigger, 'step', Trigger.Request()).success
    assert spin_until(ros, lambda: clouds.items[-1].width == BALL)

    ros.create_publisher(Marker, 'keyframes', LATCHED).publish(marker(step=2000))
    assert spin_until(ros, lambda: statuses(status, 'keyframe_accepted'))
    pub.publish(body(Marker.CUBE, 2, (0.15, 0.15, 0.2), (0.05, 0.05, 0.05)))
    refused = wait(ros, status, 'episode/2')
    assert refused['event'] == 'spawn_rejected' and 'DELETEALL' in refused['reason'], refused
    x = messages.cloud_to_array(clouds.items[-1])
    assert call(ros, Trigger, 'step', Trigger.Request()).success
    assert spin_until(ros, lambda: len(messages.cloud_to_array(clouds.items[-1])) == len(x))
    assert np.isfinite(messages.cloud_to_array(clouds.items[-1])['z']).all()
    proc.send_signal(2)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()


def test_a_scenes_spawns_happen_on_the_node_and_one_that_cannot_is_skipped_with_a_warning(ros, sim_node):
    from rosgraph import SMALL
    text = SMALL + """spawns:
  - {time: 0.02, body: {shape: box, center: [0.15, 0.15, 0.1], size: [0.05, 0.05, 0.05]}}
  - {time: 0.04, body: {shape: sphere, center: [0.0, 0.0, 0.49], radius: 0.03}}
"""
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clouds = Inbox(ros, PointCloud2, 'points', 100)
    proc = sim_node(text=text)
    assert spin_until(ros, lambda: any(c.width == BALL + 125 for c in clouds.items))
    assert spin_until(ros, lambda: any('spawns was skipped' in s['reason'] for s in statuses(status, 'warning')))
    skipped = next(s for s in statuses(status, 'warning') if 'spawns was skipped' in s['reason'])
    assert 'outside the walls' in skipped['reason']
    seen = len(clouds.items)
    assert spin_until(ros, lambda: len(clouds.items) > seen + 10)
    assert clouds.items[-1].width == BALL + 125  # the run goes on with the box
    proc.send_signal(2)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()


def test_a_flood_of_spawn_markers_gets_a_verdict_each_while_the_clouds_keep_coming(ros, sim_node):
    import time
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    got, stamps = {}, []

    def verdict(msg):  # parsed once as it comes: a listener that falls behind loses statuses from its history
        line = json.loads(msg.data)
        if line['event'] in ('body_spawned', 'spawn_rejected'):
            got.setdefault(line['id'], line)
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros.create_subscription(String, '/slime_sim/status', verdict, deep)
    ros.create_subscription(PointCloud2, 'points', lambda m: stamps.append(time.monotonic()), 100)
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    pub = ros.create_publisher(Marker, '/slime_sim/spawn', LATCHED)
    proc = sim_node()
    assert spin_until(ros, lambda: statuses(status, 'running'))
    sent = time.monotonic()
    for k in range(60):
        where = (-0.2 + 0.045 * (k % 10), -0.12 + 0.045 * (k // 10), 0.3)  # 1.5 cm apart: never overlapping
        pub.publish(body(Marker.CUBE, k, where, (0.03, 0.03, 0.03), ns='flood'))
    names = [f'flood/{k}' for k in range(60)]
    assert spin_until(ros, lambda: all(n in got for n in names), 120), sorted(set(names) - set(got))
    verdicts_in_order = [got[n] for n in names]
    assert all('waiting' in g['reason'] for g in verdicts_in_order if g['event'] == 'spawn_rejected'), got
    spawned = [g for g in verdicts_in_order if g['event'] == 'body_spawned']
    assert len(spawned) >= 32 and max(g['total_particles'] for g in spawned) == BALL + 27 * len(spawned)
    later = [t for t in stamps if t > sent]
    assert max(b - a for a, b in zip(later, later[1:])) < 2.0  # the step never waited long for them
    proc.send_signal(2)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()


def test_a_keyframe_steers_a_spawned_body_by_its_name_while_bodies_come_and_go_beside_it(ros, sim_node):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    clouds = Inbox(ros, PointCloud2, 'points', 100)
    targets = Inbox(ros, PointCloud2, '/slime_sim/keyframe_points', LATCHED)
    pub = ros.create_publisher(Marker, '/slime_sim/spawn', LATCHED)
    keyframes = ros.create_publisher(Marker, 'keyframes', LATCHED)
    proc = sim_node()
    assert spin_until(ros, lambda: statuses(status, 'running'))
    assert call(ros, SetBool, 'pause', SetBool.Request(data=True)).success
    assert call(ros, Trigger, 'reset', Trigger.Request()).success  # step 0, paused: the keyframe's step is ahead
    pub.publish(body(Marker.SPHERE, 1, (0.15, 0.15, 0.1), (0.08,) * 3))  # the scene's ball again, beside it
    spawned = wait(ros, status, 'episode/1')
    assert spawned['event'] == 'body_spawned' and spawned['body'] == 1
    aimed = marker(step=40, ns='aim', z=0.03)
    aimed.pose.position.x = aimed.pose.position.y = 0.15
    aimed.text += ' body:episode/1'
    keyframes.publish(aimed)
    lost = marker(step=40, ns='lost')
    lost.text = 'body:episode/7'
    keyframes.publish(lost)
    assert spin_until(ros, lambda: statuses(status, 'keyframe_accepted') and statuses(status, 'keyframe_rejected'))
    assert "no body 'episode/7'" in statuses(status, 'keyframe_rejected')[0]['reason']
    assert call(ros, Trigger, 'step', Trigger.Request()).success
    assert spin_until(ros, lambda: statuses(status, 'keyframe_started') and targets.items), [json.loads(m.data)['event'] for m in status.items][-15:]
    started = statuses(status, 'keyframe_started')[0]
    assert started['id'] == 'aim/1' and started['body'] == 1
    steered = messages.cloud_to_array(targets.items[-1])
    assert len(steered) == spawned['particles'] and set(steered['body']) == {1}
    pub.publish(body(Marker.CUBE, 2, (-0.15, -0.15, 0.2), (0.05, 0.05, 0.05)))  # beside a steered body: allowed
    assert wait(ros, status, 'episode/2')['event'] == 'body_spawned'
    for _ in range(42):
        assert call(ros, Trigger, 'step', Trigger.Request()).success
    assert spin_until(ros, lambda: statuses(status, 'keyframe_reached'))
    hit = statuses(status, 'keyframe_reached')[0]
    assert hit['keyframe'] == 'aim/1' and hit['rms_spacings'] < 1.0, hit
    assert spin_until(ros, lambda: set(messages.cloud_to_array(clouds.items[-1])['body']) == {0, 1, 2})
    pub.publish(body(Marker.SPHERE, 1, (0, 0, 0), (1, 1, 1), action=Marker.DELETE))
    assert wait(ros, status, 'episode/1', 2)['event'] == 'body_removed'
    assert call(ros, Trigger, 'step', Trigger.Request()).success
    assert spin_until(ros, lambda: statuses(status, 'keyframe_released'))
    released = statuses(status, 'keyframe_released')[0]
    assert released['id'] == 'aim/1' and released['reason'] == 'body 1 was removed'
    proc.send_signal(2)
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
