"""The effects a scene may name, one module each, imported only when named.

Each module defines PARAMS (the schema of its block in the scene file) and
Effect, a thin class over private @njit kernels with the hooks of
base.EffectBase (its stage, its role in equation 1's blend, its kept state,
its stable substep, its bounds ...). ``Effect(params, model, weight, dt)``
(dt: the output step) allocates its scratch once. RETIRED, if defined, maps
per-step keys of earlier scenes to (new key, unit, value at dt). A new effect is a module and a line in REGISTRY
(or ``register(name, module)`` from outside the package).
"""
import importlib

from ..schema import SceneError

REGISTRY = {
    'gravity': 'solver.effects.gravity',
    'sph': 'solver.effects.sph',
    'shape_matching': 'solver.effects.shape_matching',
    'boundary': 'solver.effects.boundary',
    'colliders': 'solver.effects.colliders',
}


def register(name, module):
    """Make effect `name` available to scenes: `module` (a module object or its import path) defines
    PARAMS and Effect."""
    if name in REGISTRY:
        raise ValueError(f'effect {name!r} is registered already')
    if not isinstance(module, str) and not (hasattr(module, 'PARAMS') and hasattr(module, 'Effect')):
        raise ValueError(f'effect {name!r}: its module must define PARAMS and Effect')
    REGISTRY[name] = module


def load(name, source='<scene>'):
    """The module of effect `name`; an unknown name is an error listing the valid ones."""
    if name not in REGISTRY:
        raise SceneError(f"{source}: effects.{name}: unknown effect; valid effects: {', '.join(REGISTRY)}")
    module = REGISTRY[name]
    return importlib.import_module(module) if isinstance(module, str) else module


def classes(names, source='<scene>'):
    """Effect name -> its Effect class, for the effects a scene names."""
    return {name: load(name, source).Effect for name in names}
