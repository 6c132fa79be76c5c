"""The MCAP recorder's pieces: schema text with every dependency once, and a writer that finishes cleanly."""
import io

import pytest
from mcap.reader import make_reader

from slime_ros.recording import McapRecorder, message_definition


def test_schema_text_is_the_msg_then_each_dependency_once():
    text = message_definition('sensor_msgs/msg/PointCloud2')
    sections = text.split('=' * 80 + '\n')
    assert 'PointField[] fields' in sections[0] and 'MSG:' not in sections[0]
    names = [s.splitlines()[0] for s in sections[1:]]
    assert sorted(names) == ['MSG: builtin_interfaces/Time', 'MSG: sensor_msgs/PointField', 'MSG: std_msgs/Header']
    assert len(set(names)) == len(names)


def test_unknown_interfaces_are_a_clear_error():
    with pytest.raises(FileNotFoundError, match='no nope_msgs/msg/Thing.msg'):
        message_definition('nope_msgs/msg/Thing')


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
