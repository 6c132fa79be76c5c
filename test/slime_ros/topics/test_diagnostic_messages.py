"""The DiagnosticArray built from a node's parts: one status each, named 'node: part', with the level, message
and every figure as text, as rqt_robot_monitor reads them."""
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus

from slime_ros.topics.diagnostic_messages import diagnostic_array


def test_each_part_is_one_status_with_its_level_and_figures_as_text():
    array = diagnostic_array('slime_sim', [('simulation', 'warn', 'behind', {'behind_seconds': 0.25, 'paused': False}),
                                           ('recording', 'ok', 'not recording', {}),
                                           ('keyframes', 'error', 'x', {'rejected': 3})], Time(sec=7))
    assert array.header.stamp.sec == 7
    assert [s.name for s in array.status] == ['slime_sim: simulation', 'slime_sim: recording', 'slime_sim: keyframes']
    assert [s.level for s in array.status] == [DiagnosticStatus.WARN, DiagnosticStatus.OK, DiagnosticStatus.ERROR]
    assert {(v.key, v.value) for v in array.status[0].values} == {('behind_seconds', '0.25'), ('paused', 'False')}
    assert array.status[2].values[0].value == '3' and array.status[1].message == 'not recording'
    assert {s.hardware_id for s in array.status} == {'slime_ros'}
