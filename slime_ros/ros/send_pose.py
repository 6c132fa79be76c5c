"""send_pose: move a collider of a running sim_node, as a robot would: stream PoseStamped from where the
collider is to a goal, then print the force the slime puts on it (these machines have no `ros2 topic pub`).

    ros2 run slime_ros send_pose NAME X Y Z [--orientation W X Y Z] [--seconds 1.0] [--rate 60] [--frame world]

The poses go out --rate times a wall second for --seconds, on a straight line (and slerp) from the collider's
pose in its last `~/colliders` marker to the goal. Exits 0 when the goal is sent and no pose was refused,
printing the mean force of the last half second; 1 with the node's reason when one was refused; 2 when the
node does not answer within --timeout seconds."""
import argparse
import json
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from slime_ros.topics.outputs import LATCHED, NODE_NAME, STREAM
from solver.colliders.motion import slerp, unit_quaternion


def parse_args(argv):
    p = argparse.ArgumentParser(prog='send_pose', description=__doc__.splitlines()[0])
    p.add_argument('name', help="the collider's name in the scene")
    p.add_argument('goal', type=float, nargs=3, metavar=('X', 'Y', 'Z'), help='where its origin goes, m')
    p.add_argument('--orientation', type=float, nargs=4, default=None, metavar=('W', 'X', 'Y', 'Z'),
                   help='its rotation at the goal (default: as it is)')
    p.add_argument('--seconds', type=float, default=1.0, help='wall time the move takes')
    p.add_argument('--rate', type=float, default=60.0, help='poses per wall second')
    p.add_argument('--frame', default='world', help="the poses' frame_id (the node's frame_id)")
    p.add_argument('--topic', default='colliders/{name}/pose')
    p.add_argument('--node', default=NODE_NAME, help='name of the sim_node')
    p.add_argument('--timeout', type=float, default=30.0)
    args = p.parse_args(argv)
    if args.seconds < 0 or args.rate <= 0:
        p.error('--seconds must be >= 0 and --rate > 0')
    if args.orientation is not None:
        try:
            args.orientation = unit_quaternion(args.orientation)
        except ValueError as exc:
            p.error(str(exc))
    return args


def pose(frame, position, orientation):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in position)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in orientation)
    return msg


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init()
    node = rclpy.create_node('send_pose')
    start, refused, forces = [], [], []

    def on_markers(msg):
        for m in msg.markers:
            if m.ns == args.name and m.id == 0 and not start:
                q, p = m.pose.orientation, m.pose.position
                start.append((np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z])))

    def on_status(msg):
        event = json.loads(msg.data)
        if event['event'] == 'collider_rejected' and event.get('collider') == args.name:
            refused.append(event['reason'])

    node.create_subscription(MarkerArray, f'/{args.node}/colliders', on_markers, STREAM)
    node.create_subscription(String, f'/{args.node}/status', on_status, LATCHED)
    node.create_subscription(WrenchStamped, f'/{args.node}/colliders/{args.name}/wrench',
                             lambda w: forces.append((time.monotonic(), w.wrench.force)), STREAM)
    pub = node.create_publisher(PoseStamped, args.topic.replace('{name}', args.name), STREAM)
    end = time.monotonic() + args.timeout
    while not (start and pub.get_subscription_count()) and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not start:
        print(f'send_pose: no collider {args.name!r} on /{args.node}/colliders within {args.timeout} s; is sim_node '
              'running a scene with it (same ROS_DOMAIN_ID)?', file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    refused.clear()  # the status history is latched: only what this run sends counts
    p0, q0 = start[0]
    goal, turned = np.asarray(args.goal), q0 if args.orientation is None else args.orientation
    count = max(1, round(args.seconds * args.rate))
    began = time.monotonic()
    for k in range(1, count + 1):
        s = k / count
        pub.publish(pose(args.frame, p0 + s * (goal - p0), slerp(q0, turned, s)))
        while time.monotonic() < began + k / args.rate:
            rclpy.spin_once(node, timeout_sec=0.005)
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.02)
    node.destroy_node()
    rclpy.try_shutdown()
    if refused:
        print(f'send_pose: refused: {refused[0]}', file=sys.stderr)
        return 1
    last = [f for t, f in forces if t >= settle - 0.5]
    mean = np.mean([[f.x, f.y, f.z] for f in last], axis=0) if last else np.full(3, np.nan)
    print(f'send_pose: {args.name} at {tuple(round(float(c), 4) for c in goal)}; force on it over the last 0.5 s: '
          f'{mean[0]:.3f} {mean[1]:.3f} {mean[2]:.3f} N')
    return 0


if __name__ == '__main__':
    sys.exit(main())
