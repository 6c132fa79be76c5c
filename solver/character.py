"""How much of the slime's look a controlled run keeps, measured on its motion against the uncontrolled run.

`character_kept` (the controller's) compares accelerations inside the steered
steps and counts a moved reference as physics. These compare what a viewer
sees, step by step, with the same scene under method `none`:

- internal speed: the rms speed of the particles relative to the body's rigid
  motion (translation and rotation), sqrt(2 K_internal / M): the flowing,
  squashing and wobbling, without the body's flight;
- motion_kept: the overlap of the two internal-speed histories up to the last
  keyframe, sum min / sum max: 1 when the controlled body moves inside as
  much as the free one at every step, lower when the control stills it (or
  stirs it more);
- squash and spring_back of the first impact: how far the body's height
  drops within IMPACT_WINDOW of touching the floor, and how much of that it
  regains by the window's end;
- jiggle: the mean internal speed in JIGGLE_WINDOW after the last keyframe
  over the uncontrolled body's in the same window (what the hold leaves to
  wobble)."""
import numpy as np

IMPACT_WINDOW = 0.15  # s after the first contact
JIGGLE_WINDOW = 0.3   # s after the last keyframe


def internal_speed(mass, x, v):
    """rms speed relative to the best rigid motion (mean velocity plus angular velocity I^-1 L), m/s."""
    m = mass.astype(np.float64)
    x, v = x.astype(np.float64), v.astype(np.float64)
    total = m.sum()
    r = x - (m[:, None] * x).sum(axis=0) / total
    w = v - (m[:, None] * v).sum(axis=0) / total
    ang = (m[:, None] * np.cross(r, w)).sum(axis=0)
    second = np.einsum('i,ij,ik->jk', m, r, r)
    inertia = np.trace(second) * np.eye(3) - second
    omega = np.linalg.lstsq(inertia, ang, rcond=None)[0]
    internal = w - np.cross(omega, r)
    return float(np.sqrt((m * (internal ** 2).sum(axis=1)).sum() / total))


def motion_kept(speed, free):
    """sum min / sum max of two internal-speed histories (same steps); 1 if both never move."""
    speed, free = np.asarray(speed), np.asarray(free)
    most = np.maximum(speed, free).sum()
    return float(np.minimum(speed, free).sum() / most) if most > 0 else 1.0


def impact(heights, lowest, spacing, dt):
    """(squash, spring_back) of the first impact: heights and lowest particle z per step. squash = 1 -
    least height / height at contact within IMPACT_WINDOW; spring_back = the share of that drop regained by
    the window's end. (0, 0) if the body never touches (lowest under one spacing above the lowest seen)."""
    heights, lowest = np.asarray(heights), np.asarray(lowest)
    touching = np.flatnonzero(lowest < lowest.min() + spacing)
    if touching.size == 0 or touching[0] == 0:
        return 0.0, 0.0
    start = touching[0]
    window = heights[start:start + max(1, int(round(IMPACT_WINDOW / dt))) + 1]
    drop = window[0] - window.min()
    if drop <= 0.0:
        return 0.0, 0.0
    return float(drop / window[0]), float((window[-1] - window.min()) / drop)


def jiggle(speed, free, after_step, dt):
    """Mean internal speed in JIGGLE_WINDOW after step index `after_step`, over the free run's there."""
    stop = after_step + 1 + int(round(JIGGLE_WINDOW / dt))
    mine, theirs = np.mean(speed[after_step + 1:stop]), np.mean(free[after_step + 1:stop])
    return float(mine / theirs) if theirs > 0 else float('nan')
