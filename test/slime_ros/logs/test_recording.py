"""The MCAP recorder's pieces: schema text with every dependency once, and a writer that finishes cleanly."""
import io
import os
import re
import sys

import pytest
import yaml
from mcap.reader import make_reader

from slime_ros.logs.recording import McapRecorder, message_definition, qos_profile, type_hash


def msg_text(package, name):
    return open(os.path.join(sys.prefix, 'share', package, 'msg', f'{name}.msg'), encoding='utf-8').read()


def test_schema_text_is_the_msg_then_each_dependency_depth_first_and_sorted_as_rosbag2_writes_it():
    # rosbag2_cpp LocalMessageDefinitionSource::get_full_text (Jazzy): the file as stored, then for each
    # dependency (a std::set: sorted) not seen yet "\n", 80 '=', "\nMSG: pkg/Type\n" and its own text, recursively
    sep = '\n' + '=' * 80 + '\nMSG: '
    assert message_definition('sensor_msgs/msg/PointCloud2') == (
        msg_text('sensor_msgs', 'PointCloud2') + sep + 'sensor_msgs/PointField\n' + msg_text('sensor_msgs', 'PointField')
        + sep + 'std_msgs/Header\n' + msg_text('std_msgs', 'Header')
        + sep + 'builtin_interfaces/Time\n' + msg_text('builtin_interfaces', 'Time'))
    names = re.findall(r'^MSG: (\S+)$', message_definition('visualization_msgs/msg/Marker'), re.M)
    assert names == ['builtin_interfaces/Duration', 'geometry_msgs/Point', 'geometry_msgs/Pose',
                     'geometry_msgs/Quaternion',  # Pose's, before Marker's next one
                     'geometry_msgs/Vector3', 'sensor_msgs/CompressedImage', 'std_msgs/Header',
                     'builtin_interfaces/Time', 'std_msgs/ColorRGBA', 'visualization_msgs/MeshFile',
                     'visualization_msgs/UVCoordinate']
    assert message_definition('std_msgs/msg/String') == msg_text('std_msgs', 'String')


def test_unknown_interfaces_are_a_clear_error_and_have_no_type_hash():
    with pytest.raises(FileNotFoundError, match='no nope_msgs/msg/Thing.msg'):
        message_definition('nope_msgs/msg/Thing')
    assert type_hash('nope_msgs/msg/Thing') == ''


def test_channels_carry_the_qos_and_type_hash_as_rosbag2_writes_them(tmp_path):
    path = tmp_path / 'a.mcap'
    with McapRecorder(str(path)) as rec:
        rec.write('/latched', 'std_msgs/msg/String', b'\x00\x01\x00\x00' + bytes(8), 5,
                  qos_profile(transient_local=True))
    (channel,) = make_reader(io.BytesIO(path.read_bytes())).get_summary().channels.values()
    # rosbag2_storage_mcap create_topic: exactly these two keys; the QoS as rosbag2_storage/qos.cpp encodes
    # (version 9) what the graph reports of a publisher (history unknown, depth 0), dumped by yaml-cpp
    assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
    infinite = '    sec: 9223372036\n    nsec: 854775807'
    assert channel.metadata['offered_qos_profiles'] == (
        '- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: transient_local\n'
        f'  deadline:\n{infinite}\n  lifespan:\n{infinite}\n  liveliness: automatic\n'
        f'  liveliness_lease_duration:\n{infinite}\n  avoid_ros_namespace_conventions: false')
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', channel.metadata['topic_type_hash'])


def test_recorder_finishes_twice_safely_and_writes_a_summary(tmp_path):
    path = tmp_path / 'a.mcap'
    with McapRecorder(str(path)) as rec:
        rec.write('/clock', 'rosgraph_msgs/msg/Clock', b'\x00\x01\x00\x00' + bytes(8), 5)
    rec.finish()
    reader = make_reader(io.BytesIO(path.read_bytes()))
    summary = reader.get_summary()
    assert summary.statistics.message_count == 1
    channel = next(iter(summary.channels.values()))
    assert channel.message_encoding == 'cdr' and 'offered_qos_profiles' in channel.metadata
    assert next(iter(summary.schemas.values())).encoding == 'ros2msg'
    with pytest.raises(ValueError, match='compression must be one of'):
        McapRecorder(str(tmp_path / 'b.mcap'), compression='gzip')


def test_qos_and_bag_metadata_are_what_rosbag2_jazzy_reads(tmp_path):
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosReliability
    path = tmp_path / 'q.mcap'
    clock = b'\x00\x01\x00\x00' + bytes(8)
    with McapRecorder(str(path)) as rec:
        for k in range(3):
            rec.write('/clock', 'rosgraph_msgs/msg/Clock', clock, 1000 * (k + 1), qos_profile())
        rec.write('/latched', 'rosgraph_msgs/msg/Clock', clock, 2500, qos_profile(transient_local=True))
    with AnyReader([Path(path)]) as reader:  # rosbags parses offered_qos_profiles itself
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    assert qos['/clock'].reliability == QosReliability.RELIABLE and qos['/clock'].durability == QosDurability.VOLATILE
    assert qos['/latched'].durability == QosDurability.TRANSIENT_LOCAL
    reader = make_reader(io.BytesIO(path.read_bytes()))
    (record,) = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert set(record.metadata) == {'serialized_metadata'}  # rosbag2_storage_mcap update_metadata writes only this
    bag = yaml.safe_load(record.metadata['serialized_metadata'])
    # every field rosbag2's BagMetadata decoder reads at version 9 (rosbag2_storage/yaml.hpp)
    assert set(bag) == {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                        'topics_with_message_count', 'relative_file_paths', 'compression_format', 'compression_mode',
                        'files', 'custom_data', 'ros_distro'}
    assert isinstance(bag['custom_data'], dict) and bag['ros_distro'] == 'jazzy'
    assert set(bag['files'][0]) == {'path', 'starting_time', 'duration', 'message_count'}
    meta = bag['topics_with_message_count'][0]['topic_metadata']
    assert set(meta) == {'name', 'type', 'serialization_format', 'offered_qos_profiles', 'type_description_hash'}
    assert set(meta['offered_qos_profiles'][0]) == {'history', 'depth', 'reliability', 'durability', 'deadline',
                                                   'lifespan', 'liveliness', 'liveliness_lease_duration',
                                                   'avoid_ros_namespace_conventions'}
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap' and bag['message_count'] == 4
    assert bag['starting_time'] == {'nanoseconds_since_epoch': 1000} and bag['duration'] == {'nanoseconds': 2000}
    topics = {t['topic_metadata']['name']: t for t in bag['topics_with_message_count']}
    assert topics['/clock']['message_count'] == 3
    assert topics['/clock']['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    assert topics['/latched']['topic_metadata']['offered_qos_profiles'][0]['durability'] == 'transient_local'


def test_each_finished_chunk_is_on_disk_before_the_file_is_finished(tmp_path):
    from slime_ros.logs.mcap_log import recover
    path = tmp_path / 'open.mcap'
    rec = McapRecorder(str(path), chunk_size=4096)
    for k in range(100):  # 100 x 1 KiB: about 25 chunks
        rec.write('/clock', 'rosgraph_msgs/msg/Clock', b'\x00\x01\x00\x00' + bytes(1020), k + 1)
    copy = tmp_path / 'as_a_kill_would_leave_it.mcap'
    copy.write_bytes(path.read_bytes())  # read through another handle, writer still open
    result = recover(str(copy), str(tmp_path / 'fixed.mcap'))
    assert 100 - 5 <= result['messages'] < 100  # all but the chunk being filled
    rec.finish()
