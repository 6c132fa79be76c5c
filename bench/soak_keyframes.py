"""A soak under keyframe churn: sim_node on the default scene as fast as it can go, and an rclpy client that
sends a keyframe every 1.5 s of wall time for minutes (the package's meshes, within 0.1 m of the body, due
0.5-1.0 s of simulated time ahead, turned about z at random, now and then a delete or a clear), as a user
steering the slime live would. It reports whether the node is alive at the end, whether every marker got a
verdict, the late and reached-late notices, the longest gap between two clouds (in median gaps), and the
node's RSS each minute (flat: within 5% of the first minute's at the end), and the rejections by cause: the
machine's load (a mesh that waited for the CPU, or whose target time passed while it was in the worker, or
max_keyframes reached while the worker fell behind) or anything else, and how often and how long the step
waited for the worker. With --busy N, N other busy processes run beside it (`while True: pass`). Prints a table and
writes bench/results/soak.csv (soak_busy<N>.csv with --busy).

    .venv/bin/python bench/soak_keyframes.py [--minutes 3] [--seed 1] [--busy 2]
"""
import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_DOMAIN_ID', str(random.randrange(1, 101)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from busy import busy_processes  # noqa: E402
from table import write_csv  # noqa: E402

MESHES = ('star.stl', 'torus.stl', 'capsule.stl', 'letter_e.stl')
EVERY = 1.5  # s of wall time between two markers


def marker_for(rng, mid, step, dt, centre, meshes):
    """An ADD marker: a package mesh within 0.1 m of the body's centre, due 0.5-1.0 s ahead, turned about z."""
    from visualization_msgs.msg import Marker
    m = Marker(ns='soak', id=mid, type=Marker.MESH_RESOURCE, action=Marker.ADD,
               mesh_resource=os.path.join(meshes, MESHES[rng.integers(len(MESHES))]))
    m.text = f'step:{step + int(rng.uniform(0.5, 1.0) / dt)}'
    m.pose.position.x = centre[0] + rng.uniform(-0.1, 0.1)
    m.pose.position.y = centre[1] + rng.uniform(-0.1, 0.1)
    m.pose.position.z = 0.062
    angle = rng.uniform(0.0, 2.0 * np.pi)
    m.pose.orientation.w, m.pose.orientation.z = np.cos(angle / 2), np.sin(angle / 2)
    m.scale.x = m.scale.y = m.scale.z = 1.0
    return m


def soak(minutes, seed, busy=0):
    """One soak's row; `busy` is how many busy processes the caller runs beside it (busy_processes)."""
    import psutil
    import rclpy
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String
    from visualization_msgs.msg import Marker

    from slime_ros.topics import messages
    from slime_ros.topics.outputs import LATCHED
    from solver.scene import load_scene

    meshes = os.path.join(ROOT, 'config', 'meshes')
    scene = os.path.join(ROOT, 'config', 'scenes', 'default.yaml')
    dt = load_scene(scene).time.dt
    work = tempfile.mkdtemp()
    node = subprocess.Popen([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={scene}',
                             '-p', 'real_time_factor:=0.0', '-p', 'status_every:=10',
                             '-p', f'summary_path:={os.path.join(work, "summary.json")}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rclpy.init()
    client = rclpy.create_node('soak_keyframes')
    clouds, last, status = [], [], []  # the clouds' arrival times, and the last cloud only (all of them took GBs)

    def on_cloud(msg):
        clouds.append(time.monotonic())
        last[:] = [msg]

    client.create_subscription(PointCloud2, 'points', on_cloud, 10)
    client.create_subscription(String, '/slime_sim/status', lambda m: status.append(json.loads(m.data)), LATCHED)
    pub = client.create_publisher(Marker, 'keyframes', LATCHED)
    rng = np.random.default_rng(seed)
    process = psutil.Process(node.pid)
    sent, rss, live = [], [], set()
    start = time.monotonic()
    while not any(s['event'] == 'running' for s in status) and time.monotonic() - start < 120:
        rclpy.spin_once(client, timeout_sec=0.05)
    start = next_marker = time.monotonic()
    mid = 0
    while time.monotonic() - start < 60.0 * minutes and node.poll() is None:
        rclpy.spin_once(client, timeout_sec=0.02)
        now = time.monotonic()
        if now >= next_marker and clouds:
            step = max(s['step'] for s in status if 'step' in s)
            points = messages.cloud_to_array(last[0])
            centre = (float(points['x'].mean()), float(points['y'].mean()))
            roll = rng.uniform()
            if roll < 0.1 and live:
                victim = sorted(live)[rng.integers(len(live))]
                pub.publish(Marker(ns='soak', id=victim, action=Marker.DELETE))
                live.discard(victim)
            elif roll < 0.15:
                pub.publish(Marker(ns='soak', action=Marker.DELETEALL))
                live.clear()
            else:
                mid += 1
                pub.publish(marker_for(rng, mid, step, dt, centre, meshes))
                sent.append(f'soak/{mid}')
                live.add(mid)
            next_marker += EVERY
        if len(rss) < int((now - start) / 60.0) + 1:
            rss.append(process.memory_info().rss / 2**20)
    end = time.monotonic()
    deadline = end + 20.0
    while time.monotonic() < deadline and not verdicts(status) >= set(sent):
        rclpy.spin_once(client, timeout_sec=0.05)
    alive = node.poll() is None
    rss.append(process.memory_info().rss / 2**20 if alive else float('nan'))
    node.send_signal(signal.SIGINT)
    try:
        code = node.wait(timeout=60)
    except subprocess.TimeoutExpired:
        node.kill()
        code = None
    summary = json.loads(open(os.path.join(work, 'summary.json')).read()) if code == 0 else {}
    arrivals = np.array([t for t in clouds if start <= t <= end])
    gaps = np.diff(arrivals)
    count = lambda kind: sum(s['event'] == kind for s in status)  # noqa: E731
    row = {'minutes': minutes, 'markers_sent': len(sent), 'markers_answered': len(verdicts(status) & set(sent)),
           'busy_processes': busy, 'accepted': count('keyframe_accepted'), 'rejected': count('keyframe_rejected'),
           'rejected_for_the_load': sum(s['event'] == 'keyframe_rejected' and for_the_load(s['reason']) for s in status),
           'keyframe_late': count('keyframe_late'), 'keyframe_reached_late': count('keyframe_reached_late'),
           'keyframe_unreachable': count('keyframe_unreachable'), 'keyframes_released_by_a_failure':
           sum(s['event'] == 'warning' and 'health check' in s.get('reason', '') for s in status),
           'unstable': count('unstable'), 'alive_at_the_end': alive, 'exit_code': code,
           'mesh_waits': summary.get('mesh_waits'), 'mesh_wait_seconds': summary.get('mesh_wait_seconds'),
           'simulated_seconds': summary.get('simulated_seconds'),
           'clouds': int(arrivals.size), 'median_gap_ms': 1e3 * float(np.median(gaps)),
           'longest_gap_in_median_gaps': float(gaps.max() / np.median(gaps)),
           'rss_mb_first_minute': rss[1] if len(rss) > 1 else rss[0], 'rss_mb_last': rss[-1],
           'rss_mb_by_minute': ' '.join(f'{r:.0f}' for r in rss),
           'rejected_other_reasons': ' | '.join(sorted({s['reason'][:160] for s in status if s['event'] == 'keyframe_rejected'
                                                        and not for_the_load(s['reason'])}))}
    client.destroy_node()
    rclpy.shutdown()
    return row


def for_the_load(reason):
    """Whether a rejection's reason is the machine's load (the worker's and the node's words for it, and a
    queue of keyframes that grew to max_keyframes while the worker fell behind)."""
    return any(words in reason for words in ('the machine is too busy', 'passed while its mesh was in the worker',
                                             'too many pending keyframes'))


def verdicts(status):
    return {s['id'] for s in status if s['event'] in ('keyframe_accepted', 'keyframe_rejected') and 'id' in s}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--minutes', type=float, default=3.0)
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--busy', type=int, default=0, help='other busy processes beside the node')
    args = p.parse_args()
    with busy_processes(args.busy):
        row = soak(args.minutes, args.seed, args.busy)
    for key, value in row.items():
        print(f'{key:36s} {value}')
    write_csv([row], os.path.join(HERE, 'results', f'soak_busy{args.busy}.csv' if args.busy else 'soak.csv'))


if __name__ == '__main__':
    main()
