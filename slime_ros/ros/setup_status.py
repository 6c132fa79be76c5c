"""solver.progress for the node: a set-up stage that has taken over a second is told as a `setting_up` line
on ~/status (stage, done, total, seconds) and in the node's log, again every second while it runs. These
lines come before the recording starts, so they are published only."""
import json
import time
from contextlib import contextmanager

from std_msgs.msg import String

from solver.progress import ticking

DELAY = 1.0  # s before a stage is told, and between its lines


class StatusProgress:
    def __init__(self, publisher, logger):
        self.publisher, self.logger = publisher, logger

    @contextmanager
    def stage(self, name, total=None):
        count, start = [0], time.monotonic()

        def tell():
            seconds = time.monotonic() - start
            self.publisher.publish(String(data=json.dumps({'event': 'setting_up', 'stage': name, 'done': count[0],
                                                           'total': total, 'seconds': round(seconds, 1)})))
            self.logger.info(f"setting up: {name}: {count[0]}{'' if total is None else f' of {total}'} "
                             f'({seconds:.0f} s)')

        def advance(k=1):
            count[0] += k

        with ticking(DELAY, tell):
            yield advance
