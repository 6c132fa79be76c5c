"""Busy processes beside a measurement (the load a benchmark compares its quiet figures against), ended
whatever the measurement does."""
import subprocess
import sys
from contextlib import contextmanager

SPIN = (sys.executable, '-c', 'while True: pass')


@contextmanager
def busy_processes(n, command=SPIN):
    """n processes running `command` (a CPU-bound loop) for the duration of the block."""
    procs = [subprocess.Popen(list(command), stdout=subprocess.DEVNULL) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait()


def beside(load):
    """The block run beside one `yes > /dev/null` for load 'busy', alone for 'quiet'."""
    return busy_processes(1 if load == 'busy' else 0, ('yes',))
