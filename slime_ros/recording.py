"""MCAP recording in the form rosbag2 writes: profile `ros2`, schemas
`pkg/msg/Type` encoded `ros2msg` with the full dependency text, messages
`cdr` (rclpy's serializer), log and publish time = the simulation-time stamp
in integer nanoseconds, zstd-compressed chunks with statistics and summary.

The recorder takes already-serialized bytes, so a caller that publishes can
write exactly the bytes it sent. Usable as a context manager; finish() is
safe to call twice."""
import os
import re
import sys

from mcap.writer import CompressionType, Writer

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
              'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _msg_file(package, name):
    roots = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]
    for root in roots:
        path = os.path.join(root, 'share', package, 'msg', f'{name}.msg')
        if os.path.isfile(path):
            return path
    raise FileNotFoundError(f'no {package}/msg/{name}.msg under {", ".join(roots)}; is the interface installed?')


def _dependencies(package, text):
    """pkg/Type names a .msg text refers to, in order of first use (constants and
    primitive fields need nothing)."""
    found = []
    for raw in text.splitlines():
        tokens = raw.split('#', 1)[0].split()
        if len(tokens) < 2:
            continue
        kind = re.sub(r'(\[.*\]|<=\d+)$', '', tokens[0])  # Type[], Type[3], Type[<=3], string<=10
        if kind in PRIMITIVES:
            continue
        full = kind if '/' in kind else f'{package}/{kind}'
        if full not in found:
            found.append(full)
    return found


def message_definition(type_name):
    """The ros2msg schema text of `pkg/msg/Type`: its .msg, then each dependency
    once, each after a line of 80 '=' and `MSG: pkg/Type`."""
    package, _, name = type_name.split('/')
    top = open(_msg_file(package, name), encoding='utf-8').read()
    parts, seen, todo = [top.rstrip('\n')], set(), _dependencies(package, top)
    while todo:
        dep = todo.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dep_pkg, dep_name = dep.split('/')
        text = open(_msg_file(dep_pkg, dep_name), encoding='utf-8').read()
        parts.append('=' * 80 + f'\nMSG: {dep}\n' + text.rstrip('\n'))
        todo += [d for d in _dependencies(dep_pkg, text) if d not in seen]
    return '\n'.join(parts) + '\n'


def qos_yaml(reliable=True, transient_local=False, depth=5):
    """offered_qos_profiles metadata, in rosbag2's YAML layout (enum values as numbers)."""
    return ('- history: 1\n'
            f'  depth: {depth}\n'
            f"  reliability: {1 if reliable else 2}\n"
            f"  durability: {1 if transient_local else 2}\n"
            '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
            '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
            '  liveliness: 1\n'
            '  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n'
            '  avoid_ros_namespace_conventions: false\n')


class McapRecorder:
    """Writes serialized ROS 2 messages to one .mcap file."""

    def __init__(self, path, compression='zstd', chunk_size=1 << 20):
        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"compression must be one of {', '.join(kinds)}, got {compression!r}")
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.path = path
        self._file = open(path, 'wb')
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile='ros2', library='slime_ros')
        self._schemas, self._channels, self._sequence = {}, {}, {}
        self.finished = False

    def channel(self, topic, type_name, qos=None):
        """Register a topic once; returns its channel id."""
        if topic not in self._channels:
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    type_name, 'ros2msg', message_definition(type_name).encode())
            self._channels[topic] = self._writer.register_channel(
                topic, 'cdr', self._schemas[type_name], {'offered_qos_profiles': qos or qos_yaml()})
            self._sequence[topic] = 0
        return self._channels[topic]

    def write(self, topic, type_name, data, t_ns, qos=None):
        channel = self.channel(topic, type_name, qos)
        self._sequence[topic] += 1
        self._writer.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns,
                                 sequence=self._sequence[topic])

    def finish(self):
        if self.finished:
            return
        self.finished = True
        self._writer.finish()
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.finish()
