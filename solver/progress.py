"""Progress of long set-up work (sampling bodies and keyframe meshes, the first neighbour build, the JIT
warm-up), told through an object the caller passes, so that the solver needs no user interface: the CLIs
pass one that draws tqdm bars, the node one that publishes status lines, and the default tells nothing."""
import threading
from contextlib import contextmanager

DELAY = 1.0  # s a stage runs before it is told (a bar drawn, a status line sent), then again every DELAY


class Quiet:
    """Tells nothing. `stage(name, total)` is a context whose value, called with a count, advances it."""

    @contextmanager
    def stage(self, name, total=None):
        yield _nothing


def _nothing(count=1):
    return None


QUIET = Quiet()


@contextmanager
def ticking(period, tick):
    """Call tick() every `period` seconds, from a thread, while the context is open (a stage whose single
    unit takes long is still told, with its elapsed time)."""
    done = threading.Event()

    def run():
        while not done.wait(period):
            tick()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
