"""Shape matching against a numpy reference, and the elastic claims: rigid
motion costs nothing, a squash springs back, momentum is conserved."""
import numpy as np
import pytest
from simhelpers import best_fit_rms, numpy_limit, scene

from solver.effects import boundary
from solver.effects import shape_matching as sm
from solver.neighbors import NeighborGrid
from solver.simulation import Simulation

BLOB = [{'shape': 'box', 'size': [0.06, 0.05, 0.04]}]


def rotation(axis, angle):
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def numpy_shape_matching(x, v, ref, mass, radius, gain, damping):
    """dv by brute-force clusters, SVD polar rotations and explicit rigid velocities."""
    x, v, ref = (a.astype(np.float64) for a in (x, v, ref))
    near = np.linalg.norm(ref[:, None] - ref[None, :], axis=-1) < radius
    wt = mass / near.sum(axis=1)
    goal = np.zeros_like(x)
    rigid = np.zeros_like(x)
    for j in range(len(x)):
        idx = np.nonzero(near[j])[0]
        w = wt[idx][:, None]
        c0 = (w * ref[idx]).sum(0) / w.sum()
        c = (w * x[idx]).sum(0) / w.sum()
        u = (w * v[idx]).sum(0) / w.sum()
        q, p = x[idx] - c, ref[idx] - c0
        a = (w * q).T @ p
        uu, _, vt = np.linalg.svd(a)
        r = uu @ np.diag([1, 1, np.sign(np.linalg.det(uu @ vt))]) @ vt
        inertia = (w[:, 0] * (q ** 2).sum(1)).sum() * np.eye(3) - (w * q).T @ q
        ang = (w * np.cross(q, v[idx] - u)).sum(0)
        omega = np.linalg.lstsq(inertia, ang, rcond=None)[0]
        goal[idx] += p @ r.T + c
        rigid[idx] += u + np.cross(omega, q)
    n = near.sum(axis=1)[:, None]
    return gain * (goal / n - x) + damping * (rigid / n - v)


def test_goal_velocity_matches_numpy_reference(rng):
    d = 0.01
    sim = Simulation(scene(BLOB, {'shape_matching': {'reference': 'rest', 'response_time': 0.00288539,
                                                     'damping_time': 0.003}}))
    ref = sim.model.rest_positions
    rot = rotation([1, 2, 3], 0.4)
    x = np.ascontiguousarray((ref @ rot.T) * [1.1, 0.9, 1.0] + rng.normal(scale=0.001, size=ref.shape), dtype=np.float32)
    v = rng.normal(size=ref.shape).astype(np.float32)
    effect = sm.Effect(sim.scene.effects['shape_matching'], sim.model, 1.0, sim.dt)
    effect.iterations = 100
    sim.state.x[:] = x
    sim.state.v[:] = v
    dv = np.zeros_like(x)
    effect.add_velocity(sim.state, sim.substep, dv)
    applied = 1.0 - np.exp(-sim.dt / 0.003)  # the relaxation over one step toward rigid motion + goal velocity
    closing = 1.0 - np.exp(-sim.dt / 0.00288539)  # of the gap to the goal in one step
    want = numpy_shape_matching(x, v, ref, sim.model.mass.astype(np.float64), 1.8 * d, applied * closing / sim.dt,
                                applied)
    assert np.abs(dv - want).max() < 1e-4 * np.abs(want).max()


def test_rigidly_moved_body_stays_where_it_is():
    sm_params = {'reference': 'rest', 'response_time': 0.0, 'damping_time': 0.0,
                 'rotation_iterations': 60}  # converged from cold
    sim = Simulation(scene(BLOB, {'shape_matching': sm_params}))
    rot = rotation([0.3, -1.0, 0.5], 2.0)
    moved = (sim.model.rest_positions @ rot.T + [0.3, -0.2, 0.1]).astype(np.float32)
    sim.state.x[:] = moved
    for _ in range(50):
        frame = sim.step()
    assert np.abs(frame.positions - moved).max() < 1e-5


def test_squashed_body_recovers_its_rest_shape():
    sim = Simulation(scene(BLOB, {'shape_matching': {'reference': 'rest', 'response_time': 0.00288539, 'damping_time': 0.0}}))
    rest = sim.model.rest_positions.astype(np.float64)
    sim.state.x[:] = rest * [1.25, 1.25, 0.5]
    before = best_fit_rms(rest, sim.state.x)
    for _ in range(60):
        frame = sim.step()
    after = best_fit_rms(rest, frame.positions)
    assert before > 0.005
    assert after < 0.01 * before


def test_lagged_reference_keeps_part_of_a_deformation():
    """Plasticity: with a lagged reference the squash is partly kept, unlike the rest reference."""
    kept = {}
    for reference in ('rest', 'lagged'):
        sim = Simulation(scene(BLOB, {'shape_matching': {'reference': reference, 'lag_time': 0.01}}))
        rest = sim.model.rest_positions.astype(np.float64)
        for _ in range(10):  # hold a squash for 10 steps, longer than the lag
            sim.state.x[:] = rest * [1.25, 1.25, 0.5]
            sim.state.v[:] = 0.0
            sim.step()
        for _ in range(100):
            frame = sim.step()
        kept[reference] = best_fit_rms(rest, frame.positions)
    assert kept['rest'] < 1e-4
    assert kept['lagged'] > 0.5 * best_fit_rms(rest, rest * [1.25, 1.25, 0.5])


@pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
def test_shape_matching_conserves_linear_and_angular_momentum(rng, integrator):
    sim = Simulation(scene(BLOB, {'shape_matching': {'reference': 'lagged', 'response_time': 0.00288539, 'damping_time': 0.0}},
                           time={'integrator': integrator}))
    sim.state.v[:] = rng.normal(scale=0.3, size=sim.state.v.shape)
    m = sim.model.mass.astype(np.float64)
    mom = lambda: (m[:, None] * sim.state.v).sum(0)
    ang = lambda: (m[:, None] * np.cross(sim.state.x.astype(np.float64), sim.state.v)).sum(0)
    p0, l0 = mom(), ang()
    scale_p = (m[:, None] * np.abs(sim.state.v)).sum()
    scale_l = (m * np.linalg.norm(sim.state.x, axis=1) * np.linalg.norm(sim.state.v, axis=1)).sum()
    for _ in range(100):
        sim.step()
    assert np.abs(mom() - p0).max() < 1e-5 * scale_p
    assert np.abs(ang() - l0).max() < 1e-3 * scale_l


def test_cluster_grid_radius_follows_the_scene():
    sim = Simulation(scene(BLOB, {'shape_matching': {'cluster_radius': 1.5}}))
    assert isinstance(sim.effects['shape_matching'].clusters, NeighborGrid)
    assert sim.effects['shape_matching'].clusters.radius == 1.5 * 0.01


def test_torn_links_are_dropped_exactly_as_numpy_filters_them(rng):
    x = (rng.random((300, 3)) * 0.1).astype(np.float32)
    grid = NeighborGrid(300, 0.03).build(x)  # stands in for the reference neighbours
    table, counts = grid.table.copy(), grid.counts.copy()
    moved = (x + rng.normal(scale=0.01, size=x.shape)).astype(np.float32)
    sm._drop_torn_members(moved, table, counts, 0.025)
    for j in range(300):
        before = grid.neighbors_of(j)
        keep = before[np.linalg.norm(moved[before] - moved[j], axis=1) < 0.025]
        assert table[j, :counts[j]].tolist() == keep.tolist()


def test_relax_matches_its_sweeps_done_with_numpy(rng):
    """The sweeps integrator's shape matching: each sweep takes its share of the forcing, the walls' limit, then the
    explicit update of a substep of h / sweeps (toward rigid motion plus the goal velocity of the whole substep)."""
    d, h, sweeps = 0.01, 0.008, 3
    sim = Simulation(scene(BLOB, {'shape_matching': {'reference': 'rest', 'response_time': 0.0189824,
                                                     'damping_time': 0.000994}},
                          dt=h, time={'integrator': 'sweeps', 'sweeps': sweeps}))
    ref = sim.model.rest_positions
    x = np.ascontiguousarray((ref @ rotation([1, 2, 3], 0.4).T) * [1.1, 0.9, 1.0] + [0, 0, 0.002]
                             + rng.normal(scale=0.001, size=ref.shape), dtype=np.float32)
    v = rng.normal(size=ref.shape).astype(np.float32)
    forcing = rng.normal(scale=0.05, size=ref.shape).astype(np.float32)
    effect = sim.effects['shape_matching']
    effect.iterations = 100
    sim.state.x[:] = x
    sim.state.v[:] = v
    floor = x[:, 2].min() + 0.004  # a wall through the body's bottom layers, so that the limit acts
    points, normals = np.array([[0.0, 0.0, floor]]), np.array([[0.0, 0.0, 1.0]])

    def limit(u):
        boundary._limit_walls(sim.state.x, u, points, normals, h, 0.3, 0.0)

    dv = forcing.copy()
    effect.relax(sim.state, sim.substep, dv, sweeps, limit)
    share = 1.0 - np.exp(-h / sweeps / 0.000994)  # weight 1: no alpha in this scene
    closing = 1.0 - np.exp(-h / 0.0189824)
    want = v.astype(np.float64)
    for _ in range(sweeps):
        want = numpy_limit(x, want + forcing / sweeps, points, normals, h, 0.3, 0.0)
        want = want + numpy_shape_matching(x, want, ref, sim.model.mass.astype(np.float64), 1.8 * d,
                                           share * closing / h, share)
    want = numpy_limit(x, want, points, normals, h, 0.3, 0.0)
    assert np.abs(dv - (want - v)).max() < 1e-4 * np.abs(want - v).max()
    assert (want[:, 2] < -(x[:, 2] - floor) / h + 1e-6).any()  # some particles are stopped on the wall


def test_the_solve_inverts_each_clusters_inertia_as_numpy_sums_it(rng):
    """The solve's inverse inertia (which the sweeps hold over a substep) times the inertia tensor numpy sums
    about the cluster's current centre is the identity, for a turned, stretched and jittered body."""
    sim = Simulation(scene(BLOB, {'shape_matching': {'reference': 'rest'}}))
    ref = sim.model.rest_positions
    x = np.ascontiguousarray((ref @ rotation([3, 1, 2], 0.7).T) * [1.2, 0.8, 1.0]
                             + rng.normal(scale=0.001, size=ref.shape), dtype=np.float32)
    sim.state.x[:] = x
    sim.state.v[:] = rng.normal(size=ref.shape).astype(np.float32)
    effect = sim.effects['shape_matching']
    effect.add_velocity(sim.state, sim.substep, np.zeros_like(x))
    table, counts, w = effect.clusters.table, effect.clusters.counts, effect.weights
    worst = 0.0
    for j in range(len(x)):
        idx = table[j, :counts[j]]
        q = x[idx].astype(np.float64) - (w[idx, None] * x[idx]).sum(0) / w[idx].sum()
        inertia = (w[idx] * (q ** 2).sum(1)).sum() * np.eye(3) - (w[idx, None] * q).T @ q
        e = effect.inv_inertia[j]
        inverse = np.array([[e[0], e[1], e[2]], [e[1], e[3], e[4]], [e[2], e[4], e[5]]])
        worst = max(worst, np.abs(inverse @ inertia - np.eye(3)).max())
    assert worst < 1e-4, worst


def test_cluster_motion_and_pull_from_member_momenta_match_numpy_loops(rng):
    """The sweep's two pair passes: each cluster's mean velocity and I^-1 L about its centre, summed from its
    members' momentum rows, and each particle's mean over its clusters of their rigid motion at it, against
    loops over the clusters with numpy; a body 5 m from the origin, where L = sum w x x v - c x sum w v cancels
    most."""
    n = 400
    x = rng.uniform(-0.02, 0.02, size=(n, 3)) + [5.0, -3.0, 1.0]
    v = rng.normal(size=(n, 3))
    weights = rng.uniform(0.5, 2.0, size=n)
    grid = NeighborGrid(n, 0.008).build(np.ascontiguousarray(x, dtype=np.float32))
    table, counts = grid.table, grid.counts
    c_cur = x + rng.normal(scale=0.001, size=x.shape)
    a = rng.normal(size=(n, 3, 3))
    inv = np.einsum('nij,nkj->nik', a, a) + np.eye(3)  # symmetric positive definite
    inv_inertia = inv[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]].copy()
    momenta, motion = np.empty((n, 8)), np.empty((n, 8))
    sm._eval_momenta(x, v, weights, momenta)
    sm._eval_cluster_motion(table, counts, momenta, c_cur, inv_inertia, motion)
    goal, out = rng.normal(size=(n, 3)), np.empty((n, 3))
    sm._sweep(x, v, table, counts, motion, goal, np.zeros(n, dtype=np.int32), np.array([0.3]), out)
    u, s = np.empty((n, 3)), np.empty((n, 3))
    for j in range(n):
        idx = table[j, :counts[j]]
        w = weights[idx, None]
        u[j] = (w * v[idx]).sum(0) / w.sum()
        s[j] = inv[j] @ (w * np.cross(x[idx] - c_cur[j], v[idx])).sum(0)
    assert np.allclose(motion[:, 3:6], s, rtol=1e-9, atol=1e-9 * np.abs(s).max())
    want = np.empty((n, 3))
    for i in range(n):
        idx = table[i, :counts[i]]
        rigid = (u[idx] + np.cross(s[idx], x[i] - c_cur[idx])).mean(0)
        want[i] = v[i] + 0.3 * (rigid + goal[i] - v[i])
    assert counts.mean() > 10 and np.abs(out - want).max() < 1e-9 * np.abs(want).max()


def test_blend_kernels_match_equation_4_for_every_particle_and_for_one_bodys(rng):
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    out = np.empty_like(a)
    sm._blend_shapes(a, b, 0.3, out)
    assert np.allclose(out, a + 0.3 * (b - a), rtol=0, atol=1e-12)
    slots = np.sort(rng.choice(200, size=60, replace=False))
    out[...] = a
    sm._blend_rows(a, b, 0.7, slots, out)
    want = a.copy()
    want[slots] = a[slots] + 0.7 * (b[slots] - a[slots])
    assert np.allclose(out, want, rtol=0, atol=1e-12) and np.array_equal(np.delete(out, slots, 0), np.delete(a, slots, 0))


def test_clusters_are_kept_within_their_owners_material_or_one_it_merges_with_as_numpy_filters_them(rng):
    x = (rng.random((300, 3)) * 0.1).astype(np.float32)
    grid = NeighborGrid(300, 0.03).build(x)
    table, counts = grid.table.copy(), grid.counts.copy()
    material = rng.integers(0, 3, size=300).astype(np.int32)
    joined = np.array([True, False, True])
    merges = np.eye(3, dtype=bool)
    merges[0, 2] = merges[2, 0] = True  # 0 and 2 merge, 1 with neither
    sm._keep_own_material(material, joined, merges, table, counts)
    for j in range(300):
        before = grid.neighbors_of(j)
        keep = before[merges[material[j], material[before]]] if joined[material[j]] else before[:0]
        assert table[j, :counts[j]].tolist() == keep.tolist()


def test_goal_velocity_of_two_materials_is_each_ones_own_and_none_for_a_fluid(rng):
    """Two touching blobs of two materials (their own response and damping times and weights) and a third
    without shape matching: each blob's dv is numpy's for it alone, the fluid's is zero."""
    d = 0.01
    blobs = [{'shape': 'box', 'center': [cx, 0, 0], 'size': [0.04, 0.04, 0.04], 'material': m}
             for cx, m in ((-0.04, 'a'), (0.0, 'b'), (0.04, 'fluid'))]
    materials = {'a': {'alpha': 0.2, 'shape_matching': {'response_time': 0.004, 'damping_time': 0.003}},
                 'b': {'alpha': 0.6, 'shape_matching': {'response_time': 0.01, 'damping_time': 0.001}},
                 'fluid': {'shape_matching': False}}
    sim = Simulation(scene(blobs, {'sph': {}, 'shape_matching': {'reference': 'rest'}}, alpha=0.5,
                           materials=materials))
    ref = sim.model.rest_positions
    x = np.ascontiguousarray(ref * [1.1, 0.9, 1.0] + rng.normal(scale=0.001, size=ref.shape), dtype=np.float32)
    v = rng.normal(size=ref.shape).astype(np.float32)
    effect = sim.effects['shape_matching']
    effect.iterations = 100
    sim.state.x[:] = x
    sim.state.v[:] = v
    dv = np.zeros_like(x)
    effect.add_velocity(sim.state, sim.substep, dv)
    body = sim.model.body
    assert (dv[body == 2] == 0).all()
    for b, key in ((0, 'a'), (1, 'b')):
        block, w = materials[key]['shape_matching'], 1.0 - materials[key]['alpha']
        applied = 1.0 - np.exp(-w * sim.dt / block['damping_time'])
        closing = 1.0 - np.exp(-sim.dt / block['response_time'])
        own = body == b
        want = numpy_shape_matching(x[own], v[own], ref[own], sim.model.mass[own].astype(np.float64), 1.8 * d,
                                    applied * closing / sim.dt, applied)
        assert np.abs(dv[own] - want).max() < 1e-4 * np.abs(want).max()
