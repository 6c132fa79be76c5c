"""replay: play a slime_ros MCAP log back onto ROS 2, or inspect, convert or rescue it.

    ros2 run slime_ros replay LOG.mcap [--rate F] [--loop] [--start S] [--remap FROM:=TO ...]
                                       [--topics T ...] [--depth N] [--wait-for-subscribers S]
                                       [--ros-args ...]
    replay LOG.mcap --summary          topics, counts, duration, RMS at each keyframe
    replay LOG.mcap --to-rerun OUT.rrd convert to a rerun recording
    replay LOG.mcap --recover OUT.mcap rescue a log whose writer was killed

Messages go out as their recorded bytes, with each topic's recorded QoS, at
their recorded (simulation) times scaled by --rate (0 = as fast as
possible). `/clock` is republished as recorded, or made from the log times
if the log has none, so `use_sim_time` nodes follow. With --start the
messages of each latched topic before the start (up to its depth: the
recorded one, or for a log recorded as rosbag2 does, with depth 0, the
node's own for its topics and 10 for others) are sent first, so late
joiners see the state they would have seen. Exit codes: 0 done, 1 the log
cannot be read, 2 bad arguments."""
import argparse
import sys
import time
from collections import deque

from slime_ros.logs.mcap_log import (LogError, messages, offered_qos, print_summary, read_summary, recover,
                                     summarize, to_rerun)


def parse_args(argv):
    p = argparse.ArgumentParser(prog='replay', description=__doc__.splitlines()[0])
    p.add_argument('log', help='an MCAP file written by sim_node or slime-sim')
    what = p.add_mutually_exclusive_group()
    what.add_argument('--summary', action='store_true', help='print topics, counts, duration and keyframe RMS')
    what.add_argument('--to-rerun', metavar='OUT.rrd', help='convert the log to a rerun recording')
    what.add_argument('--recover', metavar='OUT.mcap', help='rewrite the readable part of a damaged log')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1; 0 = no waiting)')
    p.add_argument('--loop', action='store_true', help='play again from the start when done (until Ctrl-C)')
    p.add_argument('--start', type=float, default=0.0, metavar='S', help='skip the first S seconds of the log')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO', help='publish topic FROM as TO')
    p.add_argument('--topics', nargs='+', help='play only these (recorded) topics')
    p.add_argument('--depth', type=int, metavar='N',
                   help="history depth of every publisher (default: each topic's recorded depth, or the node's own "
                        "for its topics where that is 0, else 10)")
    p.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                   help='wait up to S seconds for every topic to have a subscriber before playing')
    p.add_argument('--speed-scale', type=float, default=1.0, help='--to-rerun: speed (m/s) drawn in red')
    args = p.parse_args(argv)
    if args.rate < 0 or args.start < 0 or args.wait_for_subscribers < 0:
        p.error('--rate, --start and --wait-for-subscribers must not be negative')
    if args.depth is not None and args.depth < 1:
        p.error('--depth must be at least 1')
    try:
        args.remap = dict(item.split(':=', 1) for item in args.remap)
    except ValueError:
        p.error('--remap takes FROM:=TO')
    if any(not a or not b for a, b in args.remap.items()):
        p.error('--remap takes FROM:=TO with both names')
    return args


PLAYER_DEPTH = 10  # what `ros2 bag play` keeps for a topic whose depth is not known (rosbag2's Rosbag2QoS)


def depth_of(topic, profile):
    """The history depth to replay a topic with: the recorded one; where that is 0 (rosbag2 records what the
    graph reports, which has no depth) the node's own for its topics, else the player's default."""
    from slime_ros.topics.outputs import TOPICS, resolve
    own = {resolve(name): qos.depth for name, _, qos in TOPICS.values()}
    return int(profile.get('depth', 0)) or own.get(topic, PLAYER_DEPTH)


def qos_of(profile, depth):
    """An rclpy QoSProfile from a recorded profile dict (history, reliability, durability) and a depth."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if profile.get('history') in ('keep_all', 2) else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=(ReliabilityPolicy.BEST_EFFORT if profile.get('reliability') in ('best_effort', 2)
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if profile.get('durability') in ('transient_local', 1)
                    else DurabilityPolicy.VOLATILE))


class Player:
    """Publishers for the log's topics and the timing of one pass through it."""

    def __init__(self, node, path, args):
        from rosgraph_msgs.msg import Clock

        from slime_ros.logs.mcap_log import message_class
        from slime_ros.topics.messages import stamp
        self._clock_msg = lambda ns: Clock(clock=stamp(ns * 1e-9))
        summary = read_summary(path)
        self.node, self.path, self.args = node, path, args
        self.start_ns = summary.statistics.message_start_time + int(round(args.start * 1e9))
        wanted = set(args.topics) if args.topics else None
        self.pubs, self.latched = {}, {}  # latched: topic -> depth
        for channel in summary.channels.values():
            if wanted is not None and channel.topic not in wanted:
                continue
            profile = offered_qos(channel)
            depth = args.depth if args.depth is not None else depth_of(channel.topic, profile)
            kind = message_class(summary.schemas[channel.schema_id].name)
            self.pubs[channel.topic] = node.create_publisher(kind, args.remap.get(channel.topic, channel.topic),
                                                             qos_of(profile, depth))
            if profile.get('durability') in ('transient_local', 1):
                self.latched[channel.topic] = depth
        if wanted is not None and wanted - set(self.pubs):
            raise LogError(f"no topic {', '.join(sorted(wanted - set(self.pubs)))} in {path}; it has "
                           f"{', '.join(sorted(c.topic for c in summary.channels.values()))}")
        self.clock = None  # a /clock made from the log times, for a log without one
        if '/clock' not in {c.topic for c in summary.channels.values()}:
            self.clock = node.create_publisher(Clock, args.remap.get('/clock', '/clock'), 10)
        self._last_clock = None
        self.sent = 0

    def wait_for_subscribers(self, seconds, settle=1.0):
        """Until every topic has a subscriber (at most `seconds`), then `settle` seconds more: a
        publisher counts a subscriber before that subscriber has matched it, and what is sent in
        between is dropped."""
        import rclpy
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in self.pubs.values()):
            rclpy.spin_once(self.node, timeout_sec=0.05)
        time.sleep(settle)

    def _send(self, channel, message):
        self.pubs[channel.topic].publish(message.data)
        if self.clock is not None and message.log_time != self._last_clock:  # once per time, not per message
            self._last_clock = message.log_time
            self.clock.publish(self._clock_msg(message.log_time))
        self.sent += 1

    def wait_for_acks(self, seconds=5.0):
        """Before exiting, until every subscriber has acknowledged what it was sent (at most
        `seconds`): a process that exits right after publishing may take undelivered messages
        with it, latched ones included."""
        from rclpy.duration import Duration
        deadline = time.monotonic() + seconds
        for pub in [*self.pubs.values(), *([self.clock] if self.clock is not None else [])]:
            pub.wait_for_all_acked(Duration(seconds=max(deadline - time.monotonic(), 0.0)))

    def play_once(self):
        rate = self.args.rate
        held = {}  # latched topics: their last `depth` messages before the start
        wall0 = None
        for channel, _, message in messages(self.path, list(self.pubs)):
            if message.log_time < self.start_ns:
                if channel.topic in self.latched:
                    held.setdefault(channel.topic, deque(maxlen=self.latched[channel.topic])).append((channel, message))
                continue
            if wall0 is None:
                for early in held.values():
                    for item in early:
                        self._send(*item)
                wall0 = time.monotonic()
            if rate > 0:
                delay = wall0 + (message.log_time - self.start_ns) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            self._send(channel, message)


def play(path, args, ros_args):
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init(args=['replay', *ros_args])  # never our own FROM:=TO words, which rcl would take as remaps
    node = rclpy.create_node('slime_replay')
    try:
        player = Player(node, path, args)
        if args.wait_for_subscribers:
            player.wait_for_subscribers(args.wait_for_subscribers)
        while True:
            player.play_once()
            if not args.loop:
                break
        player.wait_for_acks()
        print(f'replay: {player.sent} messages from {path}', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    args = parse_args(argv[:len(argv) - len(ros_args)])
    try:
        if args.recover:
            result = recover(args.log, args.recover)
            print(f"replay: recovered {result['messages']} messages to {args.recover}"
                  + (f" (last at {result['last_ns'] * 1e-9:.3f} s)" if result['last_ns'] is not None else '')
                  + (f"; reading stopped at: {result['damage']}" if result['damage'] else '; the log was intact'))
        elif args.summary:
            print_summary(summarize(args.log))
        elif args.to_rerun:
            clouds = to_rerun(args.log, args.to_rerun, args.speed_scale)
            print(f'replay: {clouds} clouds written to {args.to_rerun}')
        else:
            play(args.log, args, ros_args)
    except LogError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
