"""The per-step health check: non-finite values, speeds above a bound,
particles outside the domain.

One serial pass over the particles (no allocation), so it runs every step. A
failure becomes a report that names the step, the check, the worst
particles (by their step-0 index) and, for a non-finite value, the effect
whose velocity change first turned non-finite or, for a speed or domain
failure, the one that changed the worst particle's velocity most when the
step is run again from its start; the simulation then stops or
rolls the step back and retries it with smaller substeps, as the scene's
`guard` block says. It never continues silently with garbage."""
import math

import numpy as np
from numba import njit

from .schema import Field, Section, check_section

GUARD = Section('the health check after every step and what a failure does (omit: defaults)', {
    'max_speed': Field('float', 'a faster particle is a failure, m/s (null: 10 spacings per step)', None,
                       low=0.0, open_low=True, nullable=True),
    'domain_margin': Field('float', 'a particle this far outside the boundary box is a failure, in spacings',
                           2.0, low=0.0),
    'on_failure': Field('choice', 'stop: report and stop; rollback: redo the step with 2x, 4x ... substeps',
                        'stop', choices=('stop', 'rollback')),
    'max_retries': Field('int', 'rollbacks of one step before it stops with the report', 3, low=1, high=10),
}, optional=True)

OK, NON_FINITE, TOO_FAST, OUTSIDE = 0, 1, 2, 3
CHECKS = {NON_FINITE: 'non-finite', TOO_FAST: 'speed', OUTSIDE: 'domain'}


class UnstableError(RuntimeError):
    """The simulation failed its health check; `report` says where and how."""

    def __init__(self, report):
        self.report = report
        super().__init__(describe(report))


@njit(cache=True)
def _scan(x, v, vmax2, lo, hi, flags):
    """Flag each particle (0 ok, else the first failed check); return (worst check, worst particle)."""
    worst, which, top = OK, -1, -1.0
    for i in range(x.shape[0]):
        f = OK
        s2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if not (math.isfinite(x[i, 0]) and math.isfinite(x[i, 1]) and math.isfinite(x[i, 2])
                and math.isfinite(s2)):
            f = NON_FINITE
        elif s2 > vmax2:
            f = TOO_FAST
        else:
            for k in range(3):
                if x[i, k] < lo[k] or x[i, k] > hi[k]:
                    f = OUTSIDE
        flags[i] = f
        if f != OK and (worst == OK or f < worst or (f == worst and s2 > top)):
            worst, which, top = f, i, s2
    return worst, which


def domain(boxes, pad):
    """(lo, hi) the particles must stay within: the box every effect keeps them in (`boxes`, (lo, hi) pairs),
    widened by `pad` metres on each side; unbounded without one."""
    lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
    for box_lo, box_hi in boxes:
        lo, hi = np.maximum(lo, box_lo), np.minimum(hi, box_hi)
    return lo - pad, hi + pad


class Guard:
    """The check of one simulation: `params` is the scene's guard block (None: its defaults), `boxes` the
    effects' bounds."""

    def __init__(self, params, spacing, dt, count, boxes):
        self.params = params if params is not None else check_section({}, GUARD, '<defaults>', 'guard')
        speed = self.params.max_speed
        self.max_speed = speed if speed is not None else 10.0 * spacing / dt
        self.lo, self.hi = domain(boxes, self.params.domain_margin * spacing)
        self.flags = np.zeros(count, dtype=np.int8)
        self.worst = -1

    def check(self, state, substeps, bad_effect=None):
        """None if the state is healthy, else the failure report (`substeps`: how many the step took)."""
        worst, which = _scan(state.x, state.v, self.max_speed ** 2, self.lo, self.hi, self.flags)
        self.worst = which  # its index in the simulation's current particle order
        if worst == OK:
            return None
        failed = np.flatnonzero(self.flags == worst)
        ids = state.ids
        speeds = np.linalg.norm(state.v[failed].astype(np.float64), axis=1)
        top = np.argsort(-np.nan_to_num(speeds, nan=np.inf))[:10]
        order = failed[top]
        return {'step': state.step, 'time': state.time, 'check': CHECKS[worst], 'count': int(failed.size),
                'particles': [int(ids[i]) for i in order],
                'positions': state.x[order].astype(np.float64).tolist(),
                'speeds': speeds[top].tolist(),
                'worst_particle': int(ids[which]), 'max_speed_allowed': self.max_speed,
                'domain': [self.lo.tolist(), self.hi.tolist()], 'effect': bad_effect,
                'substeps': substeps}


def describe(report):
    """One line for logs and exit messages."""
    what = {'non-finite': 'non-finite position or velocity',
            'speed': f"speed over {report['max_speed_allowed']:.3g} m/s",
            'domain': 'outside the domain (the boundary box plus guard.domain_margin)'}[report['check']]
    effect = ''
    if report.get('effect'):
        effect = (f", first in {report['effect']}'s velocity change" if report['check'] == 'non-finite'
                  else f", mostly from {report['effect']}'s velocity change")
    hint = {'non-finite': 'lower time.dt, or add time.adaptive',
            'speed': 'lower time.dt, add time.adaptive, or raise guard.max_speed',
            'domain': 'lower time.dt or check the walls'}[report['check']]
    return (f"step {report['step']}: {report['count']} particle(s) {what}{effect} "
            f"(worst: particle {report['worst_particle']}, {report['substeps']} substep(s)); {hint}")
