"""Things a run does at its own rate of simulated time (a cloud, a surface, an image), whatever the step."""


class Due:
    """Called with each frame's time: True on the first frame of each 1 / rate of simulated time (rate 0:
    never). `rate` may change between calls."""

    def __init__(self, rate):
        self.rate, self._slot = rate, None

    def __call__(self, t):
        if self.rate <= 0.0:
            return False
        slot = int(t * self.rate + 1e-9)
        due, self._slot = slot != self._slot, slot
        return due
