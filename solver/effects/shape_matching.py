"""Shape matching: the elastic velocity v_i of equation 1 (Mueller et al. 2005).

Every particle j owns a cluster: its neighbours within the cluster radius in
the reference shape. For each cluster the best rigid fit (rotation R_j by the
robust quaternion extraction, translation by the centres of mass) of the
reference to the current shape gives a goal for each member; a particle's goal
is the mean of the goals of the clusters it belongs to, and its velocity moves
`stiffness` of the way there in one step.

Members are weighted m_i / n_i (n_i: the number of clusters holding i), which
makes the sum of m_i (goal_i - x_i) vanish exactly: shape matching conserves
linear momentum, and with exact polar rotations angular momentum too.

Damping pulls each velocity toward the rigid motion (mean velocity plus
angular velocity I^-1 L) of the clusters holding it, which conserves linear
and angular momentum in the same way. It is what keeps a lagged reference
stable: with the deformation velocity carried over undamped, a restoring pull
toward a shape `lag` steps old is a delayed spring, and its oscillation grows
(for lag 5 and stiffness 0.5, by about 15% a step). With damping 1 a mode's
deformation follows e' = (1 - k) e + k e_lagged, a convex mean, so it cannot grow.

The reference shape is the shape `lag` steps before (a ring buffer of past
positions), with its clusters rebuilt from it every step: this lag is the
viscoelastic memory of the paper. Where neighbours drift beyond the cluster
radius the clusters lose them (tearing); where they stay within it for `lag`
steps they join (merging). A reference link whose current length exceeds
`tear_stretch` cluster radii is dropped at once, so a shape `lag` steps old
cannot pull back pieces that have flown apart since (which, unchecked, snaps
them back at speeds that grow with the distance). `reference: rest` keeps the initial shape instead,
a purely elastic body.
"""
import numpy as np
from numba import njit, prange

from ..blend import ELASTIC
from ..neighbors import NeighborGrid
from ..rotation import extract_rotation, extrapolate
from ..schema import Field, Section
from ..state import Kept
from .base import EffectBase

PARAMS = Section('shape matching, the elastic velocity v', {
    'stiffness': Field('float', 'share of the way to the goal position covered per step', 0.1,
                       low=0.0, open_low=True, high=1.0, tested=(0.01, 1.0)),
    'cluster_radius': Field('float', 'a cluster is the reference-shape neighbours within this radius, '
                            'in spacings (off the lattice shells 1, 1.41, 1.73, 2, 2.24, so that rounding '
                            'cannot decide membership)', 1.8, low=1.0, open_low=True, high=4.0,
                            tested=(1.5, 2.5)),
    'damping': Field('float', 'share of the velocity that is not rigid motion of the clusters '
                     'removed per step; a lagged reference needs it near 1 to stay stable', 1.0,
                     low=0.0, high=1.0, tested=(0.5, 1.0)),
    'lag': Field('int', 'the reference shape is the shape this many steps before', 50, low=1, high=10000,
                 tested=(1, 200)),
    'tear_stretch': Field('float', 'a cluster link tears when its current length exceeds this many cluster '
                          'radii (with the lagged reference)', 1.5, low=1.0, open_low=True, high=10.0,
                          tested=(1.2, 3.0)),
    'cluster_refresh': Field('int', 'rebuild the clusters from the lagged reference every this many steps '
                             '(torn links are dropped every step); 1 is exact, more is cheaper', 1,
                             low=1, high=1000, tested=(1, 10)),
    'reference': Field('choice', 'lagged: the viscoelastic memory; rest: the initial shape forever '
                       '(a purely elastic body)', 'lagged', choices=('lagged', 'rest')),
    'rotation_iterations': Field('int', 'most iterations of the rotation extraction per cluster and '
                                 'step (warm-started by extrapolating the two steps before)', 3, low=1,
                                 high=100, tested=(1, 20)),
})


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
def _eval_member_weights(counts, mass, weights):
    for i in prange(counts.shape[0]):
        weights[i] = mass[i] / counts[i]


@njit(cache=True, inline='always')
def _spin(ixx, iyy, izz, ixy, ixz, iyz, l0, l1, l2):
    """omega = I^-1 L for a symmetric inertia tensor, regularised so that a
    single-particle or collinear cluster (singular I) gets a finite omega."""
    reg = 1e-9 * (ixx + iyy + izz) + 1e-30
    a, b, c = ixx + reg, iyy + reg, izz + reg
    c00 = b * c - iyz * iyz
    c01 = ixz * iyz - ixy * c
    c02 = ixy * iyz - ixz * b
    c11 = a * c - ixz * ixz
    c12 = ixy * ixz - a * iyz
    c22 = a * b - ixy * ixy
    det = a * c00 + ixy * c01 + ixz * c02
    return ((c00 * l0 + c01 * l1 + c02 * l2) / det,
            (c01 * l0 + c11 * l1 + c12 * l2) / det,
            (c02 * l0 + c12 * l1 + c22 * l2) / det)


@njit(cache=True, parallel=True)
def _solve_clusters(x, v, ref, table, counts, weights, moment, quats, last_quats, rot, c_ref, c_cur, vel,
                    spin, iterations):
    """Per cluster j: weighted centres of its reference and current members, the
    moment matrix A = sum w (x - c)(x_ref - c_ref)^T and its rotation (warm-started
    by extrapolating the last two), and the cluster's rigid motion (mean
    velocity, angular velocity I^-1 L).

    One pass over the members: the sums are taken about the owner particle
    (small offsets, so subtracting the centre's share afterwards loses nothing
    that float32 positions hold) and centred at the end, where a second pass
    about the centres would read every member again."""
    for j in prange(x.shape[0]):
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
        s0, s1, s2 = _spin(trace - c00, trace - c11, trace - c22, -(q01 - wsum * m0 * m1),
                           -(q02 - wsum * m0 * m2), -(q12 - wsum * m1 * m2), l0, l1, l2)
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
def _eval_goal_velocity(x, v, ref, table, counts, rot, c_ref, c_cur, vel, spin, gain, damping, weight,
                        dv):
    """dv_i += weight * (gain * (goal_i - x_i) + damping * (rigid_i - v_i)), where
    goal_i and rigid_i (the velocity of i under the cluster's rigid motion) are
    means over the clusters holding i. Those are the clusters of i's own
    reference neighbours (the relation is symmetric), so each particle gathers
    and writes only itself."""
    for i in prange(x.shape[0]):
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
        dv[i, 0] += weight * (gain * (g0 * inv - x[i, 0]) + damping * (s0 * inv - v[i, 0]))
        dv[i, 1] += weight * (gain * (g1 * inv - x[i, 1]) + damping * (s1 * inv - v[i, 1]))
        dv[i, 2] += weight * (gain * (g2 * inv - x[i, 2]) + damping * (s2 * inv - v[i, 2]))


@njit(cache=True, parallel=True)
def _blend_shapes(a, b, s, out):
    """out = a + s (b - a): the reference moved toward a keyframe shape (equation 4)."""
    for i in prange(a.shape[0]):
        for k in range(3):
            out[i, k] = a[i, k] + s * (b[i, k] - a[i, k])


@njit(cache=True)
def _remember(history, slot, x):
    history[slot, :, :] = x


class Effect(EffectBase):
    blend = ELASTIC
    steers_reference = True

    def __init__(self, params, model, weight):
        n = model.count
        self.weight = float(weight)
        self.stiffness = params.stiffness
        self.damping = params.damping
        self.lag = params.lag
        self.lagged = params.reference == 'lagged'
        self.iterations = params.rotation_iterations
        self.clusters = NeighborGrid(n, params.cluster_radius * model.spacing)
        self.tear_radius = params.tear_stretch * params.cluster_radius * model.spacing
        self.refresh = params.cluster_refresh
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
        slots = self.lag + 1 if self.lagged else 1
        self.history = np.empty((slots, n, 3), dtype=np.float32)
        self.history[:] = model.rest_positions
        self._clusters_stale = True
        self._steer = None    # (target shape, s) while a keyframe moves the reference
        self._steered = None  # its scratch, allocated on the first keyframe

    def kept(self):
        # the history is not rolled back: a redone step writes its slot again with the same positions
        return [Kept('history', self.history, 1, rolled_back=False), Kept('quats', self.quats),
                Kept('last_quats', self.last_quats)]

    def state_changed(self):
        self._clusters_stale = True  # the table holds slots, and torn links were dropped from it: rebuild it

    def steer_reference(self, target, s):
        """Move the reference from the lagged shape toward `target` (N x 3, the current particle order) by
        the share s in [0, 1]; None stops it."""
        if target is None:
            self._steer = None
            return
        if self._steered is None:
            self._steered = np.empty_like(self.history[0])
        self._steer = (target, float(s))

    def reference(self, step):
        """The reference shape used at `step`: the positions of step - lag (or the rest shape)."""
        if not self.lagged:
            return self.history[0]
        return self.history[(step + 1) % (self.lag + 1)]

    def _steered_reference(self, state, substep):
        """The step's reference: the lagged shape (recorded at the step's start), moved toward a keyframe."""
        if self.lagged and substep.index == 0:  # the reference belongs to the output step
            _remember(self.history, state.step % (self.lag + 1), state.x)
        ref = self.reference(state.step)
        if self._steer is not None:
            _blend_shapes(ref, self._steer[0], self._steer[1], self._steered)
            ref = self._steered
        return ref

    def _reference_for(self, state, substep):
        """The step's reference, its clusters rebuilt when due."""
        ref = self._steered_reference(state, substep)
        moving = self.lagged or self._steer is not None
        if self._clusters_stale or (moving and substep.index == 0 and state.step % self.refresh == 0):
            self.clusters.build(ref)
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
                        self.iterations)

    def _goal_velocity(self, state, substep, ref, dv):
        _eval_goal_velocity(state.x, state.v, ref, self.clusters.table, self.clusters.counts, self.rot, self.c_ref,
                            self.c_cur, self.vel, self.spin, self.stiffness / substep.dt, self.damping, self.weight,
                            dv)

    def profile(self, state, substep, dv):
        """The kernels of one substep on copies of the warm starts, clusters rebuilt 1 / cluster_refresh of
        the steps (a moving reference)."""
        ref = np.ascontiguousarray(self.reference(state.step))
        c = self.clusters
        c.build(ref)
        rebuilds = 1.0 / self.refresh if self.lagged or self._steer is not None else 0.0
        return [('reference', 1, lambda: self._steered_reference(state, substep)),
                ('clusters: sort', rebuilds, lambda: c.sort(ref)), ('clusters: query', rebuilds, c.query),
                ('drop torn', 1, lambda: _drop_torn_members(state.x, c.table, c.counts, self.tear_radius)),
                ('weights', 1, lambda: _eval_member_weights(c.counts, state.mass, self.weights)),
                ('solve clusters', 1, lambda: self._solve(state, ref)),
                ('goal velocity', 1, lambda: self._goal_velocity(state, substep, ref, dv))]
