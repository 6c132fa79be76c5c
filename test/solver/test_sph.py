"""SPH kernels against brute-force numpy, and what SPH must conserve."""
import numpy as np
import pytest
from simhelpers import scene, simulate

from solver.effects import sph
from solver.neighbors import NeighborGrid
from solver.simulation import Simulation


def numpy_pairs(x, support):
    """Every pair's offset, distance, W and dW/dr (the textbook pieces of the cubic spline)."""
    d = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(d, axis=-1)
    q = r / support
    sigma = 8.0 / (np.pi * support ** 3)
    w = np.where(q <= 0.5, sigma * (6 * q ** 3 - 6 * q ** 2 + 1), np.where(q < 1, sigma * 2 * (1 - q) ** 3, 0))
    slope = np.where(q <= 0.5, 6 * (3 * q ** 2 - 2 * q), np.where(q < 1, -6 * (1 - q) ** 2, 0))
    return d, r, w, sigma / support * slope


def numpy_sph(x, v, mass, support, rho0, c2, eps, dt):
    """Density, pressure and velocity change by all pairs, in float64."""
    x = x.astype(np.float64)
    v = v.astype(np.float64)
    d, r, w, dw = numpy_pairs(x, support)
    rho = w @ mass
    p = np.maximum(0.0, c2 * (rho - rho0))
    term = p / rho ** 2
    with np.errstate(invalid='ignore', divide='ignore'):
        gradw = np.where(r[..., None] > 0, dw[..., None] * d / r[..., None], 0.0)
    acc = -np.einsum('j,ij,ijk->ik', mass, term[:, None] + term[None, :], gradw)
    s = 2 * mass[None, :] / (rho[:, None] + rho[None, :]) * w
    np.fill_diagonal(s, 0.0)
    visc = s @ v - s.sum(axis=1)[:, None] * v
    return rho, p, dt * acc + eps * visc


def test_density_pressure_and_forces_match_brute_force(rng):
    n, d = 400, 0.01
    x = (rng.random((n, 3)) * 0.07).astype(np.float32)  # denser than rest: pressure is on
    v = rng.normal(size=(n, 3)).astype(np.float32)
    mass = np.full(n, 1000 * d ** 3, dtype=np.float32)
    support, rho0, c2, eps, dt = 2 * d, 1000.0, 9.0, 0.1, 0.002
    grid = NeighborGrid(n, support).build(x)
    rho = np.empty(n, dtype=np.float32)
    p = np.empty(n, dtype=np.float32)
    p_term = np.empty(n)
    dv = np.zeros((n, 3), dtype=np.float32)
    sph._eval_density_pressure(x, grid.table, grid.counts, mass, support, rho0, c2, rho, p, p_term)
    sph._eval_forces(x, v, grid.table, grid.counts, mass, rho, p_term, support, dt, eps, 0.5, dv)
    rho_ref, p_ref, dv_ref = numpy_sph(x, v, mass.astype(np.float64), support, rho0, c2, eps, dt)
    assert (p_ref > 0).mean() > 0.3
    assert np.allclose(rho, rho_ref, rtol=1e-5)
    assert np.allclose(p, p_ref, rtol=1e-4, atol=1e-3)
    assert np.allclose(p_term, p_ref / rho_ref ** 2, rtol=1e-4, atol=1e-3 / rho0 ** 2)
    assert np.allclose(dv, 0.5 * dv_ref, rtol=1e-4, atol=1e-5 * np.abs(dv_ref).max())


def test_a_nan_position_reaches_the_force_pass_change_of_velocity(rng):
    """The passes sum their rows in any order (fastmath reassoc) but keep NaN semantics, so a particle gone NaN
    shows in dv, where the step's finite check finds it."""
    n, d = 400, 0.01
    x = (rng.random((n, 3)) * 0.07).astype(np.float32)
    grid = NeighborGrid(n, 2 * d).build(x)
    x[7] = np.nan
    mass = np.full(n, 1000 * d ** 3, dtype=np.float32)
    rho, p, p_term = np.empty(n, dtype=np.float32), np.empty(n, dtype=np.float32), np.empty(n)
    dv = np.zeros((n, 3), dtype=np.float32)
    sph._eval_density_pressure(x, grid.table, grid.counts, mass, 2 * d, 1000.0, 9.0, rho, p, p_term)
    sph._eval_forces(x, np.zeros_like(x), grid.table, grid.counts, mass, rho, p_term, 2 * d, 0.002, 0.1, 0.5, dv)
    assert np.isnan(dv[7]).all() and set(np.nonzero(np.isnan(dv[:, 0]))[0]) == set(grid.neighbors_of(7).tolist())


def test_interior_particle_of_a_lattice_block_has_the_rest_density():
    sim = Simulation(scene([{'shape': 'box', 'size': [0.1, 0.1, 0.1]}], {'sph': {}}))
    sim.step()
    centre = np.argmin(np.linalg.norm(sim.state.x - sim.state.x.mean(axis=0), axis=1))
    assert sim.effects['sph'].density[centre] == pytest.approx(1000.0, rel=1e-4)


def test_sph_conserves_linear_momentum_without_gravity_or_walls(rng):
    bodies = [{'shape': 'box', 'size': [0.08, 0.08, 0.08]}]
    sim = Simulation(scene(bodies, {'sph': {'sound_speed': 3.0, 'viscosity_rate': 178.3}}))
    sim.state.x *= 0.9  # compressed: pressure pushes outward
    sim.state.v[:] = rng.normal(scale=0.2, size=sim.state.v.shape)
    m = sim.model.mass.astype(np.float64)
    p0 = (m[:, None] * sim.state.v).sum(axis=0)
    scale = (m[:, None] * np.abs(sim.state.v)).sum()
    for _ in range(100):
        sim.step()
    drift = np.abs((m[:, None] * sim.state.v).sum(axis=0) - p0).max()
    assert drift < 1e-5 * scale


def test_fluid_starting_against_floor_and_wall_stays_finite_and_inside():
    walls = {'box': {'min': [0.0, 0.0, 0.0], 'max': [0.3, 0.3, 0.5]}, 'friction': 0.1}
    bodies = [{'shape': 'box', 'center': [0.035, 0.035, 0.035], 'size': [0.07, 0.07, 0.07]}]
    _, frame = simulate(bodies, {'gravity': {}, 'sph': {'sound_speed': 3.0}, 'boundary': walls}, steps=400)
    assert frame.is_finite()
    assert frame.positions.min() >= 0.0 and frame.positions[:, :2].max() <= 0.3
    # the column (7 cm) collapses; nothing should move faster than free fall from its top
    assert frame.fields['speed'].max() < 2 * np.sqrt(2 * 9.81 * 0.07)


def numpy_phases(x, v, mass, material, joined, rho0, c2, weight, eps, support, dt):
    """The multi-phase passes by all pairs in float64: rho_i = m_i sum_j W_ij over the particles in sph, the
    force -(1/m_i) sum_j w_ij (p_i/delta_i^2 + p_j/delta_j^2) grad W, and XSPH with the mean of the shares."""
    x, v, mass = x.astype(np.float64), v.astype(np.float64), mass.astype(np.float64)
    inside = joined[material]
    d, r, w, dw = numpy_pairs(x, support)
    pair = inside[:, None] & inside[None, :]
    w, dw = np.where(pair, w, 0.0), np.where(pair, dw, 0.0)
    delta = w.sum(axis=1)
    rho = np.where(inside, mass * delta, rho0[material])
    p = np.where(inside, np.maximum(0.0, c2[material] * (rho - rho0[material])), 0.0)
    term = np.where(inside, p / np.where(inside, delta, 1.0) ** 2, 0.0)
    same = material[:, None] == material[None, :]
    wij = np.where(same, weight[material][:, None], 1.0)
    with np.errstate(invalid='ignore', divide='ignore'):
        gradw = np.where(r[..., None] > 0, dw[..., None] * d / r[..., None], 0.0)
    acc = -np.einsum('ij,ij,ijk->ik', wij, term[:, None] + term[None, :], gradw) / mass[:, None]
    s = wij * (eps[material][:, None] + eps[material][None, :]) * mass[None, :] / (rho[:, None] + rho[None, :]) * w
    np.fill_diagonal(s, 0.0)
    visc = s @ v - s.sum(axis=1)[:, None] * v
    return rho, p, term, np.where(inside[:, None], dt * acc + visc, 0.0)


def test_the_multi_phase_passes_match_brute_force_and_conserve_momentum(rng):
    """Three materials (masses 1 : 3 : 0.5, their own rest density, c, alpha and share), the third out of
    sph: against all pairs in numpy; and the pairs' changes of momentum cancel (pressure and viscosity)."""
    n, d = 400, 0.01
    x = (rng.random((n, 3)) * 0.07).astype(np.float32)
    v = rng.normal(size=(n, 3)).astype(np.float32)
    material = rng.integers(0, 3, size=n).astype(np.int32)
    rho0 = np.array([1000.0, 3000.0, 500.0])
    mass = (rho0[material] * d ** 3).astype(np.float32)
    joined = np.array([True, True, False])
    c2, weight, eps = np.array([9.0, 25.0, 4.0]), np.array([0.3, 0.8, 0.5]), np.array([0.1, 0.02, 0.4])
    support, dt = 2 * d, 0.002
    grid = NeighborGrid(n, support).build(x)
    rho, p = np.empty(n, dtype=np.float32), np.empty(n, dtype=np.float32)
    p_term, dv = np.empty(n), np.zeros((n, 3), dtype=np.float32)
    inside = joined.astype(np.float64)
    sph._eval_phase_density_pressure(x, grid.table, grid.counts, mass, material, inside, rho0, c2, support, rho, p,
                                     p_term)
    pair_weight = sph.pair_weights(joined, weight)
    pair_share = sph.pair_shares(pair_weight, eps, np.empty((3, 3)))
    sph._eval_phase_forces(x, v, grid.table, grid.counts, mass, material, inside, rho, p_term, pair_weight,
                           pair_share, support, dt, dv)
    rho_ref, p_ref, term_ref, dv_ref = numpy_phases(x, v, mass, material, joined, rho0, c2, weight, eps, support, dt)
    assert (p_ref > 0).mean() > 0.15 and (material == 2).sum() > 100
    assert np.allclose(rho, rho_ref, rtol=1e-5)
    assert np.allclose(p, p_ref, rtol=1e-4, atol=1e-3)
    assert np.allclose(p_term, term_ref, rtol=1e-4, atol=1e-6 * term_ref.max())
    assert np.allclose(dv, dv_ref, rtol=1e-4, atol=1e-5 * np.abs(dv_ref).max())
    momentum = (mass.astype(np.float64)[:, None] * dv_ref).sum(axis=0)
    assert np.abs(momentum).max() < 1e-9 * (mass[:, None] * np.abs(dv_ref)).sum()
    numba_momentum = (mass.astype(np.float64)[:, None] * dv.astype(np.float64)).sum(axis=0)
    assert np.abs(numba_momentum).max() < 1e-5 * (mass[:, None] * np.abs(dv_ref)).sum()


def test_the_multi_phase_passes_of_one_material_are_the_mass_sums_to_rounding(rng):
    """Equal masses: m_i sum_j W = sum_j m_j W, and the forces the same; only the float rounding differs."""
    n, d = 400, 0.01
    x = (rng.random((n, 3)) * 0.07).astype(np.float32)
    v = rng.normal(size=(n, 3)).astype(np.float32)
    mass = np.full(n, 1000 * d ** 3, dtype=np.float32)
    grid = NeighborGrid(n, 2 * d).build(x)
    out = []
    for phases in (False, True):
        rho, p, p_term = np.empty(n, dtype=np.float32), np.empty(n, dtype=np.float32), np.empty(n)
        dv = np.zeros((n, 3), dtype=np.float32)
        if phases:
            one, yes = np.zeros(n, dtype=np.int32), np.array([1.0])
            sph._eval_phase_density_pressure(x, grid.table, grid.counts, mass, one, yes, np.array([1000.0]),
                                             np.array([9.0]), 2 * d, rho, p, p_term)
            sph._eval_phase_forces(x, v, grid.table, grid.counts, mass, one, yes, rho, p_term, np.array([[0.5]]),
                                   np.array([[0.5 * 0.2]]), 2 * d, 0.002, dv)
        else:
            sph._eval_density_pressure(x, grid.table, grid.counts, mass, 2 * d, 1000.0, 9.0, rho, p, p_term)
            sph._eval_forces(x, v, grid.table, grid.counts, mass, rho, p_term, 2 * d, 0.002, 0.1, 0.5, dv)
        out.append((rho, dv))
    assert np.allclose(out[0][0], out[1][0], rtol=1e-5)
    assert np.allclose(out[0][1], out[1][1], rtol=1e-4, atol=1e-5 * np.abs(out[0][1]).max())
