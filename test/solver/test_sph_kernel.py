"""The cubic spline against its textbook formula, its integral and its lattice sums."""
import numpy as np
import pytest

from solver.effects.sph import lattice_kernel_sum
from solver.sph_kernel import dw_dr, w


def reference_w(r, h):
    q = r / h
    sigma = 8.0 / (np.pi * h ** 3)
    return np.where(q <= 0.5, sigma * (6 * q ** 3 - 6 * q ** 2 + 1),
                    np.where(q < 1.0, sigma * 2 * (1 - q) ** 3, 0.0))


def test_kernel_matches_formula_and_its_derivative_matches_finite_differences():
    h = 0.02
    r = np.linspace(0.0, 1.2 * h, 241)
    got = np.array([w(x, h) for x in r])
    assert np.allclose(got, reference_w(r, h), rtol=1e-12, atol=0)
    eps = 1e-7
    mid = r[1:-1]
    fd = (reference_w(mid + eps, h) - reference_w(mid - eps, h)) / (2 * eps)
    assert np.allclose([dw_dr(x, h) for x in mid], fd, rtol=1e-5, atol=1e-3 * abs(fd).max())


def test_kernel_integrates_to_one():
    h = 0.02
    r = np.linspace(0.0, h, 20001)
    integral = np.trapezoid(4 * np.pi * r ** 2 * reference_w(r, h), r)
    assert integral == pytest.approx(1.0, abs=1e-6)
    integral_impl = np.trapezoid(4 * np.pi * r ** 2 * np.array([w(x, h) for x in r]), r)
    assert integral_impl == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize('support', [2.0, 2.5, 3.0])
def test_full_lattice_neighbourhood_sums_w_times_volume_to_one_and_grad_w_to_zero(support):
    d = 0.01
    assert lattice_kernel_sum(d, support * d) * d ** 3 == pytest.approx(1.0, abs=0.005)
    k = np.arange(-4, 5) * d
    offsets = np.stack(np.meshgrid(k, k, k, indexing='ij'), -1).reshape(-1, 3)
    r = np.linalg.norm(offsets, axis=1)
    inside = (r > 0) & (r < support * d)
    grad = sum(dw_dr(ri, support * d) * o / ri for ri, o in zip(r[inside], offsets[inside]))
    scale = sum(abs(dw_dr(ri, support * d)) for ri in r[inside])
    assert np.abs(grad).max() < 1e-9 * scale
