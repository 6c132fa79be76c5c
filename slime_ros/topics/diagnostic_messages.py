"""The node's health as diagnostic_msgs/DiagnosticArray, the message rqt_robot_monitor, the diagnostic
aggregator and Foxglove read from /diagnostics: one DiagnosticStatus per part, named 'node: part', its
level OK, WARN or ERROR, a one-line message and its figures as strings."""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}
HARDWARE_ID = 'slime_ros'


def _text(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def diagnostic_array(node_name, parts, stamp):
    """parts: (part, level ('ok' | 'warn' | 'error'), message, {key: value}) each; stamp: a
    builtin_interfaces Time."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    for part, level, message, values in parts:
        array.status.append(DiagnosticStatus(
            level=LEVELS[level], name=f'{node_name}: {part}', message=message, hardware_id=HARDWARE_ID,
            values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()]))
    return array
