"""The cubic B-spline SPH kernel (Monaghan), written with its support radius H.

Shared by SPH, the density metric and the tests, so that every density in the
project is computed with the same W. The normalisation 8/(pi H^3) makes the
kernel integrate to one over its support."""
import math

from numba import njit

_SIGMA = 8.0 / math.pi


@njit(cache=True, inline='always')
def w(r, support):
    """W(r) for distance r >= 0."""
    q = r / support
    if q >= 1.0:
        return 0.0
    norm = _SIGMA / (support * support * support)
    if q <= 0.5:
        return norm * (6.0 * (q * q * q - q * q) + 1.0)
    t = 1.0 - q
    return norm * 2.0 * t * t * t


@njit(cache=True, inline='always')
def dw_dr(r, support):
    """dW/dr; the gradient is dw_dr(r) * (x_i - x_j) / r."""
    q = r / support
    if q >= 1.0:
        return 0.0
    norm = _SIGMA / (support * support * support * support)
    if q <= 0.5:
        return norm * 6.0 * (3.0 * q * q - 2.0 * q)
    t = 1.0 - q
    return -norm * 6.0 * t * t
