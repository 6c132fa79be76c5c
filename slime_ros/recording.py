"""MCAP recording in the form rosbag2 writes: profile `ros2`, schemas
`pkg/msg/Type` encoded `ros2msg` with the full dependency text, messages
`cdr` (rclpy's serializer), log and publish time = the simulation-time stamp
in integer nanoseconds, compressed chunks with statistics and summary, and a
`rosbag2` metadata record (version 9) so that `ros2 bag info/play` take the
file without a metadata.yaml.

The recorder takes already-serialized bytes, so a caller that publishes can
write exactly the bytes it sent. Each finished chunk is flushed to the OS at
once, so a SIGKILL loses at most the chunk being filled (chunk_size bytes of
uncompressed messages; `slime_ros.mcap_log.recover` rescues the rest).
Usable as a context manager; finish() is safe to call twice."""
import os
import re
import sys

import yaml
from mcap.writer import CompressionType, Writer

from slime_ros.mcap_settings import CHUNK_BYTES, COMPRESSIONS, MIN_CHUNK_BYTES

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


INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it


def qos_profile(reliable=True, transient_local=False, depth=5):
    """One offered QoS profile as rosbag2 (metadata version 9) writes it: policies by name."""
    return {'history': 'keep_last', 'depth': depth, 'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if transient_local else 'volatile', 'deadline': dict(INFINITE),
            'lifespan': dict(INFINITE), 'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False}


COMPRESSION = dict(zip(COMPRESSIONS, (CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE)))


class McapRecorder:
    """Writes serialized ROS 2 messages to one .mcap file."""

    def __init__(self, path, compression='zstd', chunk_size=CHUNK_BYTES):
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, got {compression!r}")
        if chunk_size < MIN_CHUNK_BYTES:
            raise ValueError(f'chunk_size must be at least {MIN_CHUNK_BYTES} bytes, got {chunk_size}')
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.path = path
        self._file = open(path, 'wb')
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSION[compression])
        self._writer.start(profile='ros2', library='slime_ros')
        self._schemas, self._channels = {}, {}
        self._topics = {}  # topic -> [type, qos profile, messages so far (also the sequence number)]
        self._start, self._end = None, 0
        self.finished = False

    def channel(self, topic, type_name, qos=None, definition=None):
        """Register a topic once (qos: a qos_profile dict); returns its channel id."""
        if topic not in self._channels:
            if type_name not in self._schemas:
                text = definition if definition is not None else message_definition(type_name)
                self._schemas[type_name] = self._writer.register_schema(type_name, 'ros2msg', text.encode())
            qos = qos or qos_profile()
            self._channels[topic] = self._writer.register_channel(
                topic, 'cdr', self._schemas[type_name],
                {'offered_qos_profiles': yaml.safe_dump([qos], default_flow_style=False, sort_keys=False)})
            self._topics[topic] = [type_name, qos, 0]
        return self._channels[topic]

    def write(self, topic, type_name, data, t_ns, qos=None):
        channel = self.channel(topic, type_name, qos)
        self._topics[topic][2] += 1
        self._start = t_ns if self._start is None else min(self._start, t_ns)
        self._end = max(self._end, t_ns)
        before = self._file.tell()
        self._writer.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns,
                                 sequence=self._topics[topic][2])
        if self._file.tell() != before:  # a chunk was written: hand it to the OS now
            self._file.flush()

    def bag_metadata(self):
        """rosbag2's BagMetadata (version 9), as `ros2 bag record` stores it in the file."""
        start, end = self._start or 0, self._end
        count = sum(n for _, _, n in self._topics.values())
        name = os.path.basename(self.path)
        return {
            'version': 9, 'storage_identifier': 'mcap', 'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': topic, 'type': kind, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': [qos], 'type_description_hash': ''},
                 'message_count': n} for topic, (kind, qos, n) in self._topics.items()],
            'compression_format': '', 'compression_mode': '', 'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': end - start}, 'message_count': count}],
            'custom_data': {}, 'ros_distro': 'jazzy'}

    def finish(self):
        if self.finished:
            return
        self.finished = True
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.bag_metadata(), default_flow_style=False, sort_keys=False),
            'ROS_DISTRO': 'jazzy'})
        self._writer.finish()
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.finish()
