"""Bodies added to and removed from a running simulation (Simulation.add_body, remove_body; sim_node's
~/spawn). The run is built again from its scene with the bodies changed (the kernels are compiled already:
no mesh of a keyframe is filled, a body is sampled as at start), and every array a step keeps (the State's
declared ones: positions, velocities, the shape-matching history and rotations, the colliders' poses) is
carried over for the particles that stay, in their order, so that they go on as if nothing happened; a
new body starts at rest shape with its own velocity, its past (the lagged reference) its shape now.

A keyframe without a body pairs every particle of the run with its shape, so none may be scheduled while
bodies change; keyframes that address a body go on steering it (their controllers are carried over), and
those of a body removed or replaced are dropped with it. A body that would leave the walls or start inside a
collider is refused, nothing changed."""
from dataclasses import replace

import numpy as np

from . import materials


class SpawnError(ValueError):
    """A body that cannot be added or removed now: the reason and the way out."""


def _no_keyframes(sim, what):
    """SpawnError while keyframes without a body (every particle's) are scheduled."""
    control = sim.control
    if control is not None and control.busy():
        ids = sorted(control.schedule.ids())
        listed = ', '.join(repr(i) for i in ids[:5]) + (' ...' if len(ids) > 5 else '')
        raise SpawnError(f'{what}: keyframes without a body are scheduled ({listed}); each pairs every particle '
                         'of the run with its shape, so bodies cannot change under it: delete them first (a '
                         'DELETEALL keyframe marker), or send keyframes that name the body they steer')


def check_fits(sim, points, what):
    """SpawnError unless every point is inside the walls and none inside a collider where it is now."""
    walls = sim.effects.get('boundary')
    if walls is not None:
        from .effects.boundary import depth_behind
        behind = depth_behind(points, (walls.points, walls.normals))
        if behind.max() > 0.0:
            raise SpawnError(f'{what}: {int((behind > 0.0).sum())} of its {len(points)} particles are outside the '
                             f'walls (up to {behind.max():.3g} m); move it inside effects.boundary.box, or make it '
                             'smaller')
    colliders = sim.colliders
    if colliders is not None:
        for name, depth in colliders.depths_inside(points).items():
            if depth > 0.0:
                raise SpawnError(f'{what}: it overlaps collider {name!r} (a particle {depth:.3g} m inside it); '
                                 'move it clear of the colliders')


def _model(old, scene, stays, labels, which, points, body):
    """The Model of old's particles `stays` (step-0 indices, in that order; `which`: their bodies renumbered
    from 0, of `labels` in all) and the new `points` of `body` after them, with the initial velocities: nothing
    sampled again."""
    from .model import REAL, Model, masses
    new = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=np.float64)
    count = len(stays) + len(new)
    which = np.concatenate([which, np.full(len(new), len(labels))]).astype(np.int32)
    mass, material, kinds = masses(scene, scene.bodies, which)
    rest = np.ascontiguousarray(np.concatenate([old.model.rest_positions[stays], new]), dtype=REAL)
    model = Model(spacing=old.model.spacing, rest_density=scene.density, mass=mass, rest_positions=rest,
                  body=which, ids=np.arange(count, dtype=np.int64), source=old.model.source,
                  base_dir=old.model.base_dir, material=material, materials=kinds)
    velocities = np.zeros((count, 3), dtype=REAL)
    if body is not None:
        velocities[len(stays):] = body.velocity
    return model, velocities


def rebuilt(sim, bodies, keep, points=None, body=None):
    """A Simulation of sim's scene with `bodies`, carrying sim's state over for the particles where `keep`
    (a mask over sim's current slots) holds: they are the first ones, in their order, then `points` (the
    particles of `body`, the last of `bodies`, if given). Every body kept must be in `bodies` in its order."""
    old = sim
    slots = np.flatnonzero(keep)
    stays = np.sort(old.state.ids[slots])  # step-0 indices of the particles that stay, in step-0 order
    labels, which = np.unique(old.model.body[stays], return_inverse=True)  # the old index of each body kept
    scene = replace(old.scene, bodies=list(bodies), keyframes=[])
    new = type(old)(scene, old.progress, _model(old, materials.single(scene), stays, labels, which, points, body))
    kept = len(slots)
    for name, target in new.state.kept.items():
        source = old.state.kept.get(name)
        if source is None:
            continue
        if target.axis is None:
            if source.array.shape == target.array.shape:
                target.array[...] = source.array
            continue
        index = [slice(None)] * target.array.ndim
        index[target.axis] = slice(0, kept)
        target.array[tuple(index)] = np.take(source.array, slots, axis=source.axis)
    rank = np.full(old.model.count, -1, dtype=np.int64)
    rank[stays] = np.arange(kept)  # a particle's step-0 index among those that stay: its index in the new model
    state = new.state
    state.ids[:kept] = rank[old.state.ids[slots]]
    state.mass[...] = new.model.mass[state.ids]
    state.body[...] = new.model.body[state.ids]
    state.material[...] = new.model.material[state.ids]
    state.step, state.time = old.state.step, old.state.time
    same = [m.name for m in old.model.materials] == [m.name for m in new.model.materials]
    for name, effect in new.effects.items():
        if name in old.effects:  # a body of another material may bring an effect the run did not have
            built = getattr(effect, 'weight', None)
            effect.carry(old.effects[name])
            if not same and built is not None:
                effect.weight = built  # other materials: their blend, not the old run's (a live alpha's)
        effect.state_changed()
    new.stop_on_keyframe_failure = old.stop_on_keyframe_failure
    new.control_pairing(old._pairing)
    if old.steering is not None:
        from .keyframes.steering import carry
        carry(old, new, {int(k): j for j, k in enumerate(labels)}, slots, rank)
    new._start, new._cfl_over, new._next_spawn = old._start, old._cfl_over, old._next_spawn
    new.material_names = old.material_names  # the frames' labels keep their meaning
    new._labels = materials.labels(new.material_names, new.model.materials)
    new.seconds = {**new.seconds, **old.seconds}
    return new


def add_body(sim, body, points=None, instead=None):
    """sim rebuilt with `body` (a checked body block, solver.scene.check_body) added last, its particles
    `points` (None: sampled here), in place of body `instead` if given (that one removed in the same
    rebuild); SpawnError if it cannot be, sim unchanged."""
    what = f'body {len(sim.scene.bodies)} ({body.shape})'
    _no_keyframes(sim, what)
    if instead is not None:
        _check_index(sim, instead)
    if points is None:
        from .bodies import sample
        points = sample(body, sim.model.spacing, sim.scene.base_dir, sim.scene.source)
    check_fits(sim, points, what)
    bodies = [b for k, b in enumerate(sim.scene.bodies) if k != instead] + [body]
    return rebuilt(sim, bodies, sim.state.body != (-1 if instead is None else instead), points, body)


def _check_index(sim, index):
    count = len(sim.scene.bodies)
    if not 0 <= index < count:
        raise SpawnError(f'no body {index}: the run has bodies 0 to {count - 1}')


def remove_body(sim, index):
    """sim rebuilt without body `index` (the bodies after it move down by one); SpawnError if it cannot be."""
    _check_index(sim, index)
    if len(sim.scene.bodies) == 1:
        raise SpawnError(f'body {index} is the run\'s only one; a run needs a body (add another first)')
    _no_keyframes(sim, f'body {index}')
    bodies = [b for k, b in enumerate(sim.scene.bodies) if k != index]
    return rebuilt(sim, bodies, sim.state.body != index)
