"""What leaves the solver each step, and the only thing that does."""
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One step's output, particles in their step-0 order (so index i is always
    the same particle). Arrays are float32 copies the caller may keep."""
    step: int
    time: float
    positions: np.ndarray   # (N, 3)
    velocities: np.ndarray  # (N, 3)
    fields: dict = field(default_factory=dict)  # name -> (N,) or (N, 3) per-particle values
    metrics: dict = field(default_factory=dict)  # keyframe error: keyframe, rms, rms_spacings, chamfer, ...

    @property
    def count(self):
        return self.positions.shape[0]

    def is_finite(self):
        return bool(np.isfinite(self.positions).all() and np.isfinite(self.velocities).all())
