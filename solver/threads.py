"""How many numba threads a step gets, chosen by measuring: whichever of 1 and all is faster here, now.

numba's OpenMP threads meet at the end of every parallel region (a step has
about fifteen per substep). On a quiet machine two threads halve a 10k step;
beside one busy process a thread that the OS has parked holds the other at
every meeting, and two threads are slower than one (bench/bench_threads.py).
The load is not known in advance and changes while a node runs, so the Tuner
times the steps it is given, keeps the faster count, and measures both
again every `every` steps: a load that comes or goes is followed within that
many steps, at the cost of `trials` steps at the slower count each time.

The OpenMP wait policy is left as libgomp has it: with the Tuner, limiting the
spin (GOMP_SPINCOUNT=3000) or making threads sleep (OMP_WAIT_POLICY=PASSIVE)
cost 12% and more on a quiet machine and bought nothing the Tuner does not
(bench/bench_threads.py: the figures are in the README).
"""

class Tuner:
    """Picks the thread count of each step from the measured time per substep of steps taken with each.

    `choose()` gives the count for the next step (and sets it in numba); `record(seconds, substeps)` tells
    how long that step took. `most` is the largest count (numba's default: all cores). A measurement is
    `trials` steps at each count in Thue-Morse order (1 2 2 1 for 2, 1 2 2 1 2 1 1 2 for 4), from the
    second step on (the first may pair a keyframe in the step), so that a cost drifting
    steadily through the run (the body falls, lands, flows) weighs on both counts alike, and is judged by
    the mean cost per substep."""

    def __init__(self, most=None, every=100, trials=2):
        import numba
        self._numba = numba
        self.most = most or numba.config.NUMBA_NUM_THREADS
        self.counts = sorted({1, self.most})
        self.every, self.trials = every, trials
        self.best = self.most
        self.used = {}  # count -> steps taken with it, for summaries
        self._measure()
        self._plan.insert(0, None)  # the first step is not measured: it may pair a keyframe or compile
        self._trial = None  # the count of the step being taken, if it is a trial

    def _measure(self):
        order = [bin(k).count('1') % 2 for k in range(len(self.counts) * self.trials)]
        self._plan = [self.counts[b % len(self.counts)] for b in order] if len(self.counts) > 1 else \
            [self.counts[0]] * self.trials
        self._costs = {c: [] for c in self.counts}
        self._since = 0

    def choose(self, forced=None):
        """The count for the next step; `forced` (say 1 while another process of ours computes) overrides,
        and that step is not measured."""
        self._trial = None
        if forced is not None:
            count = forced
        elif self._plan:
            count = self._trial = self._plan.pop(0)
            if count is None:
                count = self.best
        else:
            count = self.best
            self._since += 1
            if self._since >= self.every:
                self._measure()
        self.used[count] = self.used.get(count, 0) + 1
        self._numba.set_num_threads(count)
        return count

    def record(self, seconds, substeps=1):
        """The step just taken took `seconds` over `substeps` substeps."""
        if self._trial is None:
            return
        self._costs[self._trial].append(seconds / max(substeps, 1))
        if not self._plan:  # the measurement is complete
            means = {c: sum(v) / len(v) for c, v in self._costs.items() if v}
            self.best = min(means, key=means.get)
