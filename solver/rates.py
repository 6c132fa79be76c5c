"""Material parameters in physical units, turned into what one (sub)step of length h does.

A response time tau (s) is a first-order relaxation: over h it closes the
share 1 - exp(-h / tau) of the gap (0: all of it), so n substeps close the
same share as one step of n h, and a scene means the same material at any
step. A rate r (1/s) is the same with tau = 1 / r (0: nothing). `retired`
turns the per-step keys scenes used to have into the value that keeps their
material at a given step."""
import math


def share_of_time(h, tau):
    """The share of a gap a response of time constant `tau` closes in `h` (tau 0: all of it)."""
    return 1.0 if tau <= 0.0 else -math.expm1(-h / tau)


def share_of_rate(h, rate):
    """The share a relaxation at `rate` (1/s) removes in `h`."""
    return -math.expm1(-rate * h)


def time_of_share(share, dt):
    """The response time that closes `share` in one step of `dt` (share 1: 0)."""
    return 0.0 if share >= 1.0 else -dt / math.log1p(-share)


def rate_of_share(share, dt):
    """The rate that removes `share` in one step of `dt`."""
    return math.inf if share >= 1.0 else -math.log1p(-share) / dt


def steps(duration, dt):
    """A duration in steps of dt, as a float, snapped to a whole number within rounding."""
    n = duration / dt
    return float(round(n)) if abs(n - round(n)) < 1e-9 * max(1.0, n) else n


def retired_key(section, old, value, new, unit, converted, dt, source):
    """The SceneError for a per-step key: its replacement and the value that keeps the material at dt."""
    from .schema import SceneError
    return SceneError(f'{source}: {section}.{old}: counted per step, so the material changed with time.dt; '
                      f'it is now {section}.{new} ({unit}): {converted:.6g} keeps {old}: {value!r} at this '
                      f"scene's dt = {dt:g} s")
