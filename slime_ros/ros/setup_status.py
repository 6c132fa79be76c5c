"""solver.progress for the node: a set-up stage that has taken over a second is told as a `setting_up` line
on ~/status (step 0 and time 0 as every status line has a step and a time, stage, done, total, seconds),
again every second while it runs. Not logged: the console of a
start-up refused for a bad value stays one line, however long the build before it took. These lines come
before the recording starts, so they are published only."""
import time
from contextlib import contextmanager

from slime_ros.topics.outputs import status_message
from solver.progress import DELAY, ticking


class StatusProgress:
    def __init__(self, publisher):
        self.publisher = publisher

    @contextmanager
    def stage(self, name, total=None):
        count, start = [0], time.monotonic()

        def tell():
            self.publisher.publish(status_message('setting_up', 0, 0.0, stage=name, done=count[0], total=total,
                                                  seconds=round(time.monotonic() - start, 1)))

        def advance(k=1):
            count[0] += k

        with ticking(DELAY, tell):
            yield advance
