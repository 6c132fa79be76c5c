"""What the keyframe control may ask of the body: a speed and an acceleration a slime can have.

A keyframe far away, high up or turned over with little time left would otherwise make the control command
speeds no material has, and the health check stop the run. The control plans within the bounds (the pose's
change of velocity is scaled into them, the shape's aim slowed to `speed`, the hold's spring softened so that
it never swings faster), and
`limit` enforces them per particle after every other part has had its say: the control never changes a
particle's velocity by more than `acceleration` h in a substep (equation 2, which replaces the velocity
outright, is bounded in speed only), nor makes it faster than `speed` (or than the physics alone would have
it). A keyframe that needs more is reached late, and `travel_time` says how late."""
import math
from dataclasses import dataclass

from numba import njit, prange

GUARD_SHARE = 0.5  # the control's speed stays below this share of the health check's bound, whatever is asked


@njit(cache=True, parallel=True)
def _bound_change(v, dv_physics, dv, speed, change):
    """Limit the control's part of dv (dv - dv_physics) to `change` in norm, and v + dv to `speed` (or to
    |v + dv_physics| where the physics alone is faster); a particle within both is left bit for bit. Returns
    how many particles were limited."""
    limited = 0
    change2 = change * change
    for i in prange(v.shape[0]):
        p0 = v[i, 0] + dv_physics[i, 0]
        p1 = v[i, 1] + dv_physics[i, 1]
        p2 = v[i, 2] + dv_physics[i, 2]
        c0 = dv[i, 0] - dv_physics[i, 0]
        c1 = dv[i, 1] - dv_physics[i, 1]
        c2 = dv[i, 2] - dv_physics[i, 2]
        hit = False
        n2 = c0 * c0 + c1 * c1 + c2 * c2
        if n2 > change2:
            s = change / math.sqrt(n2)
            c0 *= s
            c1 *= s
            c2 *= s
            hit = True
        w0, w1, w2 = p0 + c0, p1 + c1, p2 + c2
        w2n = w0 * w0 + w1 * w1 + w2 * w2
        top = max(speed, math.sqrt(p0 * p0 + p1 * p1 + p2 * p2))
        if w2n > top * top:
            s = top / math.sqrt(w2n)
            w0 *= s
            w1 *= s
            w2 *= s
            hit = True
        if hit:
            dv[i, 0] = w0 - v[i, 0]
            dv[i, 1] = w1 - v[i, 1]
            dv[i, 2] = w2 - v[i, 2]
            limited += 1
    return limited


@njit(cache=True)
def max_distance(x, targets):
    """The largest |targets_i - x_i|: how far the particle with the longest way to go has to travel."""
    top = 0.0
    for i in range(x.shape[0]):
        d = 0.0
        for a in range(3):
            e = targets[i, a] - x[i, a]
            d += e * e
        top = max(top, d)
    return math.sqrt(top)


@njit(cache=True)
def shape_reach(x, targets, centre, target_centre, rot):
    """The largest |g_i - (x_i - centre)|, g_i = rot^T (t_i - target_centre): how far the shape steering has to
    move a particle relative to the body's best rigid fit."""
    top = 0.0
    for i in range(x.shape[0]):
        d = 0.0
        for a in range(3):
            goal = (rot[0, a] * (targets[i, 0] - target_centre[0]) + rot[1, a] * (targets[i, 1] - target_centre[1])
                    + rot[2, a] * (targets[i, 2] - target_centre[2]))
            e = goal - (x[i, a] - centre[a])
            d += e * e
        top = max(top, d)
    return math.sqrt(top)


@dataclass(frozen=True)
class Bounds:
    """The control's speed (m/s) and acceleration (m/s^2) limits in force."""
    speed: float
    acceleration: float

    @classmethod
    def of(cls, params, guard_speed):
        """From the control parameters, the speed kept below GUARD_SHARE of the health check's bound."""
        return cls(min(params.max_speed, GUARD_SHARE * guard_speed), params.max_acceleration)

    def travel_time(self, distance):
        """The shortest time to move `distance` from rest to rest within the bounds (accelerate, cruise at
        `speed` if there is room, decelerate): when a particle that far away, at rest, can arrive under the
        control alone (moving already, or helped by gravity, it may arrive sooner)."""
        a, v = self.acceleration, self.speed
        if distance * a >= v * v:
            return distance / v + v / a
        return 2.0 * math.sqrt(distance / a)

    def limit(self, v, dv_physics, dv, h, accelerate=True):
        """Enforce the bounds on the control's change of dv in a substep of length h (`accelerate` False: the
        speed alone); particles limited."""
        return _bound_change(v, dv_physics, dv, self.speed, self.acceleration * h if accelerate else math.inf)

    def rigid_change(self, u, w, du, dw, radius, h):
        """The change (du, dw) of a rigid motion (u, w: velocity and angular velocity) within the bounds in a
        substep of length h: scaled down so that its fastest point, |du| + |dw| radius, stays within
        acceleration h, then so that the motion it leads to stays within `speed` there (or within the motion's
        own speed, if that is faster). Returned as given when within both."""
        step, top = _rim(du, dw, radius), self.acceleration * h
        if step > top:
            du, dw = du * (top / step), dw * (top / step)
        fast, limit = _rim(u + du, w + dw, radius), max(self.speed, _rim(u, w, radius))
        if fast > limit:
            du, dw = (u + du) * (limit / fast) - u, (w + dw) * (limit / fast) - w
        return du, dw


def _rim(u, w, radius):
    """The speed of a rigid motion's fastest point at `radius` from its centre, at the most."""
    return math.sqrt(u @ u) + math.sqrt(w @ w) * radius
