"""The node as an environment, timed from a client (issue 41's numbers): sim_node on a scene (default: the
shipped 10k default, warm kernels), recording to MCAP, driven through scripts/episodes.py's client:

- ~/reset and ~/step round trips (client side), and how much longer a ~/step answer takes than the step (its
  solver, views, publishing and recording, as the node's answer says);
- a 10 s pause: /clock messages received while held (0 expected);
- a 5k-particle sphere spawned: marker to the first cloud that holds it; a refused one: marker to its verdict;
- /diagnostics: the first array after the `started` status, and the gaps between arrays;
- N episodes of reset and `--steps` steps: the node's RSS after each (growth after the first ten), and the
  log's clouds against the steps taken (nothing lost).

    .venv/bin/python bench/bench_episodes.py [--episodes 100] [--steps 20] [--scene config/scenes/default.yaml]

Prints a table and writes bench/results/episodes.csv (the figures) and episodes_rss.csv (RSS by episode).
Run it on a quiet machine and again beside `yes > /dev/null` (--busy starts one)."""
import argparse
import json
import os
import random
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_DOMAIN_ID', str(random.randrange(1, 101)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.append(os.path.join(ROOT, 'scripts'))

from table import write, write_csv  # noqa: E402


def rss_mb(pid):
    with open(f'/proc/{pid}/status') as f:
        return next(int(line.split()[1]) for line in f if line.startswith('VmRSS:')) / 1024


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', default=os.path.join(ROOT, 'config', 'scenes', 'default.yaml'))
    p.add_argument('--episodes', type=int, default=100)
    p.add_argument('--steps', type=int, default=20, help='steps an episode (default 20)')
    p.add_argument('--pause', type=float, default=10.0, help='s the run is held (default 10)')
    p.add_argument('--busy', action='store_true', help='beside one busy process (yes > /dev/null)')
    p.add_argument('--csv', default=os.path.join(HERE, 'results', 'episodes.csv'))
    args = p.parse_args(argv)

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2
    from std_srvs.srv import SetBool, Trigger

    import episodes
    from slime_ros.logs import mcap_log

    tmp = tempfile.mkdtemp(prefix='bench_episodes_')
    log, summary = os.path.join(tmp, 'run.mcap'), os.path.join(tmp, 'summary.json')
    busy = subprocess.Popen(['yes'], stdout=subprocess.DEVNULL) if args.busy else None
    rclpy.init()
    node = rclpy.create_node('bench_episodes')
    arrived = {'diagnostics': [], 'clock': 0, 'clouds': []}
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: arrived['diagnostics'].append(time.monotonic()), 10)
    node.create_subscription(Clock, '/clock', lambda m: arrived.__setitem__('clock', arrived['clock'] + 1), 10)
    node.create_subscription(PointCloud2, 'points', lambda m: arrived['clouds'].append((time.monotonic(), m.width)), 10)
    client = episodes.Client(node, '', 60.0)
    proc = subprocess.Popen([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={args.scene}',
                             '-p', f'record_mcap:={log}', '-p', f'summary_path:={summary}', '-p', 'real_time_factor:=1.0'],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rows, rss = [], []
    try:
        client.spin_until(lambda: any(s['event'] == 'started' for s in client.status), 'started status')
        started = time.monotonic()
        client.spin_until(lambda: arrived['diagnostics'], 'first /diagnostics')
        first_diagnostics = arrived['diagnostics'][0] - started
        client.spin_until(lambda: any(s['event'] == 'running' for s in client.status), 'running status')
        particles = next(s['particles'] for s in client.status if s['event'] == 'started')

        client.call('pause', SetBool.Request(data=True))
        rclpy.spin_once(node, timeout_sec=0.5)
        end, held = time.monotonic() + args.pause, arrived['clock']
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        clock_while_paused = arrived['clock'] - held

        resets, steps = [], []
        for number in range(1, args.episodes + 1):
            _, took = client.call('reset', Trigger.Request())
            resets.append(took)
            for _ in range(args.steps):
                response, took = client.call('step', Trigger.Request())
                steps.append((took, float(re.search(r' in ([0-9.]+) ms', response.message).group(1)) / 1000))
            rss.append({'episode': number, 'rss_mb': rss_mb(proc.pid)})
        from visualization_msgs.msg import Marker
        seen = len(client.status)
        client.keyframes.publish(Marker(action=Marker.DELETEALL))  # a keyframe pairs every particle: none may stay
        client.spin_until(lambda: any(s['event'] == 'keyframe_clear' for s in client.status[seen:]), 'keyframes cleared')
        radius = (5000 * 1e-6 * 3 / (4 * 3.14159265)) ** (1 / 3)  # 5k particles at 1 cm
        sent = time.monotonic()
        client.spawn.publish(episodes.ball(radius, (0.3, 0.3, 0.5), 900))
        spawned = client.verdict('episodes/900', ('body_spawned', 'spawn_rejected'))
        if spawned['event'] != 'body_spawned':
            raise SystemExit(f"bench_episodes: the 5k sphere was refused: {spawned['reason']}")
        client.call('step', Trigger.Request())
        client.spin_until(lambda: any(w > particles for _, w in arrived['clouds']), 'a cloud with the new body')
        spawn_to_cloud = next(t for t, w in arrived['clouds'] if w > particles) - sent
        sent = time.monotonic()
        client.spawn.publish(episodes.ball(0.05, (0.0, 0.0, 0.99), 901))
        refused = client.verdict('episodes/901', ('body_spawned', 'spawn_rejected'))
        refused_after = time.monotonic() - sent
        client.call('pause', SetBool.Request(data=False))
        seen = len(arrived['diagnostics'])
        end = time.monotonic() + 6.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        gaps = [b - a for a, b in zip(arrived['diagnostics'][seen:], arrived['diagnostics'][seen + 1:])]
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        node.destroy_node()
        rclpy.try_shutdown()
        if busy is not None:
            busy.kill()
    done = json.load(open(summary))
    answered, own = [t for t, _ in steps], [o for _, o in steps]
    clouds = sum(1 for _ in mcap_log.messages(log, ['/points']))
    base = statistics.median(r['rss_mb'] for r in rss[5:10]) if len(rss) >= 10 else rss[0]['rss_mb']
    rows.append({
        'figure': 'value', 'machine': 'beside yes' if args.busy else 'quiet', 'particles': particles,
        'episodes': args.episodes, 'reset_ms_median': 1000 * statistics.median(resets),
        'reset_ms_max': 1000 * max(resets), 'step_answer_ms_median': 1000 * statistics.median(answered),
        'step_answer_ms_p95': 1000 * sorted(answered)[int(0.95 * (len(answered) - 1))],
        'step_own_ms_median': 1000 * statistics.median(own),
        'answer_over_step_ms_median': 1000 * statistics.median(a - o for a, o in steps),
        'answer_over_step_ms_max': 1000 * max(a - o for a, o in steps),
        'clock_while_paused': clock_while_paused, 'spawn_verdict': spawned['event'],
        'spawn_particles': spawned.get('particles'), 'spawn_to_cloud_s': spawn_to_cloud,
        'refused_verdict_s': refused_after, 'refused_reason': refused.get('reason', '')[:60],
        'first_diagnostics_s': first_diagnostics, 'diagnostics_gap_s_max': max(gaps) if gaps else None,
        'diagnostics_gap_s_median': statistics.median(gaps) if gaps else None,
        'rss_mb_after_10': base, 'rss_mb_last': rss[-1]['rss_mb'], 'rss_growth': rss[-1]['rss_mb'] / base - 1.0,
        'clouds_in_log': clouds, 'steps_taken': done['steps']})
    write(rows, args.csv, width=26)
    write_csv(rss, os.path.splitext(args.csv)[0] + '_rss.csv')
    return 0


if __name__ == '__main__':
    sys.exit(main())
