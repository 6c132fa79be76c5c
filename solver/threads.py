"""How many numba threads a step gets, chosen by measuring: whichever of 1 and all is faster here, now.

numba's OpenMP threads meet at the end of every parallel region (a step has
about fifteen per substep). On a quiet machine two threads halve a 10k step;
beside one busy process a thread that the OS has parked holds the other at
every meeting, and two threads are slower than one (bench/bench_threads.py).
The load is not known in advance and changes while a node runs, so the Tuner
times the steps it is given, keeps the faster count, and measures both
again every `every` steps (more, when the other count was so much slower
that its trial steps would take over 2% of the time), or at once when the
kept count's steps come to cost twice what they did: a load that arrives is
followed within a few steps, one that leaves within `every` or so.

The OpenMP wait policy is left as libgomp has it: limiting the spin
(GOMP_SPINCOUNT=3000) or making threads sleep at once
(OMP_WAIT_POLICY=PASSIVE) made a quiet step no consistently faster (the spin
limit from 32% faster to 19% slower over two runs, PASSIVE 7-121% slower), and beside a busy
process two threads stayed slower than one at every size but one
(bench/bench_threads.py; the figures are in docs/performance.md).
"""
import math

import numba

DRIFT = 2.0  # the best count's running cost over its measured one that calls for measuring again
OVERHEAD = 0.02  # at most this share of the time goes to trial steps at a slower count
RECHECK = 16  # steps after a first measurement that kept fewer than all threads before measuring again


class Tuner:
    """Picks the thread count of each step from the measured time per substep of steps taken with each.

    `choose()` gives the count for the next step (and sets it in numba); `record(seconds, substeps)` tells
    how long that step took. `most` is the largest count (numba's default: all cores). A measurement is
    `trials` steps at each count in Thue-Morse order (1 2 2 1 for 2, 1 2 2 1 2 1 1 2 for 4), so that a
    cost drifting steadily through the run (the body falls, lands, flows) weighs on both counts alike, and
    is judged by the mean cost per substep. Measuring starts at the second step (the first may pair a
    keyframe in the step); trials 0: never, always `most`. A first measurement that keeps fewer threads than
    `most` is taken again RECHECK steps later: beside the trials of a run's first steps a start-up transient
    (a recording's first writes) can make all threads look slower on a quiet machine, and a 42-step make run
    then stepped at one thread throughout (1 run in 5, 1.6 times slower)."""

    def __init__(self, most=None, every=100, trials=2):
        self.most = most or numba.config.NUMBA_NUM_THREADS
        self.counts = sorted({1, self.most})
        self.every, self.trials = every, trials
        self._every = every  # steps at `best` before measuring again (longer when the other count is far slower)
        self.best = self.most
        self.used = {}  # count -> steps taken with it, for summaries
        self._measure()
        self._plan.insert(0, None)  # the first step is not measured: it may pair a keyframe or compile
        self._trial = None  # the count of the step being taken, if it is a trial
        self._at_best = False  # the step being taken runs at `best` (not a trial, not forced)
        self._expected = self._running = None  # best's measured cost per substep, and a running mean since

    def _measure(self):
        order = [bin(k).count('1') % 2 for k in range(len(self.counts) * self.trials)]
        self._plan = [self.counts[b % len(self.counts)] for b in order] if len(self.counts) > 1 else \
            [self.counts[0]] * self.trials
        self._costs = {c: [] for c in self.counts}
        self._since = 0

    def choose(self, forced=None):
        """The count for the next step; `forced` (say 1 while another process of ours computes) overrides,
        and that step is not measured."""
        self._trial, self._at_best = None, False
        if forced is not None:
            count = forced
        elif self._plan:
            count = self._trial = self._plan.pop(0)
            if count is None:
                count = self.best
        else:
            count, self._at_best = self.best, True
            self._since += 1
            if self._since >= self._every:
                self._measure()
        self.used[count] = self.used.get(count, 0) + 1
        numba.set_num_threads(count)
        return count

    def record(self, seconds, substeps=1):
        """The step just taken took `seconds` over `substeps` substeps. A best count whose steps have come to
        cost twice what it was measured at (a load arrived) is measured again at once."""
        cost = seconds / max(substeps, 1)
        if self._at_best and self._expected is not None:
            self._running = cost if self._running is None else 0.7 * self._running + 0.3 * cost
            if self._running > DRIFT * self._expected and not self._plan:
                self._measure()
        if self._trial is None:
            return
        self._costs[self._trial].append(cost)
        if not self._plan:  # the measurement is complete
            first = self._expected is None
            means = {c: sum(v) / len(v) for c, v in self._costs.items() if v}
            self.best = min(means, key=means.get)
            self._expected, self._running = means[self.best], None
            # the slower the other count, the dearer its trials: measure again less often
            ratio = max(means.values()) / means[self.best]
            self._every = max(self.every, math.ceil(self.trials * (ratio - 1.0) / OVERHEAD))
            if first and self.best != self.most:
                self._every = min(self._every, RECHECK)
