"""Equation 1's blend, v = alpha u + (1 - alpha) v_sm, and its checks, in one place.

An effect takes part through its class's `blend` role: VISCOUS (u, weight
alpha) or ELASTIC (v_sm, weight 1 - alpha). Every other effect has weight 1
(gravity acts in both u and v_sm). An effect whose weight is 0 is never
built, so alpha can change while running only when both were built."""
VISCOUS, ELASTIC = 'viscous', 'elastic'


def roles(classes):
    """role -> effect name, for the effects (name -> Effect class) that take part in the blend."""
    return {cls.blend: name for name, cls in classes.items() if cls.blend is not None}


def check_scene(alpha, classes, source, what='scene'):
    """alpha is given exactly when the scene (or a material: `what`) has both blended effects (SceneError
    otherwise)."""
    from .schema import SceneError
    found = roles(classes)
    both = VISCOUS in found and ELASTIC in found
    if both and alpha is None:
        raise SceneError(f'{source}: alpha: missing; a {what} with both {found[VISCOUS]} and {found[ELASTIC]} '
                         'needs alpha in [0, 1] (1 = fluid, 0 = elastic)')
    if not both and alpha is not None:
        raise SceneError(f'{source}: alpha: blends a viscous effect (sph) with an elastic one (shape_matching), '
                         f'equation 1, but the {what} does not run both; remove alpha or add the missing effect')


def weights(alpha, classes):
    """Effect name -> its weight in the velocity update."""
    out = {name: 1.0 for name in classes}
    if alpha is not None:
        for role, name in roles(classes).items():
            out[name] = alpha if role == VISCOUS else 1.0 - alpha
    return out


def check_alpha(alpha, effects):
    """ValueError unless alpha may be set on these built effects (None: back to the scene's blend)."""
    if alpha is None:
        return
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f'alpha must be in [0, 1], got {alpha}')
    found = roles({name: type(effect) for name, effect in effects.items()})
    if VISCOUS not in found or ELASTIC not in found:
        raise ValueError('alpha can change only in a scene that runs both a viscous (sph) and an elastic '
                         '(shape_matching) effect; an effect with weight 0 at the start was never built')


def set_alpha(alpha, effects, scene_alpha):
    """Set the blended effects' weights for alpha (None: the scene's alpha)."""
    check_alpha(alpha, effects)
    chosen = scene_alpha if alpha is None else alpha
    for name, weight in weights(chosen, {n: type(e) for n, e in effects.items()}).items():
        if effects[name].blend is not None:
            effects[name].weight = weight


def blended_weights(effects):
    """The weights in force of the blended effects: name -> weight."""
    return {name: effect.weight for name, effect in effects.items() if effect.blend is not None}
