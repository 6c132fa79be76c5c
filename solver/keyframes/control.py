"""Steer the simulation toward its keyframes: the paper's three methods.

- direct (equation 2): v_i = k (r_i - x_i) / |r_i - x_i|, the step clamped to
  the remaining distance (no overshoot, no division by zero at the target).
- blend, method (i) (equation 3): v_i = beta v_viscoelastic + (1 - beta) v_direct.
- reference, method (ii) (equation 4): equation 1 runs unchanged, but the
  shape-matching reference moves from the lagged shape toward the keyframe
  shape, x_ref + s (k_i - x_ref) with s = (t - t0) / (t_key - t0). Shape
  matching discards translation and best-fit rotation, so the pose is steered
  as well: the body's mean velocity and angular velocity are pulled (by
  1 - exp(-h / pose_time) per substep) toward the ones that reach the keyframe's centroid and
  orientation at t_key. That adds a rigid motion to every particle alike: the
  internal, viscoelastic motion is untouched, but the body's global path is
  partly prescribed rather than free (it falls and bounces less).

Each steered step the controller also compares the velocity change that
happens with the one the viscoelastic model asked for (character_kept): a
plain, mechanistic measure of how much of the motion is still the slime's.

Whatever the method, what the control commands stays within control.max_speed and
control.max_acceleration (bounds.py): a keyframe the body cannot reach by its time is announced
(keyframe_late, with the distance left and the expected lateness) and, with control.late continue, steered
past its time until it is reached or control.max_lateness has passed.

A controller steers one body (Keyframe.body; solver.keyframes.members) or, by default, every particle of
the run as one; a simulation has one per body its keyframes address. The keyframes are taken in the order of
their times, each in turn: the segment toward one starts (t0) when
the previous one is done (its time has passed and it is not being steered late), or when it becomes the
first keyframe not done. When it starts, every particle is paired with one keyframe particle
(correspondence.correspond). After the last keyframe: `hold` keeps steering to it, `release` stops.
Method `none` pairs and measures but never steers: the uncontrolled baseline.
"""
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from ..effects.boundary import depth_behind, shift_inside
from ..frame import KeyframeReached, KeyframeReleased, KeyframeStarted, Notice
from ..metrics import chamfer
from ..rates import share_of_time
from ..rotation import extract_rotation, rotation_matrix
from ..state import Kept
from .arrival import ARRIVE_AT_REST, POSE_LEAD, Arrival, push_back, steer_shape
from .bounds import Bounds, max_distance, shape_reach
from .correspondence import correspond
from .keyframe import KeyframeError, check_method
from .members import Members
from .schedule import Schedule

@njit(cache=True, parallel=True)
def _steer_direct(x, v, dv, targets, speed, dt, beta):
    """dv so that v + dv = beta (v + dv) + (1 - beta) v_direct (beta 0: equation 2)."""
    for i in prange(x.shape[0]):
        d0 = targets[i, 0] - x[i, 0]
        d1 = targets[i, 1] - x[i, 1]
        d2 = targets[i, 2] - x[i, 2]
        dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        scale = 0.0
        if dist > 1e-12:
            scale = min(speed / dist, 1.0 / dt)  # never past the target in one step
        for a, d in ((0, d0), (1, d1), (2, d2)):
            viscoelastic = v[i, a] + dv[i, a]
            dv[i, a] = beta * viscoelastic + (1.0 - beta) * scale * d - v[i, a]


@njit(cache=True)
def _pose_error(x, v, dv, mass, targets, q, rot, out):
    """Body pose against its targets, into `out` (12 x 3): rows 0-3 centroid,
    target centroid, mean velocity (after dv), angular momentum about the
    centroid; rows 4-6 the moment matrix, rows 7-9 the inertia tensor; row 10
    the mean of dv (the external pull: gravity, as the internal forces cancel);
    out[11, 0] the body's radius (its farthest particle from the centroid). `rot`
    receives the rotation that best turns the body onto its targets (q warm)."""
    m = 0.0
    out[:, :] = 0.0
    for i in range(x.shape[0]):
        m += mass[i]
        for a in range(3):
            out[0, a] += mass[i] * x[i, a]
            out[1, a] += mass[i] * targets[i, a]
            out[2, a] += mass[i] * (v[i, a] + dv[i, a])
            out[10, a] += mass[i] * dv[i, a]
    for a in range(3):
        for row in (0, 1, 2, 10):
            out[row, a] /= m
    moment = out[4:7, :]   # sum m (t - ct)(x - c)^T, for the rotation
    inertia = out[7:10, :]
    for i in range(x.shape[0]):
        r0 = x[i, 0] - out[0, 0]
        r1 = x[i, 1] - out[0, 1]
        r2 = x[i, 2] - out[0, 2]
        w0 = v[i, 0] + dv[i, 0] - out[2, 0]
        w1 = v[i, 1] + dv[i, 1] - out[2, 1]
        w2 = v[i, 2] + dv[i, 2] - out[2, 2]
        mi = mass[i]
        out[3, 0] += mi * (r1 * w2 - r2 * w1)
        out[3, 1] += mi * (r2 * w0 - r0 * w2)
        out[3, 2] += mi * (r0 * w1 - r1 * w0)
        rr = r0 * r0 + r1 * r1 + r2 * r2
        out[11, 0] = max(out[11, 0], rr)
        for a in range(3):
            ra = x[i, a] - out[0, a]
            ta = targets[i, a] - out[1, a]
            for b in range(3):
                rb = x[i, b] - out[0, b]
                moment[a, b] += mi * ta * rb
                inertia[a, b] += mi * ((rr if a == b else 0.0) - ra * rb)
    out[11, 0] = np.sqrt(out[11, 0])
    extract_rotation(moment, q, rot, 20, 1e-9)


@njit(cache=True, parallel=True)
def _add_rigid_velocity(x, centre, du, dw, dv):
    for i in prange(x.shape[0]):
        r0 = x[i, 0] - centre[0]
        r1 = x[i, 1] - centre[1]
        r2 = x[i, 2] - centre[2]
        dv[i, 0] += du[0] + dw[1] * r2 - dw[2] * r1
        dv[i, 1] += du[1] + dw[2] * r0 - dw[0] * r2
        dv[i, 2] += du[2] + dw[0] * r1 - dw[1] * r0


@njit(cache=True)
def _change_agreement(mass, dv_physics, dv, sums):
    """Add to sums: sum m dv . dv_physics, sum m |dv|^2, sum m |dv_physics|^2, over
    the velocity change that happens (dv) and the one the viscoelastic model
    asked for (dv_physics)."""
    for i in range(dv.shape[0]):
        for a in range(3):
            sums[0] += mass[i] * dv[i, a] * dv_physics[i, a]
            sums[1] += mass[i] * dv[i, a] * dv[i, a]
            sums[2] += mass[i] * dv_physics[i, a] * dv_physics[i, a]


def _axis_angle(rot):
    angle = np.arccos(np.clip(0.5 * (np.trace(rot) - 1.0), -1.0, 1.0))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    norm = np.linalg.norm(axis)
    return axis / norm * angle if norm > 1e-12 else np.zeros(3)


def _coast(error, u, gap, share):
    """The pose's velocity error without `share` of the braking of a body that moves toward its keyframe (along
    `gap`) faster than the aim asks: the fall it is in gets it there; the window brakes it."""
    distance = np.linalg.norm(gap)
    if distance == 0.0:
        return error
    toward = gap / distance
    along = float(error @ toward)
    if along < 0.0 and float(u @ toward) > 0.0:
        return error - share * along * toward
    return error


POSE_HORIZON = 0.02  # s: the pose is steered to arrive over at least this long, however close t_key is
# s: an expected lateness within this (or one output step) is not announced: the estimate counts from rest, and a
# body already on its way gets there sooner
LATE_MARGIN = 0.02
# a segment whose pose move (the centroid's way plus the turn at the body's rim) takes more than this share of
# its time even at the control's bounds is steered at full gain from its start, not ramped in as s^2: a turn
# left for the end would need more than the bounds allow (the 90-degree turn: 3.7 spacings at its time, ramped).
# s^k's gain sums to 1 / (k + 1) of the segment: an eased ramp (liveliness) falls back to s^2 when it would not do
RAMP_POWER = 2.0
# the easing is fitted to the work left (Controller._fit_easing) until the arrival window's ramp reaches this:
# halfway through the window in time (a shape due soon after the impact shows what it needs only then)
LATE_RAMP = 0.25
# within the arrival window the pose's lag (pose_time over its ramp) is never over 1 / POSE_FIT of the time left,
# even where that is under pose_time: a disturbance late in the segment (the impact, for a keyframe due soon
# after it) dies out by the arrival (e^-4 of it left) instead of leaving the body bouncing at its time (a block
# due 0.1 s after the impact: 0.27 spacings off, 0.07 so)
POSE_FIT = 4.0


@dataclass(frozen=True, eq=False)
class Segment:
    """The stretch of time in which the body is steered toward one scheduled keyframe."""
    entry: object     # schedule.Entry
    t0: float         # when it began, s
    t_key: float      # the keyframe's target time, s
    method: str
    first: bool       # no keyframe came before it: the body is as the scene left it (falling, flowing)


@dataclass(frozen=True, eq=False)
class PendingPairing:
    """A segment waiting for its pairing, computed elsewhere (the mesh worker)."""
    entry: object
    t_prev: float
    job: object       # done(), result() -> the pairing of the particles in their order at the request
    ids: np.ndarray   # that order (the members' step-0 indices then)
    world: np.ndarray  # the keyframe's particles, posed
    position: np.ndarray
    asked: float      # the simulation time it was asked for, s


class Controller:
    """The keyframe schedule of one body (`body`: its index; None: every particle of the run) and the steering
    toward it.

    `events` collects what happened (KeyframeStarted, KeyframeReached, Notice) until the simulation puts
    them into its next Frame."""

    def __init__(self, params, model, state, dt, limits, steerable, guard_speed, body=None):
        self.guard_speed = guard_speed  # the health check's speed bound, m/s: the control stays well below it
        self.model, self.state, self.dt = model, state, dt
        self.members = Members(state, body)
        self._use(params)
        self.steerable = steerable  # the effect whose reference the method `reference` moves, or None
        self.schedule = Schedule(self.members.count, model.spacing, dt, limits)
        self.pairing = None       # pairing(source, target, principal) -> job (done(), result()), or in the step
        self.pending = None       # PendingPairing while a pairing runs elsewhere
        self.walls = None         # (points, unit normals) of the scene's walls, or None
        self.events = []
        self.targets = np.zeros_like(state.x)  # per particle (kept in slot order); only the members' are used
        self.aims = self.targets if body is None else np.zeros((self.members.count, 3), state.x.dtype)  # theirs
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.rot = np.eye(3)
        self.pose = np.zeros((12, 3))   # scratch of _pose_error
        self.dv_physics = np.zeros((self.members.count, 3), state.x.dtype)  # scratch: dv before the control changed it
        self.agreement = np.zeros(3)            # running sums of _change_agreement
        self.push = np.zeros((2, 3))            # scratch of arrival.push_back
        self.current = None       # the Segment being steered
        self.finished = set()     # schedule entries whose segment is over
        self.late = None          # while the current keyframe cannot be reached on time: when it can, s
        self._reported = False
        self._ramp_power = None
        self._eased = None        # (s1, p1, ease) once the work left outgrew the dial's easing (_fit_easing)
        self.key_tree = None
        self.metrics = {}
        name = 'keyframes' if body is None else f'keyframes[body {body}]'
        for kept in (Kept(f'{name}.targets', self.targets, 0, rolled_back=False),
                     Kept(f'{name}.pose_warm_start', self.quat, None), Kept(f'{name}.agreement', self.agreement, None)):
            state.declare(kept)

    @property
    def body(self):
        return self.members.body

    def state_changed(self):
        """The particles were reordered (or the targets carried over): find the members and their aims again."""
        self.members.locate()
        self.members.rows(self.targets, self.aims)

    def add(self, kf, sampled=None, advance=None):
        try:
            check_method(kf.method or self.params.method, self.steerable is not None)
        except KeyframeError as exc:
            raise KeyframeError(f'keyframe {kf.id!r}: {exc}') from None
        info = self.schedule.add(kf, self.state.time, sampled, advance)
        if self.current is not None and self.current.entry.keyframe.id == kf.id:
            self.current = None   # replaced: start its segment again from now
        return info

    def remove(self, kf_id):
        self.schedule.remove(kf_id)
        if self.current is not None and self.current.entry.keyframe.id == kf_id:
            self._release('removed')

    def clear(self):
        self.schedule.clear()
        self._release('cleared')

    def restart(self, params):
        """New control parameters; the next step starts the segment again with them (a change of liveliness
        alone goes on with the segment, at the new setting from the next substep)."""
        changed = {k for k in params if params[k] != self.params[k]}
        self._use(params)
        if changed - {'liveliness'}:
            self.current = None
        elif changed:
            self._ramp_power = None  # the pose ramp is chosen again, for the new easing and the time left
            self._eased = None

    def _use(self, params):
        self.params = params
        on_time = params.arrival == 'on_time' and params.liveliness < 1.0
        self.arrival = Arrival(params, self.model.spacing) if on_time else None  # None: equation 4 alone
        self.bounds = Bounds.of(params, self.guard_speed)

    def _release(self, reason):
        if self.current is not None:
            self.events.append(KeyframeReleased(self.current.entry.keyframe.id, reason, self.body))
        self.current = None
        self.pending = None
        self.late = None
        if self.steerable is not None:
            self.steerable.steer_reference(None, 0.0, who=self.body)

    def _activate(self, entry, t_prev):
        """Pair the body with the entry's particles and start its segment. With
        a `pairing` service every pairing after the first step runs there (the
        first, before anything is published, stays in the step, so a run
        starts as offline), and the segment starts at the first step after the
        pairing is back."""
        state, members, mass = self.state, self.members, self.members.mass
        centre = (mass[:, None] * members.x).sum(axis=0) / mass.sum()
        world = self.schedule.world_particles(entry, centre)
        shift = self._inside_walls(entry.keyframe, world)
        world += shift
        position = self.schedule.position(entry, centre) + shift
        if self.pairing is not None and state.step > 0:
            job = self.pairing(members.x.copy(), world, self.params.principal_axes)
            self.pending = PendingPairing(entry, t_prev, job, members.ids().copy(), world, position, state.time)
            return
        self._start(entry, t_prev, world, position, correspond(members.x, world, principal=self.params.principal_axes))

    def _start(self, entry, t_prev, world, position, perm):
        state, dt, members = self.state, self.dt, self.members
        if members.slots is None:
            self.targets[:] = world[perm]
        else:
            self.targets[members.slots] = world[perm]
            self.aims[:] = world[perm]
        self.key_tree = cKDTree(world)
        kf = entry.keyframe
        t_key = kf.target_time(dt)
        self.current = Segment(entry, max(t_prev, state.time), t_key, kf.method or self.params.method, t_prev == 0.0)
        self.late = None
        self._reported = False  # its KeyframeReached event
        self._ramp_power = None  # its pose ramp s^k: k = 0 steers at full gain from the start (RAMP_POWER)
        self._eased = None
        origin = position + rotation_matrix(kf.orientation) @ np.asarray(entry.info['mesh_origin'])
        self.events.append(KeyframeStarted(kf.id, t_key, kf.mesh, kf.scale, tuple(float(c) for c in position),
                                           tuple(kf.orientation), self._in_step0_order(), entry.outline,
                                           entry.info, tuple(float(c) for c in origin), self.body))

    def _in_step0_order(self):
        """The members' targets in step-0 order (of the members, for one body)."""
        every = self.state.in_step0_order(self.targets)
        return every if self.body is None else every[self.model.body == self.body]

    def _inside_walls(self, kf, world):
        """The shift that lifts a keyframe posed partly behind the scene's walls to rest inside them, with a
        warning: steered there, those particles were pressed into the wall and piled up (6-12 times their
        neighbours at rest, which widened the neighbour tables for the rest of the run) rather than shaped.
        Half a spacing behind is a pose on the wall and stays; a shape too large for the walls stays too."""
        if self.walls is None:
            return np.zeros(3)
        depth = depth_behind(world, self.walls)
        behind = depth > 0.5 * self.model.spacing
        if not behind.any():
            return np.zeros(3)
        where = f'keyframe {kf.id!r}: {behind.mean():.0%} of its particles lie behind a wall, up to {depth.max():.3g} m'
        shift = shift_inside(world, self.walls)
        if shift is None:
            told = (f'{where}, and it does not fit between the walls: the body is pressed against them there rather '
                    'than shaped; scale the keyframe down')
        else:
            told = (f'{where}; moved by ({", ".join(f"{c:.3g}" for c in shift)}) m to rest inside the walls (its '
                    'position is its particles\' centroid: pose it there to silence this)')
        self.events.append(Notice('warning', told, kf.id, kf.target_time(self.dt)))
        return np.zeros(3) if shift is None else shift

    def _finish_pairing(self):
        """Start the pending segment if its pairing is back."""
        p = self.pending
        if not p.job.done():
            return
        self.pending = None
        try:
            perm = p.job.result()
        except Exception as exc:  # the worker failed or was stopped: pair here rather than lose the keyframe
            self.events.append(Notice('warning', f'pairing in the mesh worker failed ({exc}); paired in the step',
                                      p.entry.keyframe.id))
            by_slot = correspond(self.members.x, p.world, principal=self.params.principal_axes)
        else:  # perm pairs the particles in their order at the request; they may have been reordered since
            by_id = np.empty(self.model.count, dtype=perm.dtype)
            by_id[p.ids] = perm
            by_slot = by_id[self.members.ids()]
        self._start(p.entry, p.t_prev, p.world, p.position, by_slot)
        if p.entry.keyframe.target_step(self.dt) <= self.state.step:
            self._check_on_time('its pairing (in the mesh worker) came back after its target time')

    def before_velocity(self):
        """Pick the segment for the step about to be taken (the first keyframe not done) and check that it can
        be reached on time."""
        dt = self.dt
        self.members.gather_state()
        entries = self.schedule.ordered()
        self.finished.intersection_update(entries)  # forget the removed and replaced ones
        if self.pending is not None and not any(e is self.pending.entry for e in entries):
            self.pending = None  # removed or replaced while its pairing ran
        if self.pending is not None:
            self._finish_pairing()  # its segment starts once the pairing is back; the schedule waits for it
        else:
            seg = self.current
            if seg is not None and seg.entry.keyframe.target_step(dt) <= self.state.step and not self._steered_late():
                self._finish(seg.entry)
            todo = [e for e in entries if e not in self.finished]
            if todo:
                if self.current is None or self.current.entry is not todo[0]:
                    done = entries[:entries.index(todo[0])]
                    t_prev = done[-1].keyframe.target_time(dt) if done else 0.0
                    self._activate(todo[0], t_prev)
            elif self.current is not None and self.params.after_last == 'release':
                self._release('released after the last keyframe (control.after_last: release)')
        self._check_on_time()

    def _finish(self, entry):
        """Its segment is over: never steered to again, so its particles need not be kept."""
        self.finished.add(entry)
        entry.points = None

    def _steered_late(self):
        """Whether the current keyframe, late, is still being steered past its time (control.late continue)."""
        return self.late is not None and self.params.late == 'continue'

    def _check_on_time(self, cause=None):
        """Announce a keyframe the bounds cannot bring the body to by its time (or, with `cause`, one that
        started after it), once; while it is late, keep the estimate of when they can."""
        seg = self.current
        if seg is None or seg.method == 'none' or seg.entry in self.finished:
            return
        state, p, kf = self.state, self.params, seg.entry.keyframe
        distance = max_distance(self.members.x, self.aims)
        expected = state.time + self.bounds.travel_time(distance)
        self._fit_easing(seg, expected - state.time)
        if self.late is not None:
            self.late = expected
            return
        if expected <= seg.t_key + max(self.dt, LATE_MARGIN):
            if cause is not None:
                self.events.append(Notice('keyframe_late', cause, kf.id, seg.t_key))
            return
        self.late = expected
        lateness = expected - seg.t_key
        details = {'distance_left': distance, 'expected_lateness': lateness,
                   'rms_spacings': self._rms() / self.model.spacing}
        bound = (f'{distance:.3g} m left for the farthest particle at control.max_speed {self.bounds.speed:.3g} m/s '
                 f'and max_acceleration {self.bounds.acceleration:g} m/s^2')
        self.events.append(Notice('keyframe_late', f'{cause or "cannot be reached by its time"}: {bound}; '
                                  f'expected {lateness:.3g} s late', kf.id, seg.t_key, details))
        if p.late == 'release' or lateness > p.max_lateness:
            then = ('the schedule moves on at its time (control.late: release)' if p.late == 'release' else
                    f'steered for control.max_lateness = {p.max_lateness:g} s past its time, then left')
            self.events.append(Notice('keyframe_unreachable', f'not reachable within control.max_lateness: '
                                      f'{then}; raise control.max_speed or max_acceleration, or give it a later '
                                      'time', kf.id, seg.t_key, details))

    def busy(self):
        """Whether keyframes are scheduled here or a pairing is out."""
        return len(self.schedule) > 0 or self.pending is not None

    def ahead(self):
        """Ids of the scheduled keyframes whose segment is not over."""
        return {e.keyframe.id for e in self.schedule.ordered() if e not in self.finished}

    def _rms(self):
        return float(np.sqrt(np.mean(np.sum((self.members.x - self.aims) ** 2, axis=1))))

    def drop_current(self, reason):
        """Take the keyframe being steered, if any, off the schedule (a step failed its health check with it)."""
        seg = self.current
        if seg is None:
            return
        kf_id = seg.entry.keyframe.id
        self.events.append(Notice('warning', f'released: {reason}', kf_id, seg.t_key))
        if kf_id in self.schedule.ids():
            self.schedule.remove(kf_id)
        self._release(f'released: {reason}')

    def before_substep(self, substep):
        """Steer the reference to where equation 4 has it at the end of this substep."""
        if self.current is not None and self.current.method == 'reference':
            self.steerable.steer_reference(self.targets, self._eased_progress(self._progress(substep.h)),
                                           self.members.slots, self.body)

    def _eased_progress(self, s):
        """Equation 4's share at progress s: s^ease, and once _fit_easing lowered the easing at s1, from its value
        there on at the lower exponent over what is left (continuous: the reference never jumps)."""
        if self._eased is None:
            return s ** self._ease()
        s1, p1, ease = self._eased
        return p1 + (1.0 - p1) * (max(0.0, s - s1) / (1.0 - s1)) ** ease if s1 < 1.0 else 1.0

    def _fit_easing(self, seg, needs):
        """Ease the rest of a first segment less when the work left no longer fits the easing: `needs` s at the
        control's bounds (the farthest particle's way, rest to rest), against the time left. s^e leaves the
        shape 1 / (e + 1) of it (as the pose ramp's rule has it); the exponent drops to what fits, never under
        1 (equation 4's own), and never rises again in the segment."""
        ease = self._ease()
        remaining = seg.t_key - self.state.time
        if ease <= 1.0 or seg.method != 'reference' or needs <= 0.0 or self.arrival.ramp(remaining) > LATE_RAMP:
            return  # late in the arrival window the shape steering has the rest of the way
        fits = max(1.0, remaining / needs - 1.0)
        if fits < ease - 1e-9:
            s1 = self._progress(0.0)
            self._eased = (s1, self._eased_progress(s1), fits)
            if self._ramp_power == RAMP_POWER * ease:  # the pose ramp was the eased one: it eases as much less
                self._ramp_power = RAMP_POWER * fits

    def _ease(self):
        """The exponent of equation 4's progress (the pose ramp's is twice it): the dial's on the first segment,
        whose body the scene left free to fall and squash, or less once fitted to the work left (_fit_easing); 1
        after a keyframe, from which the body moves on."""
        if self._eased is not None:
            return self._eased[2]
        return self.arrival.dial.ease if self.arrival is not None and self.current.first else 1.0

    def _progress(self, h):
        """s = (t - t0) / (t_key - t0) at the end of the substep being taken (length h), in [0, 1]."""
        seg = self.current
        t_end = self.state.time + h
        return 1.0 if seg.t_key <= seg.t0 else min(1.0, max(0.0, (t_end - seg.t0) / (seg.t_key - seg.t0)))

    def adjust_velocity(self, substep, full_dv):
        if self.current is None or self.current.method == 'none':
            return
        members, method, p = self.members, self.current.method, self.params
        members.gather_state()
        dv = members.dv(full_dv)
        self.dv_physics[:] = dv
        if method in ('direct', 'blend'):
            _steer_direct(members.x, members.v, dv, self.aims, min(p.speed, self.bounds.speed), substep.h,
                          0.0 if method == 'direct' else p.beta)
        elif p.steer_pose or self.arrival is not None:
            self._steer_pose(substep, dv)
        # equation 2 replaces the velocity outright: direct and blend are bounded in speed only (k above)
        self.bounds.limit(members.v, self.dv_physics, dv, substep.h, method == 'reference')
        _change_agreement(members.mass, self.dv_physics, dv, self.agreement)
        members.put_dv(dv, full_dv)

    def _steer_pose(self, substep, dv):
        """Method reference: the rigid motion toward the keyframe's pose and, arriving on time, the shape."""
        members, p, h, bounds = self.members, self.params, substep.h, self.bounds
        _pose_error(members.x, members.v, dv, members.mass, self.aims, self.quat, self.rot, self.pose)
        c, ct, u, ang, inertia = self.pose[0], self.pose[1], self.pose[2], self.pose[3], self.pose[7:10]
        radius = self.pose[11, 0]
        held = inertia + 1e-12 * np.trace(inertia) * np.eye(3)  # regularised: a body in a line still solves
        omega = np.linalg.solve(held, ang)
        remaining = self.current.t_key - self.state.time
        if remaining <= 0.0 and self._steered_late():
            remaining = self.late - self.state.time  # past its time, late: aim at the soonest the bounds allow
        du, dw = np.zeros(3), np.zeros(3)
        lead, aim, ease, coast, ramp = 1.0, max(remaining, POSE_HORIZON), 1.0, 0.0, 0.0
        if self.arrival is not None:
            dial = self.arrival.dial
            soonest = max(POSE_HORIZON, ARRIVE_AT_REST * h)  # never past the keyframe within one substep
            ramp = self.arrival.ramp(self.current.t_key - self.state.time)
            if ramp > 0.0:  # before the window: nothing to steer
                reach = shape_reach(members.x, self.aims, c, ct, self.rot)
                gains = self.arrival.shape_gains(h, remaining, self.arrival.shape_aim(remaining, soonest), ramp,
                                                 reach / bounds.speed)
                steer_shape(members.x, members.v, dv, self.aims, c, ct, self.rot, u, omega, *gains)
                if gains[3] > 0.0:  # gated gains push and turn the body a little: take that off again
                    du, dw = push_back(members.mass, members.x, c, held, self.dv_physics, dv, self.push)
            du -= ramp * dial.strength * self.pose[10]  # gravity's pull on the centre of mass
            # the pose velocity follows its aim with the lag pose_time: aim to arrive at rest earlier
            lead = dial.pose_lead
            aim = max(remaining - (lead - 1.0) * POSE_LEAD * p.pose_time, soonest)
            ease = self._ease()
            coast = dial.lively if ramp == 0.0 else 0.0  # before the window, lively: a fall is not braked
        if p.steer_pose:
            if self._ramp_power is None:  # decided once, at the segment's first substep
                distance = float(np.linalg.norm(ct - c)) + float(np.linalg.norm(_axis_angle(self.rot))) * radius
                needs = bounds.travel_time(distance)
                fits = [k for k in (RAMP_POWER * ease, RAMP_POWER) if needs <= (1.0 / (k + 1.0)) * remaining]
                self._ramp_power = fits[0] if fits else 0.0
            gain = self._pose_gain(h, remaining, ramp)
            error = lead * (ct - c) / aim - u
            if coast > 0.0:
                error = _coast(error, u, ct - c, coast)
            steer_u, steer_w = bounds.rigid_change(u, omega, gain * error,
                                                   gain * (lead * _axis_angle(self.rot) / aim - omega), radius, h)
            du += steer_u
            dw += steer_w
        _add_rigid_velocity(members.x, c, du, dw, dv)

    def _pose_gain(self, h, remaining, window_ramp):
        """The share of the pose's velocity error corrected in a substep of length h: pose_time's, ramped in as
        s^k over the segment, and within the arrival window (its ramp `window_ramp` > 0) at least a lag of
        `remaining` / POSE_FIT's, as much as the dial's on-time steering acts."""
        gain = share_of_time(h, self.params.pose_time) * self._progress(h) ** self._ramp_power
        if window_ramp == 0.0 or remaining <= 0.0:
            return gain
        return max(gain, share_of_time(h, remaining / POSE_FIT) * self.arrival.dial.strength)

    def after_step(self):
        """Measure the error to the keyframe in force; a KeyframeReached event at the keyframe's step.

        RMS (to the paired particles) is measured every step; the Chamfer
        distance (pairing-free, k-d trees both ways, about a third of a step's
        cost) every `chamfer_every` steps and at every keyframe step."""
        if self.key_tree is None:
            return
        state = self.state
        self.members.gather_state()
        x = self.members.x
        spacing = self.model.spacing
        rms = self._rms()
        seg = self.current
        # at the keyframe's step, or at the first one after it for a segment that began after its time
        at_key = seg is not None and not self._reported and state.step >= seg.entry.keyframe.target_step(self.dt)
        metrics = {'keyframe': seg.entry.keyframe.id if seg is not None else None, 'rms': rms,
                   'rms_spacings': rms / spacing}
        if self.body is not None:
            metrics['body'] = self.body
        if at_key or state.step % self.params.chamfer_every == 0:
            distance = chamfer(x, self.key_tree.data, self.key_tree)
            metrics.update(chamfer=distance, chamfer_spacings=distance / spacing)
        metrics['character_kept'] = self.character_kept()
        self.metrics = metrics
        if at_key:
            self._reported = True
            self.events.append(KeyframeReached(metrics['keyframe'], state.step, state.time, rms, rms / spacing,
                                               metrics['chamfer'], metrics['chamfer_spacings'], self.body))
        if self._steered_late() and state.step >= seg.entry.keyframe.target_step(self.dt):
            self._late_outcome(seg, rms / spacing)

    def _late_outcome(self, seg, rms_spacings):
        """A late keyframe past its time: reached (within reach_tolerance), or given up after max_lateness."""
        p, now = self.params, self.state.time
        lateness = now - seg.t_key
        details = {'lateness': lateness, 'rms_spacings': rms_spacings}
        if rms_spacings <= p.reach_tolerance:
            self.events.append(Notice('keyframe_reached_late', f'reached {lateness:.3g} s after its time (RMS '
                                      f'{rms_spacings:.2f} spacings)', seg.entry.keyframe.id, seg.t_key, details))
        elif lateness >= p.max_lateness - 1e-9:
            self.events.append(Notice('keyframe_unreachable', f'not reached {lateness:.3g} s after its time (RMS '
                                      f'{rms_spacings:.2f} spacings, control.reach_tolerance '
                                      f'{p.reach_tolerance:g}); the schedule moves on', seg.entry.keyframe.id,
                                      seg.t_key, details))
        else:
            return
        self.late = None
        self._finish(seg.entry)

    def character_kept(self):
        """How far the velocity changes that happened agree with the ones the
        viscoelastic model (equation 1) asked for, over every steered step and
        particle: their correlation, 1 when the physics alone moved the body,
        near 0 (or a little under, where it works against the physics) when the
        control overrode it."""
        dot, done, asked = self.agreement
        return float(dot / np.sqrt(done * asked)) if done > 0 and asked > 0 else 1.0
