"""solver.progress for a terminal: each long set-up stage as a tqdm bar on stderr, drawn once the stage has
taken a second (a quick one shows nothing) and redrawn every second while it runs, so a stage whose single
unit takes long (a keyframe fill of millions of points) still shows its name and elapsed time."""
from contextlib import contextmanager

from tqdm import tqdm

from solver.progress import DELAY, ticking


class Bars:
    def __init__(self, enabled=True):
        self.enabled = enabled

    @contextmanager
    def stage(self, name, total=None):
        if not self.enabled:
            yield lambda count=1: None
            return
        with tqdm(total=total, desc=name, delay=DELAY, leave=False, unit='', dynamic_ncols=True) as bar, \
                ticking(DELAY, bar.refresh):
            yield bar.update
