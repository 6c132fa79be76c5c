"""MCAP recording in the form rosbag2 (Jazzy) writes: profile `ros2`, schemas
`pkg/msg/Type` encoded `ros2msg` with the full dependency text in rosbag2's
order, channels with `offered_qos_profiles` (as the graph reports them) and
`topic_type_hash` (RIHS01), messages `cdr` (rclpy's serializer), log and
publish time = the simulation-time stamp in integer nanoseconds, compressed
chunks with statistics and summary, and a `rosbag2` metadata record
(version 9) so that `ros2 bag info/play` take the file without a
metadata.yaml.

The recorder takes already-serialized bytes, so a caller that publishes can
write exactly the bytes it sent. Each finished chunk is flushed to the OS at
once, so a SIGKILL loses at most the chunk being filled (chunk_size bytes of
uncompressed messages; `slime_ros.logs.mcap_log.recover` rescues the rest).
Usable as a context manager; finish() is safe to call twice."""
import json
import os
import re
import sys

import yaml
from mcap.writer import CompressionType, Writer

from slime_ros.logs.mcap_settings import CHUNK_BYTES, COMPRESSIONS, MIN_CHUNK_BYTES

# rosbag2's (Jazzy, rosbag2_cpp LocalMessageDefinitionSource) reading of a .msg: the first word of each line
# is a field type; these need no definition (rosbag2 lacks wstring and falls back to the .idl text for a type
# with one; none of the types recorded here has one)
FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
              'uint32', 'int64', 'uint64', 'string', 'wstring'}
SEPARATOR = '=' * 80


def _interface_file(package, *parts):
    """A file of an installed interface package (share/<package>/...), or FileNotFoundError naming it."""
    roots = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]
    for root in roots:
        path = os.path.join(root, 'share', package, *parts)
        if os.path.isfile(path):
            return path
    raise FileNotFoundError(f'no {package}/{"/".join(parts)} under {", ".join(roots)}; is the interface installed?')


def _dependencies(package, text):
    """The pkg/Type names a .msg text refers to, as rosbag2 finds them: sorted, named as written (a bare
    Type is the package's own)."""
    found = set()
    for match in FIELD_TYPE.finditer(text):
        kind = match.group(1)
        if kind not in PRIMITIVES:
            found.add(kind if '/' in kind else f'{package}/{kind}')
    return sorted(found)


def message_definition(type_name):
    """The ros2msg schema text of `pkg/msg/Type` as `ros2 bag record` (Jazzy) writes it: the .msg file as
    stored, then each dependency once, depth first in sorted order, each after a newline, a line of 80 '='
    and `MSG: pkg/Type`."""
    seen = set()

    def text_of(name):
        package, kind = name.split('/')[0], name.split('/')[-1]  # pkg/Type or pkg/msg/Type
        with open(_interface_file(package, 'msg', f'{kind}.msg'), encoding='utf-8') as f:
            text = f.read()
        for dep in _dependencies(package, text):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{SEPARATOR}\nMSG: {dep}\n' + text_of(dep)
        return text

    return text_of(type_name)


def type_hash(type_name):
    """The RIHS01 type hash of `pkg/msg/Type` (what the graph reports and rosbag2 records as
    `topic_type_hash`), from the type description rosidl installs beside the .msg; '' where that is absent."""
    package, _, kind = type_name.split('/')
    try:
        with open(_interface_file(package, 'msg', f'{kind}.json'), encoding='utf-8') as f:
            description = json.load(f)
    except FileNotFoundError:
        return ''
    return next((h['hash_string'] for h in description.get('type_hashes', ()) if h['type_name'] == type_name), '')


INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it


def qos_profile(reliable=True, transient_local=False):
    """One offered QoS profile as `ros2 bag record` (metadata version 9) writes it: policies by name, and
    history and depth as the graph reports a publisher's (unknown, 0: DDS discovery does not carry them)."""
    return {'history': 'unknown', 'depth': 0, 'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if transient_local else 'volatile', 'deadline': dict(INFINITE),
            'lifespan': dict(INFINITE), 'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False}


def qos_text(qos):
    """The offered_qos_profiles value of one profile: the YAML rosbag2 dumps (no final newline)."""
    return yaml.safe_dump([qos], default_flow_style=False, sort_keys=False).rstrip('\n')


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
        self._topics = {}  # topic -> [type, qos profile, messages so far (also the sequence number), type hash]
        self._start, self._end = None, 0
        self.chunks, self.count = 0, 0  # chunks handed to the OS, messages written
        self.finished = False

    def channel(self, topic, type_name, qos=None, definition=None, hash_string=None):
        """Register a topic once (qos: a qos_profile dict; definition and hash_string: the schema text and type
        hash, looked up when not given); returns its channel id."""
        if topic not in self._channels:
            if type_name not in self._schemas:
                text = definition if definition is not None else message_definition(type_name)
                self._schemas[type_name] = self._writer.register_schema(type_name, 'ros2msg', text.encode())
            qos = qos or qos_profile()
            hash_string = type_hash(type_name) if hash_string is None else hash_string
            self._channels[topic] = self._writer.register_channel(
                topic, 'cdr', self._schemas[type_name],
                {'offered_qos_profiles': qos_text(qos), 'topic_type_hash': hash_string})
            self._topics[topic] = [type_name, qos, 0, hash_string]
        return self._channels[topic]

    def write(self, topic, type_name, data, t_ns, qos=None):
        channel = self.channel(topic, type_name, qos)
        self._topics[topic][2] += 1
        self.count += 1
        self._start = t_ns if self._start is None else min(self._start, t_ns)
        self._end = max(self._end, t_ns)
        before = self._file.tell()
        self._writer.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns,
                                 sequence=self._topics[topic][2])
        if self._file.tell() != before:  # a chunk was written: hand it to the OS now
            self._file.flush()
            self.chunks += 1

    def bytes_written(self):
        return self._file.tell() if not self.finished else os.path.getsize(self.path)

    def bag_metadata(self):
        """rosbag2's BagMetadata (version 9), as `ros2 bag record` stores it in the file."""
        start, end = self._start or 0, self._end
        count = sum(n for _, _, n, _ in self._topics.values())
        name = os.path.basename(self.path)
        return {
            'version': 9, 'storage_identifier': 'mcap', 'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': topic, 'type': kind, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': [qos], 'type_description_hash': hash_string},
                 'message_count': n} for topic, (kind, qos, n, hash_string) in self._topics.items()],
            'compression_format': '', 'compression_mode': '', 'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': end - start}, 'message_count': count}],
            'custom_data': {}, 'ros_distro': 'jazzy'}

    def finish(self):
        if self.finished:
            return
        self.finished = True
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.bag_metadata(), default_flow_style=False, sort_keys=False)})
        self._writer.finish()
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.finish()
