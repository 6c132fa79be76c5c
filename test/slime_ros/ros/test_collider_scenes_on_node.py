"""The example collider scenes on sim_node, their colliders moved by another node: this test's client reads the
node's /clock and sends, for every step, the pose the scene's path gives for the step after it (the paths taken
out of the scene). The run is recorded; its log must hold the poses received, a wrench per collider per step and
markers that end where the path ends, and it must convert to rerun."""
import copy
import math

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosgraph_msgs.msg import Clock

from rosgraph import spin_until
from slime_ros.logs import mcap_log
from slime_ros.topics import messages
from solver.colliders.motion import on_path, unit_quaternion


def without_paths(name):
    """The scene's text with its colliders' paths taken out (each starting at its path's first pose), and the
    paths as (times, positions, orientations)."""
    with open(f'config/scenes/{name}.yaml', encoding='utf-8') as f:
        data = yaml.safe_load(f)
    paths = {}
    for shape in data['effects']['colliders']['shapes']:
        poses = shape.pop('path', None)
        if poses:
            paths[shape['name']] = (np.array([p['time'] for p in poses]), np.array([p['position'] for p in poses]),
                                    np.array([unit_quaternion(p.get('orientation', [1, 0, 0, 0])) for p in poses]))
            shape['position'] = poses[0]['position']
            shape['orientation'] = [float(c) for c in paths[shape['name']][2][0]]
    return yaml.safe_dump(copy.deepcopy(data)), paths, data['time']['steps'], data['time']['dt']


def pose(position, orientation):
    msg = PoseStamped()
    msg.header.frame_id = 'world'
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in position)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in orientation)
    return msg


@pytest.mark.parametrize('name', ['push_sphere', 'gripper_lift', 'spatula_scoop'])
def test_an_example_scene_runs_on_the_node_with_poses_from_another_node(ros, sim_node, tmp_path, name):
    text, paths, steps, dt = without_paths(name)
    pubs = {n: ros.create_publisher(PoseStamped, f'colliders/{n}/pose', 10) for n in paths}

    def next_poses(clock):
        t = messages.seconds(clock.clock) + dt
        for n, path in paths.items():
            pubs[n].publish(pose(*on_path(*path, t)))

    ros.create_subscription(Clock, '/clock', next_poses, 10)
    bag = tmp_path / f'{name}.mcap'
    proc = sim_node(f'record_mcap:={bag}', f'max_steps:={steps}', rtf='0.25', text=text)
    assert spin_until(ros, lambda: proc.poll() is not None, 300), 'the run did not end'
    assert proc.returncode == 0, proc.stderr.read()
    with open(bag, 'rb') as f:
        decoded = [(c.topic, d) for _, c, _, d in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages()]
    counts = {}
    for topic, _ in decoded:
        counts[topic] = counts.get(topic, 0) + 1
    for n in paths:
        assert counts.get(f'/colliders/{n}/pose', 0) >= steps // 2  # the client kept up with most steps
        assert counts[f'/slime_sim/colliders/{n}/wrench'] == steps
    last = [d for t, d in decoded if t == '/slime_sim/colliders'][-1]
    for n, path in paths.items():
        end = path[1][-1]
        at = next(m.pose.position for m in last.markers if m.ns == n and m.id == 0)
        assert math.dist((at.x, at.y, at.z), end) < 1e-6, (n, at, end)  # the path's end, reached through the poses
    refused = [d.data for t, d in decoded if t == '/slime_sim/status' and 'collider_rejected' in d.data]
    assert not refused
    if name == 'gripper_lift':
        cloud = messages.cloud_to_array([d for t, d in decoded if t == '/points'][-1])
        assert cloud['z'].min() > 0.02  # the ball came up with the fingers here too
    assert mcap_log.to_rerun(str(bag), str(tmp_path / f'{name}.rrd')) == steps
