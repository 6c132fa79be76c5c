"""Per-material tables for the kernels of a run with several materials (solver/materials.py).

A particle's keys are looked up through its material index (State.material) in arrays of one entry per
material, a few bytes the kernels keep in cache, rather than copied per particle and reordered with them."""
import numpy as np


class PhaseTables:
    """For one effect: per material, whether its bodies run it (`joined`), its weight in equation 1, its rest
    density, and any key of its block (`column`)."""

    def __init__(self, materials, effect):
        self.blocks = [m.effects.get(effect) for m in materials]
        self.joined = np.array([b is not None for b in self.blocks], dtype=np.bool_)
        self.weight = np.array([m.weights.get(effect, 0.0) for m in materials], dtype=np.float64)
        self.rho0 = np.array([m.density for m in materials], dtype=np.float64)

    def merges(self, materials):
        """merges[a, b]: a cluster of material a may hold particles of b (both run the effect, and they are one
        material or one names the other in merges_with)."""
        return np.array([[a.merges(b) and self.joined[i] and self.joined[k] for k, b in enumerate(materials)]
                         for i, a in enumerate(materials)], dtype=np.bool_)

    def column(self, key):
        """The key's value for each material (0 where the effect is left out)."""
        return np.array([0.0 if b is None else b[key] for b in self.blocks], dtype=np.float64)

    @staticmethod
    def fill(out, values, rule):
        """out[k] = rule(values[k]) for each material, in place (per substep: no array allocated)."""
        for k in range(len(values)):
            out[k] = rule(values[k])
        return out
