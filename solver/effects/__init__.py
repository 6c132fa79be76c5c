"""The effects a scene may name, one module each, imported only when named.

Each module defines PARAMS (the schema of its block in the scene file) and
Effect, a thin class over private @njit kernels (defaults in base.EffectBase):

- ``Effect(params, model, weight)`` allocates its scratch once;
- ``stage`` is 'velocity' (adds ``weight`` times its velocity change to dv in
  ``add_velocity(ctx, dv)``) or 'collision' (``collide(ctx)`` fixes x and v
  after integration);
- ``needs_neighbors`` says whether it reads the step's shared NeighborGrid;
- ``particle_arrays()`` lists (array, axis) pairs that follow the particles
  when they are reordered; ``fields()`` names per-particle outputs for the Frame.
"""
import importlib

from ..schema import SceneError

REGISTRY = {
    'gravity': 'solver.effects.gravity',
    'sph': 'solver.effects.sph',
    'shape_matching': 'solver.effects.shape_matching',
    'boundary': 'solver.effects.boundary',
}


def load(name, source='<scene>'):
    """The module of effect `name`; an unknown name is an error listing the valid ones."""
    if name not in REGISTRY:
        raise SceneError(f"{source}: effects.{name}: unknown effect; valid effects: {', '.join(REGISTRY)}")
    return importlib.import_module(REGISTRY[name])
