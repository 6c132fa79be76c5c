"""The defaults every effect shares, so that an effect states only what it does."""


class EffectBase:
    stage = 'velocity'          # or 'collision'
    needs_neighbors = False     # reads the step's shared NeighborGrid (then defines `support`)

    def particle_arrays(self):
        """(array, particle axis) pairs that must follow the particles when they are reordered."""
        return []

    def reordered(self):
        """Called after the particles were reordered."""

    def fields(self):
        """Per-particle outputs for the Frame: name -> (N,) array."""
        return {}

    def save(self):
        """Keep what a step changes besides x and v, so that a failed step can be redone."""

    def restore(self):
        """Go back to what save() kept."""
