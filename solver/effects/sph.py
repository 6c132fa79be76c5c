"""SPH: the viscous, fluid-like velocity u_i of equation 1.

- Density: summation, rho_i = sum_j m_j W(r_ij), cubic spline of support H.
- Pressure: linear equation of state p = c^2 (rho - rho0), clamped at zero.
  Linear rather than Tait (gamma = 7) because the stiffness does not climb
  with compression, so a given time step stays stable through an impact; the
  body is held together by shape matching, so SPH only has to stop particles
  piling up. Clamping at zero means no tensile pull at the free surface (no
  clumping) and no suction at a wall, where particles lack neighbours: that is
  the boundary handling that cannot explode next to a wall.
- Pressure force: the symmetric form -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W,
  which conserves linear momentum exactly.
- Viscosity: XSPH-style velocity diffusion, eps * sum_j 2 m_j/(rho_i + rho_j)
  (v_j - v_i) W_ij: antisymmetric pairwise (momentum conserving) and, with
  eps = 1 - exp(-viscosity_rate h) <= 1, a relaxation step that cannot blow
  up however viscous the slime is, and the same material at any step h.
- Several materials (solver/materials.py): the multi-phase form of
  Solenthaler and Pajarola (2008). The density is the number density times
  the particle's own mass, rho_i = m_i delta_i, delta_i = sum_j W_ij, so a
  light particle beside heavy ones is not read as compressed (the mass sum
  would), and the force is -(1/m_i) sum_j (p_i/delta_i^2 + p_j/delta_j^2) grad W,
  still pairwise antisymmetric. Each material has its rest density, c and
  viscosity rate. A pair within a material is weighted by its alpha, as in
  one material; a pair of two materials at full weight (1), since no cluster
  spans them and their pressure is all that keeps two bodies apart (at a firm
  slime's alpha 0.1 they passed through each other), and with the mean of
  their shares eps: symmetric, so momentum is conserved. A material that
  leaves sph out is not in the sums at all.
"""
import math

import numpy as np
from numba import njit, prange

from ..blend import VISCOUS
from ..rates import rate_of_share, share_of_rate
from ..row_sums import ROW_SUMS
from .base import EffectBase
from ..parts import Part
from ..phases import PhaseTables
from ..schema import Field, Section
from ..sph_kernel import SIGMA, cubic, w

PARAMS = Section('SPH, the viscous velocity u', {
    'kernel_radius': Field('float', 'support radius H of the cubic spline kernel, in spacings', 2.0,
                           low=1.5, high=4.0, tested=(1.5, 3.0)),
    'sound_speed': Field('float', 'c in p = c^2 (rho - rho0), m/s; stiffer with larger c; tested stable '
                         'for c dt <= H (beyond it, use time.adaptive)', 3.0, low=0.0, open_low=True,
                         tested=(0.5, 10.0)),
    'viscosity_rate': Field('float', 'XSPH viscosity as a rate, 1/s: a substep h removes 1 - exp(-rate h) of '
                            'the velocity difference to the neighbours', 52.6803, low=0.0, high=1e5,
                            tested=(0.0, 300.0)),
})
RETIRED = {'viscosity': ('viscosity_rate', '1/s', lambda block, dt, weight: rate_of_share(block['viscosity'], dt))}


@njit(cache=True, parallel=True, fastmath=ROW_SUMS)
def _eval_density_pressure(x, table, counts, mass, support, rho0, c2, rho, p, p_term):
    """rho_i, p_i, and p_i / rho_i^2 (the force pass's pressure term, once per particle)."""
    inv_h = 1.0 / support
    norm = SIGMA * inv_h * inv_h * inv_h
    for i in prange(x.shape[0]):
        acc = 0.0
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        for jj in range(counts[i]):
            j = table[i, jj]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            acc += mass[j] * cubic(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h)[0]
        acc *= norm
        pressure = max(0.0, c2 * (acc - rho0))
        rho[i] = acc
        p[i] = pressure
        p_term[i] = pressure / (acc * acc)


@njit(cache=True, parallel=True, fastmath=ROW_SUMS)
def _eval_forces(x, v, table, counts, mass, rho, p_term, support, dt, eps, weight, dv):
    """Pressure and XSPH change of velocity. Branch-free over the row, the particle itself included: its
    distance is 0 and the kernel's slope at 0 is 0, so it adds an exact zero (a distance floor of 1e-9 H
    keeps the division finite; two distinct particles that close add next to nothing, as the slope vanishes
    at 0). Branches here cost the pass 1.2x (one run, same state)."""
    inv_h = 1.0 / support
    norm = SIGMA * inv_h * inv_h * inv_h
    tiny = 1e-9 * support
    for i in prange(x.shape[0]):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        pi_term = p_term[i]
        rho_i = rho[i]
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        vi0, vi1, vi2 = v[i, 0], v[i, 1], v[i, 2]
        for jj in range(counts[i]):
            j = table[i, jj]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            r = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            shape, slope = cubic(r * inv_h)
            m = mass[j]
            f = -m * (pi_term + p_term[j]) * slope / max(r, tiny)
            a0 += f * d0
            a1 += f * d1
            a2 += f * d2
            s = m / (rho_i + rho[j]) * shape
            s0 += s * (v[j, 0] - vi0)
            s1 += s * (v[j, 1] - vi1)
            s2 += s * (v[j, 2] - vi2)
        pressure = weight * dt * norm * inv_h  # the factors common to every pair, taken once
        viscous = weight * eps * 2.0 * norm
        dv[i, 0] += pressure * a0 + viscous * s0
        dv[i, 1] += pressure * a1 + viscous * s1
        dv[i, 2] += pressure * a2 + viscous * s2


@njit(cache=True, inline='always')
def _offset(xi0, xi1, xi2, x, j):
    """x_i - x_j and its length."""
    d0 = xi0 - x[j, 0]
    d1 = xi1 - x[j, 1]
    d2 = xi2 - x[j, 2]
    return d0, d1, d2, np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(cache=True, parallel=True, fastmath=ROW_SUMS)
def _eval_phase_density_pressure(x, table, counts, mass, material, inside, rho0, c2, support, rho, p, p_term):
    """Several materials: rho_i = m_i delta_i over the particles in sph (inside[material]: 1, else 0), p_i
    against its own material's rho0 and c^2, and p_i / delta_i^2; a particle not in sph gets its rest density
    and no pressure. Branch-free over the row (a branch per pair cost the pair passes 1.5x)."""
    inv_h = 1.0 / support
    norm = SIGMA * inv_h * inv_h * inv_h
    for i in prange(x.shape[0]):
        mi = material[i]
        if inside[mi] == 0.0:
            rho[i], p[i], p_term[i] = rho0[mi], 0.0, 0.0
            continue
        acc = 0.0
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        for jj in range(counts[i]):
            j = table[i, jj]
            acc += inside[material[j]] * cubic(_offset(xi0, xi1, xi2, x, j)[3] * inv_h)[0]
        delta = acc * norm
        density = mass[i] * delta
        pressure = max(0.0, c2[mi] * (density - rho0[mi]))
        rho[i] = density
        p[i] = pressure
        p_term[i] = pressure / (delta * delta)


@njit(cache=True, parallel=True, fastmath=ROW_SUMS)
def _eval_phase_forces(x, v, table, counts, mass, material, inside, rho, p_term, pair_weight, pair_share, support, dt,
                       dv):
    """Several materials: dv_i += h (-(1/m_i) sum_j w_ij (P_i + P_j) grad W) + sum_j e_ij m_j / (rho_i + rho_j)
    W (v_j - v_i), with P = p / delta^2 and, by the two materials, w_ij = pair_weight and e_ij = pair_share
    (pair_weights, pair_shares: 0 where either is out of sph), branch-free over the row."""
    inv_h = 1.0 / support
    norm = SIGMA * inv_h * inv_h * inv_h
    tiny = 1e-9 * support
    for i in prange(x.shape[0]):
        mi = material[i]
        if inside[mi] == 0.0:
            continue
        weights, shares = pair_weight[mi], pair_share[mi]
        a0 = a1 = a2 = s0 = s1 = s2 = 0.0  # the pressure and viscosity sums
        pi_term, rho_i = p_term[i], rho[i]
        xi0, xi1, xi2, vi0, vi1, vi2 = x[i, 0], x[i, 1], x[i, 2], v[i, 0], v[i, 1], v[i, 2]
        for jj in range(counts[i]):
            j = table[i, jj]
            mj = material[j]
            d0, d1, d2, r = _offset(xi0, xi1, xi2, x, j)
            shape, slope = cubic(r * inv_h)
            f = -weights[mj] * (pi_term + p_term[j]) * slope / max(r, tiny)
            a0 += f * d0
            a1 += f * d1
            a2 += f * d2
            s = shares[mj] * mass[j] / (rho_i + rho[j]) * shape
            s0 += s * (v[j, 0] - vi0)
            s1 += s * (v[j, 1] - vi1)
            s2 += s * (v[j, 2] - vi2)
        pressure = dt * norm * inv_h / mass[i]
        dv[i, 0] += pressure * a0 + norm * s0
        dv[i, 1] += pressure * a1 + norm * s1
        dv[i, 2] += pressure * a2 + norm * s2


def pair_weights(joined, weight):
    """w_ij by the two materials: a material's weight in equation 1 within it, 1 between two (unless they merge,
    no cluster spans them: their pressure is all that keeps two bodies apart), 0 where either leaves sph out."""
    inside = joined.astype(np.float64)
    out = np.where(np.eye(len(joined), dtype=bool), weight[:, None], 1.0)
    return out * inside[:, None] * inside[None, :]


def pair_shares(pair_weight, eps, out):
    """e_ij = w_ij (eps_i + eps_j), in `out` (M x M): twice the mean of the two materials' shares, the factor 2 of
    XSPH's 2 m_j / (rho_i + rho_j) folded in."""
    np.add(eps[:, None], eps[None, :], out=out)
    return np.multiply(out, pair_weight, out=out)


def lattice_kernel_sum(spacing, support):
    """sum_j W(|x_j|) over an infinite cubic lattice of spacing d around a site."""
    reach = int(np.ceil(support / spacing))
    k = np.arange(-reach, reach + 1) * spacing
    offsets = np.stack(np.meshgrid(k, k, k, indexing='ij'), axis=-1).reshape(-1, 3)
    return sum(w(r, support) for r in np.linalg.norm(offsets, axis=1))


class Effect(EffectBase):
    needs_neighbors = True
    blend = VISCOUS
    step_us = 0.40  # bench/bench_footprint.py (footprint.py says how)

    @staticmethod
    def particle_mass(params, spacing, density):
        """The mass that gives an interior lattice particle exactly the rest density under this kernel."""
        return density / lattice_kernel_sum(spacing, params.kernel_radius * spacing)

    @staticmethod
    def support_of(params, spacing):
        return params.kernel_radius * spacing

    @staticmethod
    def footprint(params, spacing, dt, sweeps, keyframes):
        return [Part('density, pressure, p / rho^2', 4 + 4 + 8)]

    def __init__(self, params, model, weight, dt):
        n = model.count
        self.weight = float(weight)
        self.support = self.support_of(params, model.spacing)
        self.rho0 = model.rest_density
        self.c2 = params.sound_speed ** 2
        self.viscosity_rate = params.viscosity_rate
        self.density = np.empty(n, dtype=np.float32)
        self.pressure = np.empty(n, dtype=np.float32)
        self.pressure_term = np.empty(n, dtype=np.float64)  # p / rho^2 (several materials: p / delta^2)
        self.phases = PhaseTables(model.materials, 'sph') if model.phases else None
        if self.phases is not None:
            t = self.phases
            self.inside = t.joined.astype(np.float64)
            self.c2s = t.column('sound_speed') ** 2
            self.rates = t.column('viscosity_rate')
            self.eps = np.zeros_like(self.rates)  # each material's share of the velocity difference in a substep
            self.pair_weight = pair_weights(t.joined, t.weight)
            self.pair_share = np.zeros_like(self.pair_weight)
            self.c2 = float(self.c2s.max())

    def add_velocity(self, state, substep, dv):
        self.density_pass(state, substep)
        self.force_pass(state, substep, dv)

    def density_pass(self, state, substep):
        """Density, pressure and p / rho^2 of every particle (the first of the two pair passes)."""
        grid, t = substep.grid, self.phases
        if t is not None:
            _eval_phase_density_pressure(state.x, grid.table, grid.counts, state.mass, state.material, self.inside,
                                         t.rho0, self.c2s, self.support, self.density, self.pressure,
                                         self.pressure_term)
            return
        _eval_density_pressure(state.x, grid.table, grid.counts, state.mass, self.support,
                               self.rho0, self.c2, self.density, self.pressure, self.pressure_term)

    def force_pass(self, state, substep, dv):
        """Pressure and XSPH velocity change from the densities of density_pass."""
        grid, t = substep.grid, self.phases
        if t is not None:
            eps = t.fill(self.eps, self.rates, lambda rate: share_of_rate(substep.h, rate))
            _eval_phase_forces(state.x, state.v, grid.table, grid.counts, state.mass, state.material, self.inside,
                               self.density, self.pressure_term, self.pair_weight,
                               pair_shares(self.pair_weight, eps, self.pair_share), self.support, substep.h, dv)
            return
        _eval_forces(state.x, state.v, grid.table, grid.counts, state.mass, self.density,
                     self.pressure_term, self.support, substep.h, share_of_rate(substep.h, self.viscosity_rate),
                     self.weight, dv)

    def largest_substep(self, adaptive):
        """time.adaptive's sound limit: a pressure wave crosses at most `sound` kernel supports a substep (the
        fastest material's)."""
        if adaptive.sound is None:
            return math.inf
        return adaptive.sound * self.support / math.sqrt(self.c2)

    def profile(self, state, substep, dv):
        return [('density', 1, 'substep', lambda: self.density_pass(state, substep)),
                ('forces', 1, 'substep', lambda: self.force_pass(state, substep, dv))]

    def fields(self):
        return {'density': self.density}
