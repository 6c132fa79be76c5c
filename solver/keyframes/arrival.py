"""Arrival on time (control.arrival: on_time): the body, not only its reference, takes the keyframe at t_key.

Equation 4 moves the shape-matching reference, and shape matching is local
(clusters of a few spacings): the body trails its reference by the material's
response, and the global modes of a local model (a whole arm bending, a body
squashed by its impact) are soft, slow and barely damped, so the body passes
through the keyframe shape with the impact's motion still in it and then
wobbles around it. On top of equation 4, within the last `arrival_window`
before each keyframe (ramped in as the square of the time elapsed in it),
this steers:

- the shape: each particle's velocity relative to the body's rigid motion is
  pulled (1 - exp(-h / shape_time) of the way per substep) toward
  2 (g_i - x_i) / remaining, where g_i is the keyframe particle turned and
  moved onto the body (the best rigid fit): the speed that, decelerating
  evenly, arrives at rest at t_key, never aimed sooner than the farthest
  particle can get there at the control's speed bound, of which it is asked
  twice at most: the bound holds it there until it can slow evenly, so a
  keyframe near the bounds is on time. Both terms sum to zero, mass-weighted,
  in linear and angular momentum: it deforms the body without pushing or
  turning it.
- the pose: the same arrive-at-rest aim (twice the constant-speed velocity),
  aimed POSE_LEAD pose_times before t_key, since the pose velocity follows
  its aim with that time constant (measured at 10k particles, RMS at t_key
  with a lead of 0 / 1 / 2 pose_times: star 0.12 / 0.14 / 0.05, a 90-degree
  turn 0.91 / 0.50 / 0.36, two body sizes sideways 0.17 / 0.20 / 0.19), its
  lag never over a quarter of the time left within the window
  (control.POSE_FIT: the impact's rebound, for a keyframe due soon after it,
  dies out by t_key), and gravity's pull on the centre of mass taken off
  within the window, so that the centroid does not sag below the keyframe's.

After the last keyframe (`after_last: hold`) the shape is held by a spring
toward the best-fit keyframe of period `hold_period` and damping ratio
`hold_damping` (the body may jiggle in it), with gravity taken off the centre
of mass and the pose steered as at t_key. `arrival: paper` is equation 4 and
the pose steering alone, the paper's method.

`liveliness` (Dial) moves all of it at once. Up to 0.5 it keeps more of the
slime's own motion: on the first keyframe's segment equation 4's progress
and the pose's ramp are eased (s^e and s^2e, e rising to LIVELY_EASE), so
the body falls and squashes as it would and is shaped late, unless the work
left (the farthest particle's way at the control's bounds) outgrows the
easing: then the rest of that segment is eased only as much as fits
(control.Controller._fit_easing; a tall column due soon after the impact); before the
window the pose steering does not brake a body already moving toward its
keyframe faster than asked; a particle within LIVELY_NEAR of its goal is
aimed to arrive at constant speed (the wobble it is in goes on through the
keyframe), one farther still at rest (a large correction arriving at speed
would fling it past); the window is shorter and the hold's damping lower
(LIVELY_WINDOW, LIVELY_DAMPING). From 0.5 to 1 every on-time gain and the
easing fade out: at 1 it is equation 4 alone."""
import math

import numpy as np
from numba import njit, prange

from ..rates import share_of_time

ARRIVE_AT_REST = 2.0  # the aim: 2 e / remaining decelerates evenly to rest at t_key (1: constant speed)
POSE_LEAD = 2.0  # pose_times: the pose's velocity follows its aim with a lag, so it aims this much earlier


@njit(cache=True, parallel=True)
def steer_shape(x, v, dv, targets, centre, target_centre, rot, u, omega, k_pos, k_vel, k_near, near):
    """dv_i += k_i (g_i - x_i) - k_vel (v_i + dv_i - r_i): g_i = centre + rot^T (t_i - target_centre), the
    keyframe particle on the body's best rigid fit (rot turns the body onto the targets), r_i = u + omega x
    (x_i - centre), the body's rigid velocity there; k_i = k_pos, or with `near` > 0, k_near + (k_pos - k_near)
    min(1, |g_i - x_i| / near): a particle within `near` of its goal is aimed with k_near instead."""
    for i in prange(x.shape[0]):
        p0 = targets[i, 0] - target_centre[0]
        p1 = targets[i, 1] - target_centre[1]
        p2 = targets[i, 2] - target_centre[2]
        r0 = x[i, 0] - centre[0]
        r1 = x[i, 1] - centre[1]
        r2 = x[i, 2] - centre[2]
        e0 = rot[0, 0] * p0 + rot[1, 0] * p1 + rot[2, 0] * p2 - r0
        e1 = rot[0, 1] * p0 + rot[1, 1] * p1 + rot[2, 1] * p2 - r1
        e2 = rot[0, 2] * p0 + rot[1, 2] * p1 + rot[2, 2] * p2 - r2
        k = k_pos
        if near > 0.0:
            k = k_near + (k_pos - k_near) * min(1.0, np.sqrt(e0 * e0 + e1 * e1 + e2 * e2) / near)
        rigid0 = u[0] + omega[1] * r2 - omega[2] * r1
        rigid1 = u[1] + omega[2] * r0 - omega[0] * r2
        rigid2 = u[2] + omega[0] * r1 - omega[1] * r0
        for a, rigid, e in ((0, rigid0, e0), (1, rigid1, e1), (2, rigid2, e2)):
            dv[i, a] += k * e - k_vel * (v[i, a] + dv[i, a] - rigid)


@njit(cache=True)
def net_change(mass, x, centre, before, after, out):
    """out[0] = sum m (after - before), out[1] = sum m r x (after - before), r = x - centre: the push and turn a
    change of velocity gives the body (steer_shape's gated gains no longer sum to zero)."""
    out[:, :] = 0.0
    for i in range(x.shape[0]):
        d0 = after[i, 0] - before[i, 0]
        d1 = after[i, 1] - before[i, 1]
        d2 = after[i, 2] - before[i, 2]
        r0 = x[i, 0] - centre[0]
        r1 = x[i, 1] - centre[1]
        r2 = x[i, 2] - centre[2]
        m = mass[i]
        out[0, 0] += m * d0
        out[0, 1] += m * d1
        out[0, 2] += m * d2
        out[1, 0] += m * (r1 * d2 - r2 * d1)
        out[1, 1] += m * (r2 * d0 - r0 * d2)
        out[1, 2] += m * (r0 * d1 - r1 * d0)


def push_back(mass, x, centre, inertia, before, after, push):
    """(du, dw): the rigid velocity that takes back the push and turn of the change before -> after (net_change
    into the scratch `push`), about `centre` with the body's `inertia` there (regularised, as it is solved)."""
    net_change(mass, x, centre, before, after, push)
    return -push[0] / mass.sum(), -np.linalg.solve(inertia, push[1])


LIVELY_EASE = 2.0      # the easing's exponent at liveliness 0.5 (1: equation 4's linear progress)
LIVELY_WINDOW = 0.875  # the window's share at liveliness 0.5
LIVELY_DAMPING = 0.5   # the hold's damping ratio's share at liveliness 0.5
LIVELY_ARRIVE = 1.0    # the arrival's aim at liveliness 0.5: 2 e / remaining arrives at rest, 1 at constant speed
LIVELY_NEAR = 10.0     # spacings: within this of its goal a particle arrives as LIVELY_ARRIVE asks, farther at rest


class Dial:
    """What control.liveliness (0 to 1) sets: `lively`, how far toward the lively arrival (0 at 0, 1 from 0.5 on);
    `strength`, how much of the on-time steering acts (1 up to 0.5, 0 at 1: equation 4 alone)."""

    def __init__(self, liveliness):
        self.liveliness = liveliness
        self.lively = min(1.0, 2.0 * liveliness)
        self.strength = min(1.0, 2.0 * (1.0 - liveliness))
        # equation 4's progress is s ** ease, the pose's ramp s ** (2 ease) (s^2 at ease 1)
        self.ease = 1.0 + (LIVELY_EASE - 1.0) * self.lively * self.strength
        self.arrive = ARRIVE_AT_REST - (ARRIVE_AT_REST - LIVELY_ARRIVE) * self.lively
        self.pose_lead = 1.0 + self.strength       # the pose arrives at rest (2) until the steering fades


class Arrival:
    """The gains of the on-time steering for one substep, at the dial's setting."""

    def __init__(self, params, spacing):
        self.dial = dial = Dial(params.liveliness)
        self.near = LIVELY_NEAR * spacing * dial.lively
        self.window = params.arrival_window * (1.0 - (1.0 - LIVELY_WINDOW) * dial.lively)
        self.shape_time = params.shape_time
        self.omega = 2.0 * math.pi / params.hold_period
        self.damping = params.hold_damping * (1.0 - (1.0 - LIVELY_DAMPING) * dial.lively)

    def ramp(self, remaining):
        """0 before the window, rising as the square of the time spent in it, 1 at t_key and after."""
        if remaining <= 0.0:
            return 1.0
        return max(0.0, 1.0 - remaining / self.window) ** 2 if self.window > 0.0 else 0.0

    def shape_aim(self, remaining, soonest):
        """The time the shape is aimed to arrive in: never under `soonest` (the pose's floor) when arriving at
        rest, down to the substep shape_gains floors it at when lively."""
        return max(remaining, soonest * (1.0 - self.dial.lively))

    def shape_gains(self, h, remaining, aim, ramp, reach_time):
        """(k_pos, k_vel, k_near, near) of steer_shape: toward arriving in `aim` s (remaining > 0, `ramp` =
        ramp(remaining)), at rest, and within `near` of the goal as dial.arrive asks (at constant speed at 1),
        else the hold's spring. `reach_time`: the farthest particle's distance from its goal over the control's
        speed bound; the arrival is never aimed sooner than that allows (at rest: the farthest particles asked for
        up to twice the bound, which then holds them to it until they are near enough to slow down evenly, as a
        keyframe near the bounds needs), and the spring never swings faster."""
        strength = self.dial.strength
        if remaining > 0.0:
            pull = share_of_time(h, self.shape_time) * ramp * strength
            soonest = max(h, reach_time)  # aimed in `aim` at a speed of a e / aim: never past the goal in a substep
            k_pos = pull * ARRIVE_AT_REST / max(aim, ARRIVE_AT_REST * h, reach_time)
            arrive = self.dial.arrive
            return k_pos, pull, pull * arrive / max(aim, arrive * soonest), self.near
        omega = min(self.omega, 1.0 / h)  # a spring stiffer than the substep can follow would diverge
        if omega * reach_time > 1.0:  # released from reach, it would pass its goal faster than the bound
            omega = 1.0 / reach_time
        k_pos = h * omega ** 2 * strength
        return k_pos, share_of_time(h, 1.0 / (2.0 * self.damping * self.omega)) * strength, k_pos, 0.0
