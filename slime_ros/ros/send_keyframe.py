"""send_keyframe: publish one keyframe Marker to a running sim_node (these
machines have no `ros2 topic pub`) and wait for its verdict.

    ros2 run slime_ros send_keyframe MESH --step 240 [--x X --y Y --z Z] [--scale S]
    ros2 run slime_ros send_keyframe --delete --ns NS --id ID
    ros2 run slime_ros send_keyframe --clear

Exits 0 when the node accepts it, 1 with the node's reason when it refuses,
2 when no verdict comes within --timeout seconds (the message says what was
missing: a node listening, or the verdict on a mesh the node is still
loading)."""
import argparse
import json
import os
import sys
import time

import rclpy
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from slime_ros.topics.messages import stamp
from slime_ros.topics.outputs import LATCHED, NODE_NAME


def parse_args(argv):
    p = argparse.ArgumentParser(prog='send_keyframe', description=__doc__.splitlines()[0])
    p.add_argument('mesh', nargs='?', help='mesh file (a local path or file:// URI)')
    when = p.add_mutually_exclusive_group()
    when.add_argument('--step', type=int, help='target step index')
    when.add_argument('--time', type=float, help='target simulation time, s')
    for axis in 'xyz':
        p.add_argument(f'--{axis}', type=float, default=0.0, help=f'centroid {axis}, m')
    p.add_argument('--orientation', type=float, nargs=4, default=(1.0, 0.0, 0.0, 0.0), metavar=('W', 'X', 'Y', 'Z'))
    p.add_argument('--scale', type=float, default=1.0)
    p.add_argument('--ns', help="marker namespace (default send_keyframe; with --clear none: every keyframe)")
    p.add_argument('--id', type=int, default=0)
    p.add_argument('--delete', action='store_true', help='remove keyframe ns/id')
    p.add_argument('--clear', action='store_true', help='remove every keyframe (with --ns: those of that namespace)')
    p.add_argument('--topic', default='keyframes')
    p.add_argument('--node', default=NODE_NAME, help='name of the sim_node (for its status topic)')
    p.add_argument('--timeout', type=float, default=60.0, help='seconds to wait for the verdict')
    args = p.parse_args(argv)
    if args.ns is None:
        args.ns = '' if args.clear else 'send_keyframe'
    if not (args.delete or args.clear):
        if not args.mesh or (args.step is None and args.time is None):
            p.error('give a MESH and --step or --time (or --delete / --clear)')
    return args


def build_marker(args):
    m = Marker(ns=args.ns, id=args.id, type=Marker.MESH_RESOURCE)
    if args.clear:
        m.action = Marker.DELETEALL
        return m
    if args.delete:
        m.action = Marker.DELETE
        return m
    m.action = Marker.ADD
    m.mesh_resource = args.mesh if '://' in args.mesh else os.path.abspath(args.mesh)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = args.x, args.y, args.z
    m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z = args.orientation
    m.scale.x = m.scale.y = m.scale.z = args.scale
    if args.step is not None:
        m.text = f'step:{args.step}'
    else:
        m.header.stamp = stamp(args.time)
    m.color.g = m.color.a = 1.0  # so RViz draws the target shape
    return m


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init()
    node = rclpy.create_node('send_keyframe')
    verdicts, loading = [], []
    wanted = f'{args.ns}/{args.id}'

    def on_status(msg):
        event = json.loads(msg.data)
        if event.get('id') == wanted and event['event'] == 'keyframe_loading':
            loading.append(event)
        elif event.get('id') == wanted or (args.clear and event['event'] == 'keyframe_clear'):
            verdicts.append(event)

    status_topic = f'/{args.node}/status'
    node.create_subscription(String, status_topic, on_status, LATCHED)
    pub = node.create_publisher(Marker, args.topic, LATCHED)
    end = time.monotonic() + args.timeout
    while (pub.get_subscription_count() == 0 or node.count_publishers(status_topic) == 0) \
            and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    settle = time.monotonic() + 0.5  # the status topic is latched: let its history arrive, then ignore it
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.05)
    earlier, received = len(verdicts), len(loading)
    listening = pub.get_subscription_count() > 0
    pub.publish(build_marker(args))
    while len(verdicts) == earlier and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    verdicts, loading = verdicts[earlier:], loading[received:]
    node.destroy_node()
    rclpy.try_shutdown()
    if not verdicts:
        print(f'send_keyframe: {_missing(args, listening, loading)}', file=sys.stderr)
        return 2
    verdict = verdicts[-1]
    if verdict['event'] == 'keyframe_rejected':
        print(f"send_keyframe: rejected: {verdict['reason']}", file=sys.stderr)
        return 1
    print(f"send_keyframe: {verdict['event']} {wanted}")
    return 0


def _missing(args, listening, loading):
    """What send_keyframe waited for in vain, and the way on."""
    if not listening:
        return (f'no node subscribed to {args.topic!r} within {args.timeout:g} s; is sim_node running (same '
                'ROS_DOMAIN_ID)?')
    if loading:
        return (f'/{args.node} took {args.ns}/{args.id} and is still loading its mesh in its worker, with no '
                f'verdict within {args.timeout:g} s; the verdict will come on /{args.node}/status (or give a '
                'longer --timeout)')
    return (f'{args.topic!r} has a subscriber, but /{args.node} said nothing of {args.ns}/{args.id} within '
            f'{args.timeout:g} s; is the node named {args.node!r} (--node) and the one listening?')


if __name__ == '__main__':
    sys.exit(main())
