"""What a keyframe from another node costs the stream of clouds: sim_node on a
scene at a real-time factor that gives each output step a fixed wall time, a
listener timing every cloud, and (a) no keyframe, (b) a slow open mesh
(loaded in the mesh worker until its time limit), (c) the star, sampled,
paired and reached. Prints a table and writes bench/results/keyframe_load.csv:
clouds received against clouds due, the longest gap between two clouds in
output steps, and the 95th percentile and largest lateness against the
steady schedule.

    .venv/bin/python bench/bench_keyframe_load.py [--scene small|default] [--seconds 8]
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
sys.path.insert(0, os.path.dirname(HERE))
sys.path.append(os.path.join(os.path.dirname(HERE), 'test'))  # last: test/solver must not shadow solver/

import numpy as np  # noqa: E402
from rosgraph import SMALL  # noqa: E402  (the tests' 257-particle ball)

from table import write_csv  # noqa: E402

SCENES = {'small': (SMALL, 0.04), 'default': (None, 0.02)}  # scene text (None: the shipped one), real-time factor


def open_sheet(path, faces=120_000):
    import trimesh
    sphere = trimesh.creation.icosphere(subdivisions=int(np.ceil(np.log(faces / 20) / np.log(4))), radius=0.04)
    trimesh.Trimesh(sphere.vertices, sphere.faces[sphere.triangles_center[:, 2] > -0.01]).export(path)


def measure(scene_name, case, seconds, work):
    import rclpy
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String
    from visualization_msgs.msg import Marker

    from slime_ros.topics.messages import stamp
    from slime_ros.topics.outputs import LATCHED

    text, rtf = SCENES[scene_name]
    scene = os.path.join(work, 'scene.yaml')
    with open(scene, 'w') as f:
        f.write(text if text is not None else open(os.path.join(HERE, '..', 'config', 'scenes', 'default.yaml'))
                .read().replace('../meshes/star.stl', os.path.join(HERE, '..', 'config', 'meshes', 'star.stl')))
    node = subprocess.Popen([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={scene}',
                             '-p', f'real_time_factor:={rtf}', '-p', 'max_mesh_seconds:=6.0', '-p', 'status_every:=10',
                             '-p', f'allowed_mesh_roots:={json.dumps([work, os.path.join(HERE, "..", "config", "meshes")])}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    listener = rclpy.create_node('bench_keyframe_load')
    arrivals, stamps, steps = [], [], []
    listener.create_subscription(PointCloud2, 'points', lambda m: (arrivals.append(time.monotonic()),
                                 stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)), 100)
    listener.create_subscription(String, '/slime_sim/status', lambda m: steps.append(json.loads(m.data)['step']),
                                 LATCHED)
    pub = listener.create_publisher(Marker, 'keyframes', LATCHED)
    try:
        end = time.monotonic() + 120
        while (len(arrivals) < 20 or pub.get_subscription_count() == 0) and time.monotonic() < end:
            rclpy.spin_once(listener, timeout_sec=0.05)
        first = len(arrivals)
        if case != 'none':
            m = Marker(ns='bench', id=1, type=Marker.MESH_RESOURCE, action=Marker.ADD)
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = 1.0
            if case == 'slow open mesh':
                m.mesh_resource = os.path.join(work, 'sheet.stl')
                m.text = 'step:100000'
            else:
                m.mesh_resource = os.path.abspath(os.path.join(HERE, '..', 'config', 'meshes', 'star.stl'))
                m.scale.x = m.scale.y = m.scale.z = 1.0 if scene_name == 'default' else (257e-6 / 0.01) ** (1 / 3)
                m.pose.position.z = 0.062 if scene_name == 'default' else 0.03
                due = max(steps) + int(0.4 * seconds / (0.002 / rtf))  # reached within the window
                m.header.stamp = stamp(due * 0.002)
            pub.publish(m)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(listener, timeout_sec=0.05)
        a = np.array(arrivals[first:])
        s = np.array(stamps[first:])
        step_wall = 0.002 / rtf
        late = (a - a[0]) - (s - s[0]) / rtf
        return {'scene': scene_name, 'case': case, 'step_ms_wall': 1e3 * step_wall,
                'clouds': len(a), 'clouds_due': int(round((a[-1] - a[0]) / step_wall)) + 1,
                'longest_gap_steps': float(np.max(np.diff(a)) / step_wall),
                'late_p95_ms': float(np.percentile(late, 95) * 1e3), 'late_max_ms': float(late.max() * 1e3)}
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=30)
        listener.destroy_node()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', choices=sorted(SCENES), action='append')
    p.add_argument('--seconds', type=float, default=8.0)
    args = p.parse_args()
    import rclpy
    rclpy.init()
    rows = []
    with tempfile.TemporaryDirectory() as work:
        open_sheet(os.path.join(work, 'sheet.stl'))
        for scene in args.scene or ['small', 'default']:
            for case in ('none', 'slow open mesh', 'star reached'):
                rows.append(measure(scene, case, args.seconds, work))
    rclpy.shutdown()
    print(f"{'scene':8s} {'case':16s} {'step (wall ms)':>14s} {'clouds/due':>11s} {'longest gap':>12s} "
          f"{'late p95 ms':>12s} {'late max ms':>12s}")
    for r in rows:
        print(f"{r['scene']:8s} {r['case']:16s} {r['step_ms_wall']:14.0f} {r['clouds']:5d}/{r['clouds_due']:<5d} "
              f"{r['longest_gap_steps']:9.2f} st {r['late_p95_ms']:12.1f} {r['late_max_ms']:12.1f}")
    write_csv(rows, os.path.join(HERE, 'results', 'keyframe_load.csv'))


if __name__ == '__main__':
    main()
