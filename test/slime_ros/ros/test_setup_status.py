"""The node's set-up progress: a stage over a second is told as setting_up status lines every second while it
runs, with its count and total; a quick stage tells nothing."""
import json
import time

from slime_ros.ros.setup_status import StatusProgress


class Publisher:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(json.loads(msg.data))


def test_a_long_stage_is_told_every_second_and_a_quick_one_not_at_all():
    publisher = Publisher()
    progress = StatusProgress(publisher)
    with progress.stage('quick', 4) as advance:
        advance(4)
    assert not publisher.sent
    with progress.stage('sampling body 0 (sphere)', 10) as advance:
        for _ in range(5):
            time.sleep(0.5)
            advance(2)
    lines = publisher.sent
    assert len(lines) >= 2 and {line['event'] for line in lines} == {'setting_up'}
    assert all(line['stage'] == 'sampling body 0 (sphere)' and line['total'] == 10 for line in lines)
    assert [line['done'] for line in lines] == sorted(line['done'] for line in lines) and lines[-1]['done'] > 0
    assert lines[0]['seconds'] >= 1.0 and all(line['step'] == 0 and line['time'] == 0.0 for line in lines)
