"""episodes: drive a running sim_node through N episodes, as a learning loop or a test harness would.

    python scripts/episodes.py [--episodes 5] [--steps 60] [--collider plate] [--push 0 0 0.05]
                               [--spawn-radius 0.04] [--keyframe MESH --keyframe-scale S --keyframe-step K]
                               [--csv out.csv]

Against a node started on a scene with a commandable collider, e.g.

    ros2 run slime_ros sim_node --ros-args -p scene:=config/scenes/plate_weigh.yaml

each episode: pause and ~/reset (back to the scene's first state), optionally spawn a ball on
~/spawn and send a keyframe, then `--steps` times: the collider's next pose along `--push` (from
where the scene puts it) and one ~/step; it reads the collider's wrench, the kinetic energy and the
RMS the steps publish. It prints one line per episode (times of the reset and of the steps as the
client sees them, the force on the collider at the end, the energy, the RMS) and with --csv writes
them. The node is left paused; `ros2 service call /slime_sim/pause std_srvs/srv/SetBool
'{data: false}'` (or this script's last episode with --resume) runs it on."""
import argparse
import csv
import json
import statistics
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from std_msgs.msg import Float64, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

NODE = '/slime_sim'
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def parse_args(argv):
    p = argparse.ArgumentParser(prog='episodes', description=__doc__.splitlines()[0])
    p.add_argument('--episodes', type=int, default=5)
    p.add_argument('--steps', type=int, default=60, help='~/step calls an episode (default 60: 1 s at 1/60 s)')
    p.add_argument('--collider', default='plate', help="the collider pushed (default plate; '' for none)")
    p.add_argument('--start', type=float, nargs=3, default=(0.0, 0.0, -0.01), metavar=('X', 'Y', 'Z'),
                   help="the collider's position at the episode's start (the scene's; default plate_weigh's)")
    p.add_argument('--push', type=float, nargs=3, default=(0.0, 0.0, 0.05), metavar=('DX', 'DY', 'DZ'),
                   help='how far the collider moves over the episode, m (default 5 cm up)')
    p.add_argument('--spawn-radius', type=float, default=0.0, help='spawn a ball of this radius (m) above the '
                   'start each episode (0: none)')
    p.add_argument('--keyframe', help='a keyframe mesh sent each episode (a path below the allowed roots)')
    p.add_argument('--keyframe-scale', type=float, default=1.0)
    p.add_argument('--keyframe-step', type=int, default=40, help="the keyframe's target step")
    p.add_argument('--timeout', type=float, default=30.0, help='s to wait for each answer')
    p.add_argument('--csv', help='write one row per episode here')
    p.add_argument('--resume', action='store_true', help='leave the node running after the last episode')
    args = p.parse_args(argv)
    if args.episodes < 1 or args.steps < 1:
        p.error('--episodes and --steps must be at least 1')
    return args


class Client:
    """The services and topics of one sim_node, with the last message of each topic read."""

    def __init__(self, node, collider, timeout):
        self.node, self.timeout = node, timeout
        self.calls = {name: node.create_client(kind, f'{NODE}/{name}')
                      for name, kind in (('reset', Trigger), ('pause', SetBool), ('step', Trigger))}
        self.last = {}
        for topic, kind in ((f'{NODE}/kinetic_energy', Float64), (f'{NODE}/rms', Float64)):
            node.create_subscription(kind, topic, lambda m, t=topic: self.last.__setitem__(t, m.data), 10)
        self.status = []
        node.create_subscription(String, f'{NODE}/status', lambda m: self.status.append(json.loads(m.data)), LATCHED)
        self.pose = self.wrench = None
        if collider:
            self.pose = node.create_publisher(PoseStamped, f'colliders/{collider}/pose', 10)
            node.create_subscription(WrenchStamped, f'{NODE}/colliders/{collider}/wrench',
                                     lambda m: self.last.__setitem__('force', m.wrench.force), 10)
        self.spawn = node.create_publisher(Marker, f'{NODE}/spawn', LATCHED)
        self.keyframes = node.create_publisher(Marker, 'keyframes', LATCHED)

    def spin_until(self, done, what):
        end = time.monotonic() + self.timeout
        while not done():
            if time.monotonic() > end:
                raise SystemExit(f'episodes: no {what} within {self.timeout:g} s; is sim_node running (and its '
                                 'scene the one these options are for)?')
            rclpy.spin_once(self.node, timeout_sec=0.01)

    def call(self, name, request):
        """The response, and the seconds it took as this client sees them."""
        client = self.calls[name]
        self.spin_until(lambda: client.service_is_ready(), f'{NODE}/{name} service')
        began = time.perf_counter()
        future = client.call_async(request)
        self.spin_until(future.done, f'answer from {NODE}/{name}')
        response = future.result()
        if not response.success:
            raise SystemExit(f'episodes: {NODE}/{name} refused: {response.message}')
        return response, time.perf_counter() - began

    def verdict(self, name, events, since=0):
        """Wait for the node's verdict on a spawn or keyframe marker (in the status lines from `since`)."""
        def found():
            return next((s for s in self.status[since:] if s.get('id') == name and s['event'] in events), None)
        self.spin_until(lambda: found() is not None, f'verdict on {name}')
        return found()


def ball(radius, position, name):
    m = Marker(ns='episodes', id=name, type=Marker.SPHERE, action=Marker.ADD)
    m.scale.x = m.scale.y = m.scale.z = 2.0 * radius
    m.pose.position.x, m.pose.position.y, m.pose.position.z = position
    m.pose.orientation.w = 1.0
    return m


def keyframe(path, scale, step):
    m = Marker(ns='episodes', id=0, type=Marker.MESH_RESOURCE, action=Marker.ADD, mesh_resource=path, text=f'step:{step}')
    m.scale.x = m.scale.y = m.scale.z = scale
    m.pose.orientation.w = 1.0
    return m


def episode(client, args, number):
    """One episode; its figures."""
    _, reset = client.call('reset', Trigger.Request())
    if args.spawn_radius > 0:
        above = (args.start[0], args.start[1], args.start[2] + 0.1 + args.spawn_radius)
        client.spawn.publish(ball(args.spawn_radius, above, number))
        got = client.verdict(f'episodes/{number}', ('body_spawned', 'spawn_rejected'))
        if got['event'] != 'body_spawned':
            raise SystemExit(f"episodes: the ball was refused: {got['reason']}")
    if args.keyframe:
        seen = len(client.status)
        client.keyframes.publish(keyframe(args.keyframe, args.keyframe_scale, args.keyframe_step))
        got = client.verdict('episodes/0', ('keyframe_accepted', 'keyframe_rejected'), seen)
        if got['event'] != 'keyframe_accepted':
            raise SystemExit(f"episodes: the keyframe was refused: {got['reason']}")
    steps = []
    peak = 0.0
    for k in range(args.steps):
        if client.pose is not None:
            share = (k + 1) / args.steps
            msg = PoseStamped()
            msg.header.frame_id = 'world'
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (
                s + share * d for s, d in zip(args.start, args.push))
            msg.pose.orientation.w = 1.0
            client.pose.publish(msg)
        _, took = client.call('step', Trigger.Request())
        steps.append(took)
        force = client.last.get('force')
        if force is not None:
            peak = max(peak, abs(force.z))
    rclpy.spin_once(client.node, timeout_sec=0.05)  # the last step's topics
    force = client.last.get('force')
    return {'episode': number, 'reset_ms': 1000 * reset, 'step_ms_median': 1000 * statistics.median(steps),
            'step_ms_max': 1000 * max(steps), 'force_z_n': force.z if force is not None else None,
            'peak_force_z_n': peak, 'kinetic_energy_j': client.last.get(f'{NODE}/kinetic_energy'),
            'rms_m': client.last.get(f'{NODE}/rms')}


def _figure(value):
    return 'n/a' if value is None else f'{value:.4g}'


def run(args, node):
    """The episodes against the node; their rows."""
    client = Client(node, args.collider, args.timeout)
    client.call('pause', SetBool.Request(data=True))
    rows = []
    for number in range(1, args.episodes + 1):
        rows.append(episode(client, args, number))
        r = rows[-1]
        print(f"episode {number}: reset {r['reset_ms']:.1f} ms, step {r['step_ms_median']:.1f} ms (median; max "
              f"{r['step_ms_max']:.1f}), force z {_figure(r['force_z_n'])} N (peak {_figure(r['peak_force_z_n'])}), "
              f"kinetic energy {_figure(r['kinetic_energy_j'])} J, RMS {_figure(r['rms_m'])} m", flush=True)
    if args.resume:
        client.call('pause', SetBool.Request(data=False))
    return rows


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init()
    node = rclpy.create_node('slime_episodes')
    try:
        rows = run(args, node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if args.csv:
        with open(args.csv, 'w', newline='') as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        print(f'  csv: {args.csv}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
