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
  evenly, arrives at rest at t_key. Both terms sum to zero, mass-weighted,
  in linear and angular momentum: it deforms the body without pushing or
  turning it.
- the pose: the same arrive-at-rest aim (twice the constant-speed velocity),
  aimed POSE_LEAD pose_times before t_key, since the pose velocity follows
  its aim with that time constant (measured at 10k particles, RMS at t_key
  with a lead of 0 / 1 / 2 pose_times: star 0.12 / 0.14 / 0.05, a 90-degree
  turn 0.91 / 0.50 / 0.36, two body sizes sideways 0.17 / 0.20 / 0.19), and
  gravity's pull on the centre of mass taken off within the window, so that
  the centroid does not sag below the keyframe's.

After the last keyframe (`after_last: hold`) the shape is held by a spring
toward the best-fit keyframe of period `hold_period` and damping ratio
`hold_damping` (the body may jiggle in it), with gravity taken off the centre
of mass and the pose steered as at t_key. `arrival: paper` is equation 4 and
the pose steering alone, the paper's method."""
import math

from numba import njit, prange

from ..rates import share_of_time

ARRIVE_AT_REST = 2.0  # the aim: 2 e / remaining decelerates evenly to rest at t_key (1: constant speed)
POSE_LEAD = 2.0  # pose_times: the pose's velocity follows its aim with a lag, so it aims this much earlier


@njit(cache=True, parallel=True)
def steer_shape(x, v, dv, targets, centre, target_centre, rot, u, omega, k_pos, k_vel):
    """dv_i += k_pos (g_i - x_i) - k_vel (v_i + dv_i - r_i): g_i = centre + rot^T (t_i - target_centre), the
    keyframe particle on the body's best rigid fit (rot turns the body onto the targets), r_i = u + omega x
    (x_i - centre), the body's rigid velocity there."""
    for i in prange(x.shape[0]):
        p0 = targets[i, 0] - target_centre[0]
        p1 = targets[i, 1] - target_centre[1]
        p2 = targets[i, 2] - target_centre[2]
        r0 = x[i, 0] - centre[0]
        r1 = x[i, 1] - centre[1]
        r2 = x[i, 2] - centre[2]
        rigid0 = u[0] + omega[1] * r2 - omega[2] * r1
        rigid1 = u[1] + omega[2] * r0 - omega[0] * r2
        rigid2 = u[2] + omega[0] * r1 - omega[1] * r0
        for a, rigid, r in ((0, rigid0, r0), (1, rigid1, r1), (2, rigid2, r2)):
            goal = rot[0, a] * p0 + rot[1, a] * p1 + rot[2, a] * p2
            dv[i, a] += k_pos * (goal - r) - k_vel * (v[i, a] + dv[i, a] - rigid)


class Arrival:
    """The gains of the on-time steering for one substep."""

    def __init__(self, params):
        self.window = params.arrival_window
        self.shape_time = params.shape_time
        self.omega = 2.0 * math.pi / params.hold_period
        self.damping = params.hold_damping

    def ramp(self, remaining):
        """0 before the window, rising as the square of the time spent in it, 1 at t_key and after."""
        if remaining <= 0.0:
            return 1.0
        return max(0.0, 1.0 - remaining / self.window) ** 2 if self.window > 0.0 else 0.0

    def shape_gains(self, h, remaining, aim, ramp, reach_time):
        """(k_pos, k_vel) of steer_shape: toward arriving at rest in `aim` s (remaining > 0, `ramp` =
        ramp(remaining)), else the hold's spring. `reach_time`: the farthest particle's distance from its goal
        over the control's speed bound; the arrival is never aimed sooner than that allows, and the spring
        never swings faster."""
        if remaining > 0.0:
            pull = share_of_time(h, self.shape_time) * ramp
            return pull * ARRIVE_AT_REST / max(aim, ARRIVE_AT_REST * reach_time), pull
        omega = min(self.omega, 1.0 / h)  # a spring stiffer than the substep can follow would diverge
        if omega * reach_time > 1.0:  # released from reach, it would pass its goal faster than the bound
            omega = 1.0 / reach_time
        return h * omega ** 2, share_of_time(h, 1.0 / (2.0 * self.damping * self.omega))
