"""A material per body: its density, its blend alpha and its own keys of the blended effects (issue 43).

A scene's `materials` maps names to blocks; a body names one (`material: firm`) or gives one inline, and a
body without one is of the scene's own material (the scene's density, alpha and effect blocks). A material
may leave out a blended effect (`shape_matching: false`: a fluid; `sph: false`: a body no other presses
on), so each body runs only the effects it calls for, and the scene's effects are those some body runs.

Only the keys that a particle can hold for itself are per material (PER_MATERIAL): the kernel support, the
cluster radius, the lag and the refresh are the scene's, since one neighbour grid, one cluster table and
one lagged history serve every particle. A run whose bodies all share one material is the run of that
material as the scene's (`single`): the same code, frames bit-identical to a scene without materials.
Materials are told apart by name: two alike in every key but their names are two, whose bodies never merge."""
from dataclasses import dataclass, replace

import numpy as np

from . import blend
from . import effects as effect_registry
from .schema import Field, SceneError, Section, check_field, check_section

PER_MATERIAL = {'sph': ('sound_speed', 'viscosity_rate'), 'shape_matching': ('response_time', 'damping_time')}
SCENE = 'scene'  # the name of the scene's own material

MATERIAL = Section("a material a body may name (bodies[].material), beside the scene's own", {
    'density': Field('float', "rest density rho0, kg/m^3 (null: the scene's)", None, low=0.0, open_low=True,
                     nullable=True),
    'alpha': Field('float', "equation 1's alpha of its bodies, with both sph and shape_matching (null: the "
                   "scene's)", None, low=0.0, high=1.0, nullable=True),
    'sph': Field('false or mapping', 'false: its bodies leave sph out (no pressure or viscosity on or from '
                 "them); or a mapping of its own sound_speed and viscosity_rate (the rest: effects.sph's)", None,
                 nullable=True),
    'shape_matching': Field('false or mapping', 'false: its bodies leave shape matching out (a fluid); or a '
                            'mapping of its own response_time and damping_time (the rest: '
                            "effects.shape_matching's)", None, nullable=True),
    'merges_with': Field('list of names', 'the materials (or scene, the scene\'s own) whose bodies its bodies merge '
                         'with, shape-matching clusters spanning the two (each particle pulled by its own '
                         'material\'s keys); either side naming the other is enough; by default bodies of two '
                         'materials never merge', []),
})


@dataclass(frozen=True)
class Material:
    """A resolved material: `effects` maps each blended effect its bodies run to its full block (the scene's
    keys with the material's own), `weights` each to its weight in equation 1."""
    name: str
    density: float
    alpha: object
    effects: dict
    weights: dict
    merges_with: tuple = ()

    def merges(self, other):
        """Clusters may span a body of this material and one of `other`."""
        return self.name == other.name or other.name in self.merges_with or self.name in other.merges_with


def _blended(effects):
    return {name: block for name, block in effects.items() if name in PER_MATERIAL}


def _make(name, density, alpha, effects, source, where, merges_with=()):
    classes = effect_registry.classes(effects, source)
    blend.check_scene(alpha, classes, f'{source}: {where}', 'material')
    return Material(name, density, alpha, effects, blend.weights(alpha, classes), tuple(merges_with))


def of_scene(density, alpha, effects, source):
    """The scene's own material."""
    return _make(SCENE, density, alpha, _blended(effects), source, 'materials')


def _effect_block(name, value, scene_effects, source, where):
    """A material's block of a blended effect: the scene's, with the material's own keys (None: left out)."""
    if value is False:
        return None
    if name not in scene_effects:
        raise SceneError(f'{source}: {where}: the scene does not run {name}; add effects.{name} (its keys shared '
                         'by every material are there), or drop this block')
    if value is None or value is True:
        return scene_effects[name]
    if not isinstance(value, dict):
        raise SceneError(f'{source}: {where}: expected false (leave {name} out) or a mapping of '
                         f"{', '.join(PER_MATERIAL[name])}, got {value!r}")
    module = effect_registry.load(name, source)
    own = {}
    for key, item in value.items():
        if key not in PER_MATERIAL[name]:
            shared = key in module.PARAMS.keys
            raise SceneError(f'{source}: {where}.{key}: ' + (
                f'is the scene\'s for every material (one grid, one cluster table and one lagged history serve '
                f'every particle): set effects.{name}.{key}' if shared else 'unknown key') +
                f"; valid keys here: {', '.join(PER_MATERIAL[name])}")
        own[key] = check_field(item, module.PARAMS.keys[key], source, f'{where}.{key}')
    return type(scene_effects[name])({**scene_effects[name], **own})


def check(block, name, scene_material, scene_effects, source, where):
    """A material block (a mapping) checked and resolved against the scene's own material."""
    if not isinstance(block, dict):
        raise SceneError(f'{source}: {where}: expected a mapping of {", ".join(MATERIAL.keys)}, got {block!r}')
    plain = check_section({k: v for k, v in block.items() if k not in PER_MATERIAL and k != 'merges_with'}, MATERIAL,
                          source, where)
    effects = {}
    for effect in scene_effects:
        if effect not in PER_MATERIAL:
            continue
        resolved = _effect_block(effect, block.get(effect), scene_effects, source, f'{where}.{effect}')
        if resolved is not None:
            effects[effect] = resolved
    for effect in PER_MATERIAL:
        if effect not in scene_effects and block.get(effect) not in (None, False):
            _effect_block(effect, block[effect], scene_effects, source, f'{where}.{effect}')
    alpha = plain.alpha if plain.alpha is not None or len(effects) < 2 else scene_material.alpha
    density = scene_material.density if plain.density is None else plain.density
    merges = block.get('merges_with', [])
    if not isinstance(merges, list) or not all(isinstance(m, str) for m in merges):
        raise SceneError(f'{source}: {where}.merges_with: expected a list of material names, got {merges!r}')
    return _make(name, density, alpha, effects, source, where, merges)


def check_all(data, scene_material, scene_effects, source):
    """The scene's `materials` mapping: name -> Material."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise SceneError(f'{source}: materials: expected a mapping of name -> material block, got {data!r}')
    out = {}
    for name, block in data.items():
        if not isinstance(name, str) or not name or name == SCENE:
            raise SceneError(f'{source}: materials: {name!r} cannot name a material (a non-empty string, not '
                             f'{SCENE!r}: the scene\'s own)')
        out[name] = check(block, name, scene_material, scene_effects, source, f'materials.{name}')
    for name, m in out.items():
        _check_merges(m, out, source, f'materials.{name}')
    return out


def of_body(value, named, scene_material, scene_effects, source, where):
    """A body's `material` key: a name in `named` (scene: the scene's own, None) or an inline block."""
    named = named or {}
    if value == SCENE:
        return None
    if isinstance(value, str):
        if value not in named:
            raise SceneError(f'{source}: {where}: {value!r} is not a material of this scene; its materials: '
                             f"{', '.join([SCENE, *named])}")
        return named[value]
    if not isinstance(value, dict):
        raise SceneError(f'{source}: {where}: expected the name of a material ({", ".join([SCENE, *named])}) or '
                         f'a material block (a mapping of {", ".join(MATERIAL.keys)}), got {value!r}')
    inline = check(value, where, scene_material, scene_effects, source, where)
    _check_merges(inline, named, source, where)
    return inline


def _check_merges(material, named, source, where):
    for other in material.merges_with:
        if other not in named and other != SCENE:
            raise SceneError(f'{source}: {where}.merges_with: {other!r} is not a material of this scene; its '
                             f"materials: {', '.join([SCENE, *named])}")


def of_bodies(scene, bodies):
    """The distinct materials of `bodies` (of `scene`), by name (two named alike are two: they do not merge),
    first seen first, and each body's index among them."""
    kinds, index = [], []
    for body in bodies:
        m = body.get('material') or scene.material
        found = next((k for k, known in enumerate(kinds) if known.name == m.name), None)
        if found is None:
            kinds.append(m)
            found = len(kinds) - 1
        index.append(found)
    return tuple(kinds), index


def single(scene):
    """The scene to build from: with one material among its bodies, the scene of that material as its own
    (density, alpha, its blended effects, the others the scene's), so the run is today's; else `scene`."""
    if scene.material is None or all(body.get('material') is None for body in scene.bodies):
        return scene
    kinds, _ = of_bodies(scene, scene.bodies)
    if len(kinds) > 1:
        return scene
    m = kinds[0]
    if m is scene.material:
        return scene
    effects = {name: m.effects[name] if name in PER_MATERIAL else block for name, block in scene.effects.items()
               if name not in PER_MATERIAL or name in m.effects}
    return replace(scene, density=m.density, alpha=m.alpha, effects=effects, material=m)


def weights(scene, kinds, classes):
    """Effect name -> the weight it is built with (0: not built): equation 1's with one material (`kinds`: the
    distinct materials of the run, of_bodies'); with several, the largest any material gives it, and sph is
    built wherever two materials run it, even at weight 0 within each: a pair of two materials is pressed at
    full weight. Each effect then takes its materials' own weights."""
    out = blend.weights(scene.alpha, classes)
    if len(kinds) > 1:
        for name in PER_MATERIAL:
            if name in out:
                out[name] = max(m.weights.get(name, 0.0) for m in kinds)
        if 'sph' in out and sum('sph' in m.effects for m in kinds) > 1:
            out['sph'] = max(out['sph'], 1.0)
    return out


def labels(names, kinds):
    """Each of the run's distinct materials (`kinds`, the Model's) as its index in `names`, the run's list of
    material names, which it extends with any it lacks (an inline one, a spawned body's): the values of the
    frames' `material` field, the same for a material however bodies come and go."""
    out = []
    for m in kinds or ():
        if m.name not in names:
            names.append(m.name)
        out.append(names.index(m.name))
    return np.array(out or [0], dtype=np.uint32)


def names(scene):
    """The material names a run starts with: the scene's own, then its materials in file order."""
    return [SCENE, *(scene.materials or {})]
