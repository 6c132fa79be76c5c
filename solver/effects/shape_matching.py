"""Shape matching: the elastic velocity v_i of equation 1 (Mueller et al. 2005).

Every particle j owns a cluster: its neighbours within the cluster radius in
the reference shape. For each cluster the best rigid fit (rotation R_j by the
robust quaternion extraction, translation by the centres of mass) of the
reference to the current shape gives a goal for each member; a particle's goal
is the mean of the goals of the clusters it belongs to. Each velocity is
pulled toward the rigid motion of its clusters plus the goal velocity that
closes 1 - exp(-h / response_time) of the way in a substep h, as a
relaxation at the rate w / damping_time (w = 1 - alpha, the weight of
equation 1, inside the exponent): a substep h applies
1 - exp(-w h / damping_time) of the pull, so the settled deformation
velocity and its decay are exact at any step, a long step cannot overshoot,
and every parameter is a time: a scene is the same material at any step.

Members are weighted m_i / n_i (n_i: the number of clusters holding i), which
makes the sum of m_i (goal_i - x_i) vanish exactly: shape matching conserves
linear momentum, and with exact polar rotations angular momentum too.

Damping pulls each velocity toward the rigid motion (mean velocity plus
angular velocity I^-1 L) of the clusters holding it, which conserves linear
and angular momentum in the same way. It is what keeps a lagged reference
stable: with the deformation velocity carried over undamped, a restoring pull
toward a shape lag_time old is a delayed spring, and its oscillation grows.
With a short damping_time (1 ms by default) the deformation relaxes toward
the lagged shape, a convex mean of the two, so it cannot grow.

The reference shape is the shape lag_time before (History: past positions,
interpolated between stored steps), with its clusters rebuilt from it every
refresh_time: this lag is the viscoelastic memory of the paper. Where
neighbours drift beyond the cluster radius the clusters lose them (tearing);
where they stay within it for the lag they join (merging). A reference link
whose current length exceeds `tear_stretch` cluster radii is dropped at
once, so an old shape cannot pull back pieces that have flown apart since
(which, unchecked, snaps them back at speeds that grow with the distance).
`reference: rest` keeps the initial shape instead, a purely elastic body.
"""
import math

import numpy as np
from numba import njit, prange

from ..blend import ELASTIC
from ..neighbors import NeighborGrid
from ..rates import share_of_time, steps, time_of_share
from ..rotation import extract_rotation, extrapolate, sym_cofactors
from ..row_sums import ROW_SUMS
from ..schema import Field, Section
from ..state import Kept
from .base import EffectBase
from ..parts import Part
from ..phases import PhaseTables

PARAMS = Section('shape matching, the elastic velocity v', {
    'response_time': Field('float', 'time constant of the return toward the goal positions, s: with the damping '
                           'settled, a substep h closes 1 - exp(-h / response_time) of the way (0: all of it)',
                           0.0189824, low=0.0, high=10.0, tested=(0.002, 0.2)),
    'cluster_radius': Field('float', 'a cluster is the reference-shape neighbours within this radius, '
                            'in spacings (off the lattice shells 1, 1.41, 1.73, 2, 2.24, so that rounding '
                            'cannot decide membership)', 1.8, low=1.0, open_low=True, high=4.0,
                            tested=(1.5, 2.5)),
    'damping_time': Field('float', 'time constant of the pull of each velocity toward the rigid motion of its '
                          'clusters plus the goal velocity, s, at the weight w = 1 - alpha: a substep h applies '
                          '1 - exp(-w h / damping_time) of it (0: all of it, every substep)', 0.000994,
                          low=0.0, high=10.0, tested=(0.0, 0.01)),
    'lag_time': Field('float', 'the reference shape is the shape this long before, s (interpolated between '
                      'stored steps)', 0.1, low=0.0, open_low=True, high=20.0, tested=(0.002, 0.4)),
    'tear_stretch': Field('float', 'a cluster link tears when its current length exceeds this many cluster '
                          'radii (with the lagged reference)', 1.5, low=1.0, open_low=True, high=10.0,
                          tested=(1.2, 3.0)),
    'refresh_time': Field('float', 'rebuild the clusters from the lagged reference each time this much has '
                          'passed, s (torn links are dropped every step); 0: every step, exact; more is cheaper',
                          0.0, low=0.0, high=10.0, tested=(0.0, 0.02)),
    'reference': Field('choice', 'lagged: the viscoelastic memory; rest: the initial shape forever '
                       '(a purely elastic body)', 'lagged', choices=('lagged', 'rest')),
    'rotation_iterations': Field('int', 'most iterations of the rotation extraction per cluster and '
                                 'step (warm-started by extrapolating the two steps before)', 3, low=1,
                                 high=100, tested=(1, 20)),
})


def _damping_time(block, dt, weight):
    """Old damping d (a share per step, times the weight w): the time that applies w d in a step of dt."""
    return weight * time_of_share(weight * block.get('damping', 1.0), dt)


# the per-step keys of earlier scenes: new key, unit, and the value that keeps the material at dt
RETIRED = {
    'stiffness': ('response_time', 's',
                  lambda block, dt, weight: time_of_share(block['stiffness'] / block.get('damping', 1.0), dt)),
    'damping': ('damping_time', 's', _damping_time),
    'lag': ('lag_time', 's', lambda block, dt, weight: block['lag'] * dt),
    'cluster_refresh': ('refresh_time', 's', lambda block, dt, weight: block['cluster_refresh'] * dt),
}
HISTORY_SAMPLES = 64  # most shapes kept for the lag: a longer lag is stored every k-th step and interpolated


@njit(cache=True, parallel=True)
def _drop_torn_members(x, table, counts, tear_radius):
    """Keep in each cluster only the members still within tear_radius of its owner now.

    A reference neighbour that has since moved away is a torn link: without this
    a shape lag steps old would pull it back however far it went."""
    r2 = tear_radius * tear_radius
    for j in prange(x.shape[0]):
        kept = 0
        for kk in range(counts[j]):
            i = table[j, kk]
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 < r2:
                table[j, kept] = i
                kept += 1
        counts[j] = kept


@njit(cache=True, parallel=True)
def _keep_own_material(material, joined, merges, table, counts):
    """Several materials: keep in each cluster only the members of its owner's material (or of one it merges
    with: merges[a, b]), and no cluster for a particle whose material leaves shape matching out (count 0: the
    kernels below pass it by)."""
    for j in prange(counts.shape[0]):
        mj = material[j]
        if not joined[mj]:
            counts[j] = 0
            continue
        kept = 0
        for kk in range(counts[j]):
            i = table[j, kk]
            if merges[mj, material[i]]:
                table[j, kept] = i
                kept += 1
        counts[j] = kept


@njit(cache=True, parallel=True)
def _eval_member_weights(counts, mass, weights):
    for i in prange(counts.shape[0]):
        weights[i] = mass[i] / counts[i] if counts[i] > 0 else 0.0


@njit(cache=True, inline='always')
def _cofactors(ixx, iyy, izz, ixy, ixz, iyz):
    """The cofactors 00, 01, 02, 11, 12, 22 and the determinant of a symmetric inertia tensor, regularised so
    that a single-particle or collinear cluster (singular I) has a finite inverse (cofactor / det)."""
    reg = 1e-9 * (ixx + iyy + izz) + 1e-30
    return sym_cofactors(ixx + reg, iyy + reg, izz + reg, ixy, ixz, iyz)


@njit(cache=True, parallel=True, fastmath=ROW_SUMS)
def _solve_clusters(x, v, ref, table, counts, weights, moment, quats, last_quats, rot, c_ref, c_cur, vel,
                    spin, inv_inertia, iterations):
    """Per cluster j: weighted centres of its reference and current members, the
    moment matrix A = sum w (x - c)(x_ref - c_ref)^T and its rotation (warm-started
    by extrapolating the last two), the cluster's rigid motion (mean velocity,
    angular velocity I^-1 L) and I^-1 itself (six entries 00, 01, 02, 11, 12, 22,
    regularised by _cofactors), which the sweeps hold over a substep.

    One pass over the members: the sums are taken about the owner particle
    (small offsets, so subtracting the centre's share afterwards loses nothing
    that float32 positions hold) and centred at the end, where a second pass
    about the centres would read every member again."""
    for j in prange(x.shape[0]):
        if counts[j] == 0:  # a particle out of shape matching (several materials)
            continue
        o0, o1, o2 = x[j, 0], x[j, 1], x[j, 2]
        r0, r1, r2 = ref[j, 0], ref[j, 1], ref[j, 2]
        wsum = 0.0
        sq0 = 0.0
        sq1 = 0.0
        sq2 = 0.0
        sp0 = 0.0
        sp1 = 0.0
        sp2 = 0.0
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        a00 = 0.0
        a01 = 0.0
        a02 = 0.0
        a10 = 0.0
        a11 = 0.0
        a12 = 0.0
        a20 = 0.0
        a21 = 0.0
        a22 = 0.0
        q00 = 0.0
        q11 = 0.0
        q22 = 0.0
        q01 = 0.0
        q02 = 0.0
        q12 = 0.0
        l0 = 0.0
        l1 = 0.0
        l2 = 0.0
        for kk in range(counts[j]):
            i = table[j, kk]
            wi = weights[i]
            q0 = x[i, 0] - o0
            q1 = x[i, 1] - o1
            q2 = x[i, 2] - o2
            p0 = ref[i, 0] - r0
            p1 = ref[i, 1] - r1
            p2 = ref[i, 2] - r2
            w0 = wi * v[i, 0]
            w1 = wi * v[i, 1]
            w2 = wi * v[i, 2]
            wq0 = wi * q0
            wq1 = wi * q1
            wq2 = wi * q2
            wsum += wi
            sq0 += wq0
            sq1 += wq1
            sq2 += wq2
            sp0 += wi * p0
            sp1 += wi * p1
            sp2 += wi * p2
            u0 += w0
            u1 += w1
            u2 += w2
            a00 += wq0 * p0
            a01 += wq0 * p1
            a02 += wq0 * p2
            a10 += wq1 * p0
            a11 += wq1 * p1
            a12 += wq1 * p2
            a20 += wq2 * p0
            a21 += wq2 * p1
            a22 += wq2 * p2
            q00 += wq0 * q0
            q11 += wq1 * q1
            q22 += wq2 * q2
            q01 += wq0 * q1
            q02 += wq0 * q2
            q12 += wq1 * q2
            l0 += q1 * w2 - q2 * w1
            l1 += q2 * w0 - q0 * w2
            l2 += q0 * w1 - q1 * w0
        inv = 1.0 / wsum
        m0, m1, m2 = sq0 * inv, sq1 * inv, sq2 * inv  # current centre, about the owner
        n0, n1, n2 = sp0 * inv, sp1 * inv, sp2 * inv  # reference centre, about the owner
        u0 *= inv
        u1 *= inv
        u2 *= inv
        a = moment[j]  # sum w (q - m)(p - n)^T = sum w q p^T - W m n^T
        a[0, 0] = a00 - wsum * m0 * n0
        a[0, 1] = a01 - wsum * m0 * n1
        a[0, 2] = a02 - wsum * m0 * n2
        a[1, 0] = a10 - wsum * m1 * n0
        a[1, 1] = a11 - wsum * m1 * n1
        a[1, 2] = a12 - wsum * m1 * n2
        a[2, 0] = a20 - wsum * m2 * n0
        a[2, 1] = a21 - wsum * m2 * n1
        a[2, 2] = a22 - wsum * m2 * n2
        c00 = q00 - wsum * m0 * m0  # the centred second moments sum w (q - m)(q - m)^T
        c11 = q11 - wsum * m1 * m1
        c22 = q22 - wsum * m2 * m2
        trace = c00 + c11 + c22
        # L = sum w (q - m) x (v - u) = sum w q x v - W m x u
        l0 -= wsum * (m1 * u2 - m2 * u1)
        l1 -= wsum * (m2 * u0 - m0 * u2)
        l2 -= wsum * (m0 * u1 - m1 * u0)
        extrapolate(quats[j], last_quats[j])
        extract_rotation(a, quats[j], rot[j], iterations, 1e-7)
        k00, k01, k02, k11, k12, k22, det = _cofactors(trace - c00, trace - c11, trace - c22, -(q01 - wsum * m0 * m1),
                                                       -(q02 - wsum * m0 * m2), -(q12 - wsum * m1 * m2))
        e = inv_inertia[j]
        e[0], e[1], e[2], e[3], e[4], e[5] = k00 / det, k01 / det, k02 / det, k11 / det, k12 / det, k22 / det
        s0 = e[0] * l0 + e[1] * l1 + e[2] * l2
        s1 = e[1] * l0 + e[3] * l1 + e[4] * l2
        s2 = e[2] * l0 + e[4] * l1 + e[5] * l2
        c_ref[j, 0] = r0 + n0
        c_ref[j, 1] = r1 + n1
        c_ref[j, 2] = r2 + n2
        c_cur[j, 0] = o0 + m0
        c_cur[j, 1] = o1 + m1
        c_cur[j, 2] = o2 + m2
        vel[j, 0] = u0
        vel[j, 1] = u1
        vel[j, 2] = u2
        spin[j, 0] = s0
        spin[j, 1] = s1
        spin[j, 2] = s2


@njit(cache=True, parallel=True)
def _eval_goal_velocity(x, v, ref, table, counts, rot, c_ref, c_cur, vel, spin, material, gain, damping, weight,
                        dv):
    """dv_i += weight * (gain * (goal_i - x_i) + damping * (rigid_i - v_i)), where
    goal_i and rigid_i (the velocity of i under the cluster's rigid motion) are
    means over the clusters holding i. Those are the clusters of i's own
    reference neighbours (the relation is symmetric), so each particle gathers
    and writes only itself. gain and weight are per material (material[i])."""
    for i in prange(x.shape[0]):
        if counts[i] == 0:
            continue
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for kk in range(counts[i]):
            j = table[i, kk]
            p0 = ref[i, 0] - c_ref[j, 0]
            p1 = ref[i, 1] - c_ref[j, 1]
            p2 = ref[i, 2] - c_ref[j, 2]
            r = rot[j]
            g0 += r[0, 0] * p0 + r[0, 1] * p1 + r[0, 2] * p2 + c_cur[j, 0]
            g1 += r[1, 0] * p0 + r[1, 1] * p1 + r[1, 2] * p2 + c_cur[j, 1]
            g2 += r[2, 0] * p0 + r[2, 1] * p1 + r[2, 2] * p2 + c_cur[j, 2]
            q0 = x[i, 0] - c_cur[j, 0]
            q1 = x[i, 1] - c_cur[j, 1]
            q2 = x[i, 2] - c_cur[j, 2]
            s0 += vel[j, 0] + spin[j, 1] * q2 - spin[j, 2] * q1
            s1 += vel[j, 1] + spin[j, 2] * q0 - spin[j, 0] * q2
            s2 += vel[j, 2] + spin[j, 0] * q1 - spin[j, 1] * q0
        inv = 1.0 / counts[i]
        w, k = weight[material[i]], gain[material[i]]
        dv[i, 0] += w * (k * (g0 * inv - x[i, 0]) + damping * (s0 * inv - v[i, 0]))
        dv[i, 1] += w * (k * (g1 * inv - x[i, 1]) + damping * (s1 * inv - v[i, 1]))
        dv[i, 2] += w * (k * (g2 * inv - x[i, 2]) + damping * (s2 * inv - v[i, 2]))


@njit(cache=True, parallel=True)
def _eval_goal_offsets(x, ref, table, counts, rot, c_ref, c_cur, material, gain, out):
    """out_i = gain (goal_i - x_i), goal_i the mean of its clusters' goals: the sweeps integrator's goal
    velocity, held over the sweeps of a substep (positions do not move within them); gain per material."""
    for i in prange(x.shape[0]):
        if counts[i] == 0:
            out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 0.0
            continue
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        for kk in range(counts[i]):
            j = table[i, kk]
            p0 = ref[i, 0] - c_ref[j, 0]
            p1 = ref[i, 1] - c_ref[j, 1]
            p2 = ref[i, 2] - c_ref[j, 2]
            r = rot[j]
            g0 += r[0, 0] * p0 + r[0, 1] * p1 + r[0, 2] * p2
            g1 += r[1, 0] * p0 + r[1, 1] * p1 + r[1, 2] * p2
            g2 += r[2, 0] * p0 + r[2, 1] * p1 + r[2, 2] * p2
            g0 += c_cur[j, 0]
            g1 += c_cur[j, 1]
            g2 += c_cur[j, 2]
        inv = 1.0 / counts[i]
        k = gain[material[i]]
        out[i, 0] = k * (g0 * inv - x[i, 0])
        out[i, 1] = k * (g1 * inv - x[i, 1])
        out[i, 2] = k * (g2 * inv - x[i, 2])


@njit(cache=True, parallel=True)
def _eval_momenta(x, v, weights, out):
    """Per particle its weighted momenta as a cluster member, one 64-byte row: w, w v, w x x v (and a pad), so
    that a cluster's motion is a plain sum of its members' rows (_eval_cluster_motion)."""
    for i in prange(x.shape[0]):
        wi = weights[i]
        w0, w1, w2 = wi * v[i, 0], wi * v[i, 1], wi * v[i, 2]
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        out[i, 0] = wi
        out[i, 1] = w0
        out[i, 2] = w1
        out[i, 3] = w2
        out[i, 4] = x1 * w2 - x2 * w1
        out[i, 5] = x2 * w0 - x0 * w2
        out[i, 6] = x0 * w1 - x1 * w0
        out[i, 7] = 0.0


@njit(cache=True, parallel=True)
def _eval_cluster_motion(table, counts, momenta, c_cur, inv_inertia, motion):
    """Per cluster, the rigid motion of its members' velocities: mean velocity u and angular velocity
    s = I^-1 L about the centre c (L = sum w x x v - c x sum w v; the inverse inertia is the solve's,
    _solve_clusters), into one row as the pull reads it: u - s x c, s (and a pad)."""
    for j in prange(table.shape[0]):
        if counts[j] == 0:
            continue
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        m3 = 0.0
        m4 = 0.0
        m5 = 0.0
        m6 = 0.0
        for kk in range(counts[j]):
            row = momenta[table[j, kk]]
            m0 += row[0]
            m1 += row[1]
            m2 += row[2]
            m3 += row[3]
            m4 += row[4]
            m5 += row[5]
            m6 += row[6]
        c0, c1, c2 = c_cur[j, 0], c_cur[j, 1], c_cur[j, 2]
        l0 = m4 - (c1 * m3 - c2 * m2)
        l1 = m5 - (c2 * m1 - c0 * m3)
        l2 = m6 - (c0 * m2 - c1 * m1)
        e = inv_inertia[j]
        s0 = e[0] * l0 + e[1] * l1 + e[2] * l2
        s1 = e[1] * l0 + e[3] * l1 + e[4] * l2
        s2 = e[2] * l0 + e[4] * l1 + e[5] * l2
        motion[j, 0] = m1 / m0 - (s1 * c2 - s2 * c1)
        motion[j, 1] = m2 / m0 - (s2 * c0 - s0 * c2)
        motion[j, 2] = m3 / m0 - (s0 * c1 - s1 * c0)
        motion[j, 3] = s0
        motion[j, 4] = s1
        motion[j, 5] = s2
        motion[j, 6] = 0.0
        motion[j, 7] = 0.0


@njit(cache=True, parallel=True)
def _sweep(x, v, table, counts, motion, goal_velocity, material, share, out):
    """out_i = v_i + share (rigid_i + goal_velocity_i - v_i), rigid_i the mean over i's clusters of their rigid
    motion at x_i, u_j + s_j x (x_i - c_j): the rows (u_j - s_j x c_j, s_j) are summed, then crossed with x_i
    once; share per material (a particle out of shape matching keeps v_i)."""
    for i in prange(x.shape[0]):
        if counts[i] == 0:
            out[i, 0], out[i, 1], out[i, 2] = v[i, 0], v[i, 1], v[i, 2]
            continue
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for kk in range(counts[i]):
            row = motion[table[i, kk]]
            a0 += row[0]
            a1 += row[1]
            a2 += row[2]
            s0 += row[3]
            s1 += row[4]
            s2 += row[5]
        inv = 1.0 / counts[i]
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        r0 = (a0 + s1 * x2 - s2 * x1) * inv
        r1 = (a1 + s2 * x0 - s0 * x2) * inv
        r2 = (a2 + s0 * x1 - s1 * x0) * inv
        k = share[material[i]]
        out[i, 0] = v[i, 0] + k * (r0 + goal_velocity[i, 0] - v[i, 0])
        out[i, 1] = v[i, 1] + k * (r1 + goal_velocity[i, 1] - v[i, 1])
        out[i, 2] = v[i, 2] + k * (r2 + goal_velocity[i, 2] - v[i, 2])


@njit(cache=True, parallel=True)
def _add_share(v, dv, share):
    """v += share dv (the part of the other effects' velocity change one sweep takes)."""
    for i in prange(v.shape[0]):
        for k in range(3):
            v[i, k] += share * dv[i, k]


@njit(cache=True, parallel=True)
def _blend_shapes(a, b, s, out):
    """out = a + s (b - a): the reference moved toward a keyframe shape (equation 4)."""
    for i in prange(a.shape[0]):
        for k in range(3):
            out[i, k] = a[i, k] + s * (b[i, k] - a[i, k])


@njit(cache=True, parallel=True)
def _blend_rows(a, b, s, slots, out):
    """out[i] = a[i] + s (b[i] - a[i]) for the slots i given: one body's reference moved toward its keyframe."""
    for j in prange(slots.shape[0]):
        i = slots[j]
        for k in range(3):
            out[i, k] = a[i, k] + s * (b[i, k] - a[i, k])


@njit(cache=True)
def _remember(history, slot, x):
    history[slot, :, :] = x


class History:
    """Past positions for the lagged reference: every `every`-th output step, in a ring of `slots` shapes
    (all the rest shape at first, so a lag reaching before step 0 gives the rest shape). The shape
    lag_steps before a step is interpolated between the two stored steps around it; a whole-step lag
    stored every step needs no interpolation."""

    def __init__(self, rest, lag_steps, max_samples=HISTORY_SAMPLES):
        self.lag = lag_steps
        self.every, self.slots = self.layout(lag_steps, max_samples)
        self.shapes = np.empty((self.slots, *rest.shape), dtype=np.float32)
        self.shapes[:] = rest
        self.mixed = None  # scratch of the interpolation, allocated when first needed

    @staticmethod
    def layout(lag_steps, max_samples=HISTORY_SAMPLES):
        """(every, slots): a shape stored every `every` steps, in a ring of `slots`."""
        every = max(1, math.ceil(lag_steps / max_samples - 1e-9))
        return every, math.ceil(lag_steps / every - 1e-9) + 2

    def _slot(self, step):
        return (step // self.every) % self.slots

    def record(self, step, x):
        """Keep the positions at the start of `step`, if it is a stored one."""
        if step % self.every == 0:
            _remember(self.shapes, self._slot(step), x)

    def at(self, step, latest=None):
        """The shape lag_steps before `step` (fractional: a time within a step, in steps), never later than
        the start of step `latest` (the last one recorded)."""
        back = step - self.lag if latest is None else min(step - self.lag, latest)
        j0 = math.floor(back / self.every + 1e-9) * self.every
        w = (back - j0) / self.every
        if w < 1e-9:
            return self.shapes[self._slot(j0)]
        if self.mixed is None:
            self.mixed = np.empty_like(self.shapes[0])
        _blend_shapes(self.shapes[self._slot(j0)], self.shapes[self._slot(j0 + self.every)], w, self.mixed)
        return self.mixed


class Effect(EffectBase):
    blend = ELASTIC
    steers_reference = True
    relaxes = True
    step_us = 1.73  # bench/bench_footprint.py (footprint.py says how)

    @staticmethod
    def footprint(params, spacing, dt, sweeps, keyframes):
        lagged = params.reference == 'lagged'
        slots = History.layout(steps(params.lag_time, dt) if lagged else 0.0)[1]
        parts = NeighborGrid.footprint(None, params.cluster_radius, 'clusters') + [
            Part('weights', 8), Part('rotations (quaternions) and their warm start', 2 * 32, True, True),
            Part('rotations, moments', 2 * 72), Part('centres, rigid velocities, spins', 4 * 24),
            Part('inverse inertia', 48),
            Part(f'history ({slots} shapes) and its interpolation', 12 * slots + 12, True)]
        if keyframes:
            parts.append(Part('steered reference', 12))
        if sweeps is not None:
            parts += [Part('sweeps: trial velocities, goal velocity', 3 * 24),
                      Part("sweeps: members' momenta, clusters' motion", 2 * 64)]
        return parts

    def __init__(self, params, model, weight, dt):
        n = model.count
        self.weight = float(weight)
        self.dt = dt
        self.lag_time = params.lag_time
        self.lagged = params.reference == 'lagged'
        self.iterations = params.rotation_iterations
        self.clusters = NeighborGrid(n, params.cluster_radius * model.spacing)
        self.tear_radius = params.tear_stretch * params.cluster_radius * model.spacing
        self.refresh_time = params.refresh_time
        self.weights = np.empty(n, dtype=np.float64)
        self.quats = np.zeros((n, 4), dtype=np.float64)
        self.quats[:, 0] = 1.0
        self.last_quats = self.quats.copy()  # the rotations of the solve before, for the warm start
        self.rot = np.empty((n, 3, 3), dtype=np.float64)
        self.moment = np.empty((n, 3, 3), dtype=np.float64)
        self.c_ref = np.empty((n, 3), dtype=np.float64)
        self.c_cur = np.empty((n, 3), dtype=np.float64)
        self.vel = np.empty((n, 3), dtype=np.float64)
        self.spin = np.empty((n, 3), dtype=np.float64)
        self.inv_inertia = np.empty((n, 6), dtype=np.float64)
        self.history = History(model.rest_positions, steps(self.lag_time, dt) if self.lagged else 0.0)
        self._clusters_stale = True
        self.sweeps = None    # passes per substep, with time.integrator sweeps (prepare_sweeps)
        self._steer = {}      # who (a steered body, None: every particle) -> (target shape, s, its slots)
        self._steered = None  # its scratch, allocated on the first keyframe
        self.phases = PhaseTables(model.materials, 'shape_matching') if model.phases else None
        self.merges = None if self.phases is None else self.phases.merges(model.materials)  # clusters may span
        t = self.phases  # per material (one entry without several): its response and damping times, and the
        self.response_times = np.array([params.response_time]) if t is None else t.column('response_time')
        self.damping_times = np.array([params.damping_time]) if t is None else t.column('damping_time')
        self.gain = np.empty_like(self.response_times)  # substep's gain toward the goal, pull applied
        self.applied = np.empty_like(self.response_times)

    def kept(self):
        # the history is not rolled back: a redone step writes its slot again with the same positions
        return [Kept('history', self.history.shapes, 1, rolled_back=False), Kept('quats', self.quats),
                Kept('last_quats', self.last_quats)]

    def state_changed(self):
        self._clusters_stale = True  # the table holds slots, and torn links were dropped from it: rebuild it

    def steer_reference(self, target, s, slots=None, who=None):
        """Move the reference from the lagged shape toward `target` (N x 3, the current particle order) by
        the share s in [0, 1], for the particles in `slots` (None: every one); None stops it. `who` names the
        keyframe controller (its body): each steers its own particles."""
        if target is None:
            self._steer.pop(who, None)
            return
        if self._steered is None:
            self._steered = np.empty_like(self.history.shapes[0])
        self._steer[who] = (target, float(s), slots)

    def reference(self, step, latest=None):
        """The reference shape at `step` (fractional: a time within a step, in steps): the positions lag_time
        before, never later than the start of step `latest` (or the rest shape)."""
        return self.history.at(step, latest) if self.lagged else self.history.shapes[0]

    def _steered_reference(self, state, substep):
        """The step's reference: the lagged shape (recorded at the step's start), moved toward a keyframe."""
        if self.lagged and substep.index == 0:  # the reference belongs to the output step
            self.history.record(state.step, state.x)
        return self._moved_reference(state, substep)

    def _moved_reference(self, state, substep):
        """The lagged shape at this substep's start (interpolated in time), moved toward a keyframe."""
        ref = self.reference(state.step + substep.index * substep.h / self.dt, latest=state.step)
        if None in self._steer:  # every particle
            target, s, _ = self._steer[None]
            _blend_shapes(ref, target, s, self._steered)
            return self._steered
        if self._steer:  # some bodies': the others keep the lagged shape
            self._steered[...] = ref
            for target, s, slots in self._steer.values():
                _blend_rows(ref, target, s, slots, self._steered)
            return self._steered
        return ref

    def _refresh_due(self, state):
        """A multiple of refresh_time was passed since the last output step began (0: every step)."""
        if self.refresh_time <= self.dt:  # a multiple in every step
            return True
        t, period = state.step * self.dt, self.refresh_time
        return math.floor(t / period + 1e-6) != math.floor((t - self.dt) / period + 1e-6)

    def _reference_for(self, state, substep):
        """The step's reference, its clusters rebuilt when due."""
        ref = self._steered_reference(state, substep)
        moving = self.lagged or bool(self._steer)
        if self._clusters_stale or (moving and substep.index == 0 and self._refresh_due(state)):
            self.clusters.build(ref)
            if self.phases is not None:
                _keep_own_material(state.material, self.phases.joined, self.merges, self.clusters.table,
                                   self.clusters.counts)
            self._clusters_stale = False
        return ref

    def add_velocity(self, state, substep, dv):
        ref = self._reference_for(state, substep)
        table, counts = self.clusters.table, self.clusters.counts
        if self.lagged:
            _drop_torn_members(state.x, table, counts, self.tear_radius)
        _eval_member_weights(counts, state.mass, self.weights)
        self._solve(state, ref)
        self._goal_velocity(state, substep, ref, dv)

    def _solve(self, state, ref):
        _solve_clusters(state.x, state.v, ref, self.clusters.table, self.clusters.counts, self.weights, self.moment,
                        self.quats, self.last_quats, self.rot, self.c_ref, self.c_cur, self.vel, self.spin,
                        self.inv_inertia, self.iterations)

    def _shares(self, h, sweeps=1):
        """Per material, the gain toward the goal (of the gap closed in h: never past it) and the share of the
        damping's pull a sweep of h / sweeps applies (exact for a fixed target: the velocity relaxes toward it
        at the rate w / damping_time, so neither the settled deformation velocity nor the decay over a given
        time depends on the step)."""
        weights = [self.weight] if self.phases is None else self.phases.weight
        for k, w in enumerate(weights):
            self.gain[k] = share_of_time(h, self.response_times[k]) / h
            self.applied[k] = share_of_time(w * h / sweeps, self.damping_times[k])

    def _goal_velocity(self, state, substep, ref, dv):
        self._shares(substep.h)
        _eval_goal_velocity(state.x, state.v, ref, self.clusters.table, self.clusters.counts, self.rot, self.c_ref,
                            self.c_cur, self.vel, self.spin, state.material, self.gain, 1.0, self.applied, dv)

    def prepare_sweeps(self, sweeps):
        # a rotation's error enters each sweep's goal velocity once, so it is taken `sweeps` times: the extraction
        # may iterate that many times more (it stops at its tolerance, so a converged cluster costs nothing more)
        self.iterations *= sweeps
        self.sweeps = sweeps
        n = self.c_cur.shape[0]
        self.trial = np.empty((n, 3), dtype=np.float64)  # the velocity being swept, and the next sweep's
        self.trial_next = np.empty((n, 3), dtype=np.float64)
        self.goal_velocity = np.empty((n, 3), dtype=np.float64)
        self.momenta = np.empty((n, 8), dtype=np.float64)  # rows of _eval_momenta, then of _eval_cluster_motion
        self.motion = np.empty((n, 8), dtype=np.float64)

    def relax(self, state, substep, dv, sweeps, limit):
        """The sweeps integrator's velocity (time.integrator: sweeps). The damping toward the clusters' rigid
        motion is the stiff part of the material (rate w / damping_time, 800/s by default): one pull per
        substep, as the explicit step takes it, spreads a change one cluster further per substep, so a long
        substep leaves the body too soft and splashes at an impact. Here a substep's pull is taken in
        `sweeps` passes of h / sweeps, each with its share of the other effects' change `dv` and the walls'
        limit (`limit(v)`, in place) before it, positions and rotations held; dv becomes the total change."""
        ref = self._reference_for(state, substep)
        table, counts = self.clusters.table, self.clusters.counts
        if self.lagged:
            _drop_torn_members(state.x, table, counts, self.tear_radius)
        _eval_member_weights(counts, state.mass, self.weights)
        self._solve(state, ref)
        self._shares(substep.h, sweeps)
        _eval_goal_offsets(state.x, ref, table, counts, self.rot, self.c_ref, self.c_cur, state.material, self.gain,
                           self.goal_velocity)
        v, nxt = self.trial, self.trial_next
        v[:] = state.v
        for _ in range(sweeps):
            _add_share(v, dv, 1.0 / sweeps)
            limit(v)
            _eval_momenta(state.x, v, self.weights, self.momenta)
            _eval_cluster_motion(table, counts, self.momenta, self.c_cur, self.inv_inertia, self.motion)
            _sweep(state.x, v, table, counts, self.motion, self.goal_velocity, state.material, self.applied, nxt)
            v, nxt = nxt, v
        limit(v)
        np.subtract(v, state.v, out=dv)

    def profile(self, state, substep, dv):
        """The kernels of one substep, clusters rebuilt once per refresh_time (a moving reference)."""
        ref = np.ascontiguousarray(self.reference(state.step))
        c = self.clusters
        c.build(ref)
        every = max(1.0, self.refresh_time / self.dt)
        rebuilds = 1.0 / every if self.lagged or self._steer else 0.0
        recorded = 1.0 / self.history.every if self.lagged else 0.0
        return [('record', recorded, 'step', lambda: self.history.record(0, state.x)),
                ('reference', 1, 'substep', lambda: self._moved_reference(state, substep)),
                ('clusters: sort', rebuilds, 'step', lambda: c.sort(ref)),
                ('clusters: query', rebuilds, 'step', c.query),
                ('drop torn', 1, 'substep', lambda: _drop_torn_members(state.x, c.table, c.counts, self.tear_radius)),
                ('weights', 1, 'substep', lambda: _eval_member_weights(c.counts, state.mass, self.weights)),
                ('solve clusters', 1, 'substep', lambda: self._solve(state, ref)),
                *(self._sweep_profile(state, substep, ref, dv) if self.sweeps else
                  [('goal velocity', 1, 'substep', lambda: self._goal_velocity(state, substep, ref, dv))])]

    def _sweep_profile(self, state, substep, ref, dv):
        x, c, v = state.x, self.clusters, self.trial
        v[:] = state.v
        one = np.ones_like(self.gain)
        return [('goal offsets', 1, 'substep', lambda: _eval_goal_offsets(
                    x, ref, c.table, c.counts, self.rot, self.c_ref, self.c_cur, state.material, one,
                    self.goal_velocity)),
                ('sweep: share', self.sweeps, 'substep', lambda: _add_share(v, dv, 0.0)),
                ('sweep: momenta', self.sweeps, 'substep', lambda: _eval_momenta(x, v, self.weights, self.momenta)),
                ('sweep: cluster motion', self.sweeps, 'substep', lambda: _eval_cluster_motion(
                    c.table, c.counts, self.momenta, self.c_cur, self.inv_inertia, self.motion)),
                ('sweep: pull', self.sweeps, 'substep', lambda: _sweep(
                    x, v, c.table, c.counts, self.motion, self.goal_velocity, state.material, 0.5 * one,
                    self.trial_next))]
