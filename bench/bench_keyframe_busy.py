"""What a keyframe from another node waits for on a busy machine: sim_node as the README starts it
(`--params-file config/sim_node.yaml`, the default scene), the README's torus keyframe sent 3 simulated
seconds ahead, beside 0, 1 and 2 busy processes (`while True: pass`), warm and with an empty kernel cache
(NUMBA_CACHE_DIR) for the node and its worker. Per case: wall seconds from sending to the node's
keyframe_loading and keyframe_accepted (or the reason), and the node's step rate (the median of its
running statuses, 5 steps each) while the mesh loads against its rate in the 40 steps before, both after
the fall and the default's star (step 120 on), so that both windows take the same substeps. Prints a table and writes bench/results/keyframe_busy.csv.

    .venv/bin/python bench/bench_keyframe_busy.py [--busy 0 1 2] [--cold]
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

from busy import busy_processes  # noqa: E402
from table import write_csv  # noqa: E402

TORUS = os.path.join(ROOT, 'config', 'meshes', 'torus.stl')


def measure(busy, cold, ahead=3.0, settle=120):
    """One case's row; `busy` is how many busy processes the caller runs beside it (busy_processes)."""
    import rclpy
    from std_msgs.msg import String
    from visualization_msgs.msg import Marker

    from slime_ros.topics.messages import stamp
    from slime_ros.topics.outputs import LATCHED

    cache = tempfile.mkdtemp(prefix='numba-') if cold else None
    env = dict(os.environ, **({'NUMBA_CACHE_DIR': cache} if cold else {}))
    started = time.monotonic()
    node = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), 'sim_node'), '--ros-args',
                             '--params-file', os.path.join(ROOT, 'config', 'sim_node.yaml'), '-p', 'status_every:=5'],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    listener = rclpy.create_node('bench_keyframe_busy')
    events = []  # (wall, status dict)
    listener.create_subscription(String, '/slime_sim/status',
                                 lambda m: events.append((time.monotonic(), json.loads(m.data))), LATCHED)
    pub = listener.create_publisher(Marker, 'keyframes', LATCHED)

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            rclpy.spin_once(listener, timeout_sec=0.05)

    def running():
        return [e for t, e in events if e['event'] == 'running']

    try:
        spin(900, lambda: running() and pub.get_subscription_count() > 0)
        first_cloud = min((t for t, e in events if e['event'] == 'running'), default=float('nan')) - started
        spin(300, lambda: running()[-1]['step'] >= settle + 40)  # the fall and the star over: a steady hold
        before = [e['steps_per_second'] for e in running() if e['step'] > settle]
        now = max(e['time'] for e in running())
        m = Marker(ns='bench', id=1, type=Marker.MESH_RESOURCE, action=Marker.ADD, mesh_resource=TORUS)
        m.pose.position.z = 0.06
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.header.stamp = stamp(now + ahead)
        sent = time.monotonic()
        pub.publish(m)

        def verdict():
            return next(((t, e) for t, e in events if e.get('id') == 'bench/1'
                         and e['event'] in ('keyframe_accepted', 'keyframe_rejected')), None)
        spin(600, lambda: verdict() is not None)
        loading = next((t for t, e in events if e.get('id') == 'bench/1' and e['event'] == 'keyframe_loading'), None)
        got = verdict()
        during = [e['steps_per_second'] for t, e in events if e['event'] == 'running' and sent < t
                  and (got is None or t <= got[0]) and e['keyframes_loading']]
        med = lambda xs: float(sorted(xs)[len(xs) // 2]) if xs else float('nan')  # noqa: E731
        return {'busy_processes': busy, 'cache': 'cold' if cold else 'warm',
                'first_status_s': first_cloud, 'to_loading_s': (loading - sent) if loading else float('nan'),
                'to_verdict_s': (got[0] - sent) if got else float('nan'),
                'verdict': got[1]['event'] if got else 'none', 'reason': got[1].get('reason', '') if got else '',
                'steps_per_s_before': med(before), 'steps_per_s_loading': med(during),
                'rate_ratio': med(during) / med(before) if before and during else float('nan')}
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=60)
        listener.destroy_node()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--busy', type=int, nargs='+', default=[0, 1, 2])
    p.add_argument('--cold', action='store_true', help='also each case with an empty kernel cache')
    args = p.parse_args()
    import rclpy
    rclpy.init()
    rows = []
    for cold in (False, True) if args.cold else (False,):
        for b in args.busy:
            with busy_processes(b):
                rows.append(measure(b, cold))
    rclpy.shutdown()
    print(f"{'busy':>4s} {'cache':5s} {'first status s':>14s} {'to loading s':>12s} {'to verdict s':>12s} "
          f"{'verdict':18s} {'steps/s before':>14s} {'loading':>8s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['busy_processes']:4d} {r['cache']:5s} {r['first_status_s']:14.1f} {r['to_loading_s']:12.2f} "
              f"{r['to_verdict_s']:12.2f} {r['verdict']:18s} {r['steps_per_s_before']:14.2f} "
              f"{r['steps_per_s_loading']:8.2f} {r['rate_ratio']:6.2f}")
        if r['reason']:
            print(f"     reason: {r['reason']}")
    write_csv(rows, os.path.join(HERE, 'results', 'keyframe_busy.csv'))


if __name__ == '__main__':
    main()
