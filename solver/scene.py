"""Load and validate a scene file (YAML) into a Scene.

A scene names its bodies, its time step and its effects, each effect's
parameters in a block under the effect's own name. Anything unknown, mistyped
or out of range is a SceneError that names the file, the key and the valid
choices."""
import os
from dataclasses import dataclass
from types import SimpleNamespace

from . import blend, materials, quality
from . import effects as effect_registry
from .keyframes.keyframe import CONTROL, KEYFRAME, Keyframe, KeyframeError, check_method
from .keyframes.keyframe import RETIRED as CONTROL_RETIRED
from .keyframes.keyframe import check as check_keyframe
from .health import GUARD
from .rates import retired_key
from .schema import Field, Params, SceneError, Section, check_field, check_section, read_yaml
from .surface.settings import CAMERA, SURFACE

_COMMON_BODY = {
    'shape': Field('choice', 'how the body is filled with particles', choices=('box', 'sphere', 'cylinder', 'mesh')),
    'center': Field('vec3', 'centre of the body (of its bounding box for a mesh), m', (0.0, 0.0, 0.0)),
    'velocity': Field('vec3', 'initial velocity of every particle, m/s', (0.0, 0.0, 0.0)),
    'material': Field('str or mapping', "the name of one of the scene's materials, or a material block inline (as in "
                      "materials); null: the scene's own (its density, alpha and effect blocks)", None,
                      nullable=True),
}
BODY_SHAPES = {
    'box': Section('a box filled on the lattice', {
        **_COMMON_BODY,
        'size': Field('vec3', 'edge lengths, m (round(size / spacing) particles per axis)', low=0.0, open_low=True),
    }),
    'sphere': Section('a ball filled on the lattice', {
        **_COMMON_BODY,
        'radius': Field('float', 'radius, m', low=0.0, open_low=True),
    }),
    'cylinder': Section('an upright cylinder (its axis along z) filled on the lattice', {
        **_COMMON_BODY,
        'radius': Field('float', 'radius, m', low=0.0, open_low=True),
        'height': Field('float', 'height along z, m', low=0.0, open_low=True),
    }),
    'mesh': Section('a watertight mesh file filled on the lattice', {
        **_COMMON_BODY,
        'mesh': Field('str', 'mesh file (STL, OBJ, PLY, GLB...), relative to the scene file'),
        'scale': Field('float', 'uniform scale applied to the mesh', 1.0, low=0.0, open_low=True),
    }),
}

SPAWN = Section('a body added to or removed from the run at a time (Simulation.add_body, remove_body)', {
    'time': Field('float', 'simulated time, s: done at the start of the first step at or after it', low=0.0),
    'body': Section('the body added: a mapping as in bodies[] (its shape and that shape\'s keys); give body or '
                    'remove', {}, optional=True),
    'remove': Field('int', 'the index of the body removed, among those the run has then (the scene\'s bodies, then '
                    'the added ones in order; later ones move down by one)', None, low=0, nullable=True),
})

TIME = Section('time stepping', {
    'dt': Field('float', 'time step, s', low=0.0, open_low=True, high=0.1, tested=(0.0005, 0.008)),
    'steps': Field('int', 'steps the runner takes when no --steps is given', 500, low=1),
    'cfl': Field('float', 'optional CFL cap: speeds are limited to cfl * spacing / dt (null: off)', None,
                 low=0.0, open_low=True, high=1.0, nullable=True),
    'substeps': Field('int', 'substeps inside each output step (time.adaptive, if given, may choose more)',
                      1, low=1, high=1024),
    'integrator': Field('choice', 'explicit: a substep adds up the effects\' velocity changes and moves once '
                        '(the reference); sweeps: a substep takes the shape-matching damping, the other effects\' '
                        'changes and the walls together in time.sweeps passes, which holds at long substeps',
                        'explicit', choices=('explicit', 'sweeps')),
    'sweeps': Field('int', 'with integrator sweeps: passes per substep (more: closer to the damping\'s exact '
                    'decay, each about a sixth of a substep\'s cost)', 4, low=1, high=64, tested=(1, 16)),
    'adaptive': Section('substeps inside each output step, chosen every step so that each limit below holds '
                        '(omit: one step of dt); the output rate stays 1 / dt', {
                            'cfl': Field('float', 'a particle moves at most this many spacings in a substep',
                                         0.4, low=0.0, open_low=True, high=1.0, tested=(0.1, 1.0)),
                            'force': Field('float', 'substep <= force * sqrt(spacing / largest acceleration) '
                                           '(null: off)', 0.25, low=0.0, open_low=True, high=1.0,
                                           nullable=True, tested=(0.1, 1.0)),
                            'sound': Field('float', 'with sph: substep <= sound * kernel support / sound_speed '
                                           '(null: off; integrator sweeps holds beyond it)', 0.4, low=0.0,
                                           open_low=True, high=1.0, nullable=True, tested=(0.1, 1.0)),
                            'max_substeps': Field('int', 'most substeps in one output step', 16, low=1, high=1024),
                        }, optional=True),
})

TOP = Section('a scene', {
    'name': Field('str', 'a short title, shown in summaries', 'scene'),
    'quality': Field('choice', 'a preset of the time keys and the control\'s gains from the cost and accuracy '
                     'frontier (docs/performance.md): fast, default (config/scenes/default.yaml\'s) or accurate '
                     '(the explicit reference); it fills in the time and control keys the scene leaves out, and '
                     'fast samples the bodies 2^(1/3) times coarser than spacing (null: the keys as given)', None, choices=tuple(quality.PRESETS), nullable=True),
    'spacing': Field('float', 'particle spacing d of the lattice, m', low=0.0, open_low=True,
                     tested=(0.006, 0.015)),
    'density': Field('float', 'rest density rho0, kg/m^3', 1000.0, low=0.0, open_low=True, tested=(500.0, 2000.0)),
    'alpha': Field('float', 'equation 1: v = alpha u_sph + (1 - alpha) v_shape_matching; '
                   'only with both sph and shape_matching', None, low=0.0, high=1.0, nullable=True,
                   tested=(0.0, 1.0)),
    'reorder_every': Field('int', 'sort particles by grid cell every this many steps (0: never)', 25, low=0,
                           tested=(0, 50)),
    'bodies': Field('list', 'the bodies, each a mapping with a shape and its keys', item=None),
    'time': TIME,
    'effects': Section('effect name -> its parameter block; only the named effects run'),
    'materials': Section('material name -> a material block (its keys below): a body names one in '
                         'bodies[].material; bodies without one are of the scene\'s own', optional=True),
    'keyframes': Field('list', 'meshes the body should take the shape of, and when', [], item=KEYFRAME),
    'spawns': Field('list', 'bodies added or removed while the run goes, in time order; beside keyframes only if '
                    'each gives its body (one without pairs every particle of the run)', [], item=SPAWN),
    'control': Section(CONTROL.doc, CONTROL.keys, optional=True),
    'guard': GUARD,
    'surface': SURFACE,
    'camera': CAMERA,
})


@dataclass(frozen=True)
class Scene:
    """A validated scene. `effects` maps effect name -> Params, in file order."""
    name: str
    spacing: float
    density: float
    alpha: float
    reorder_every: int
    bodies: list
    time: Params
    effects: dict
    source: str
    base_dir: str
    keyframes: list = ()  # of Keyframe, mesh paths resolved
    control: Params = None  # None: defaults, used once a keyframe is added
    guard: Params = None  # None: the health check's defaults
    surface: Params = None  # None: no surface is reconstructed (unless a camera needs one)
    camera: Params = None  # None: no depth camera
    quality: str = None  # the preset its time and control keys were filled from (None: as given)
    spawns: tuple = ()  # of Params (time, body or None, remove or None), in time order
    material: materials.Material = None  # the scene's own: its density, alpha and blended effects' blocks
    materials: dict = None  # name -> materials.Material, those its bodies may name


def check_body(data, source, where, scene=None):
    """A body block (box, sphere or mesh) checked; SceneError naming the key and the choices. `scene` (a Scene,
    or what has its material, materials and effects) resolves the body's material: body.material is a
    materials.Material, or None (the scene's own)."""
    if not isinstance(data, dict):
        raise SceneError(f'{source}: {where}: expected a mapping with a shape, got {data!r}')
    shape = check_field(data.get('shape'), _COMMON_BODY['shape'], source, f'{where}.shape')
    checked = check_section({k: v for k, v in data.items() if k != 'material'}, BODY_SHAPES[shape], source, where)
    if data.get('material') is not None:
        if scene is None:
            raise SceneError(f'{source}: {where}.material: a body outside a scene cannot name a material')
        checked['material'] = materials.of_body(data['material'], scene.materials, scene.material, scene.effects,
                                                source, f'{where}.material')
    return checked


def _check_spawns(data, source, scene):
    """The spawns, each with exactly one of body and remove, in time order (stable)."""
    if not isinstance(data, list):
        raise SceneError(f'{source}: spawns: expected a list of {{time, body}} or {{time, remove}}, got {data!r}')
    out = []
    for k, item in enumerate(data):
        where = f'spawns[{k}]'
        if not isinstance(item, dict):
            raise SceneError(f'{source}: {where}: expected a mapping with time and body (or remove), got {item!r}')
        rest = {key: v for key, v in item.items() if key != 'body'}
        checked = check_section(rest, SPAWN, source, where)
        if ('body' in item) == (checked.remove is not None):
            raise SceneError(f'{source}: {where}: give exactly one of body (a body to add) and remove (the index of '
                             'one to remove)')
        if 'body' in item:
            checked['body'] = check_body(item['body'], source, f'{where}.body', scene)
        out.append(checked)
    return tuple(sorted(out, key=lambda e: e.time))


def _check_retired(block, retired, section, dt, weight, source):
    """A per-step key of an earlier scene is an error naming its replacement and the value that keeps it."""
    for old, (new, unit, convert) in retired.items():
        if isinstance(block, dict) and old in block:
            value = block[old]
            try:
                converted = convert(block, dt, weight)
            except (TypeError, ValueError, ZeroDivisionError):  # not a number: say the key, not a value
                converted = float('nan')
            raise retired_key(section, old, value, new, unit, converted, dt, source)


def _weights(alpha, data, source):
    """The blend weights of the effects a scene names (before their blocks are checked), for the conversions."""
    names = [n for n in data if n in effect_registry.REGISTRY] if isinstance(data, dict) else []
    return blend.weights(alpha if isinstance(alpha, (int, float)) else None, effect_registry.classes(names, source))


def _check_effects(data, source, dt, alpha):
    if not isinstance(data, dict) or not data:
        raise SceneError(f"{source}: effects: expected a mapping of effect name -> parameters; "
                         f"valid effects: {', '.join(effect_registry.REGISTRY)}")
    checked = {}
    weights = _weights(alpha, data, source)
    for name, block in data.items():
        module = effect_registry.load(name, source)
        _check_retired(block, getattr(module, 'RETIRED', {}), f'effects.{name}', dt, weights.get(name, 1.0), source)
        checked[name] = check_section(block, module.PARAMS, source, f'effects.{name}')
        module.Effect.check(checked[name], source)
    return checked


def _check_keyframes(blocks, dt, source, base_dir):
    keyframes = []
    for k, block in enumerate(blocks):
        kf = Keyframe(id=block.id or f'keyframe-{k}', mesh=os.path.join(base_dir, block.mesh), step=block.step,
                      time=block.time, position=block.position, orientation=block.orientation,
                      scale=block.scale, fit_volume=block.fit_volume, method=block.method, body=block.body)
        try:
            check_keyframe(kf, 0.0, dt)
        except KeyframeError as exc:
            raise SceneError(f'{source}: keyframes[{k}]: {exc}') from None
        if not os.path.isfile(kf.mesh):
            raise SceneError(f'{source}: keyframes[{k}].mesh: {block.mesh!r} does not exist '
                             f'(looked for {kf.mesh}; paths are relative to the scene file)')
        if any(other.id == kf.id for other in keyframes):
            raise SceneError(f'{source}: keyframes[{k}].id: {kf.id!r} is used twice; ids must be unique')
        keyframes.append(kf)
    return keyframes


def _check_bodies(keyframes, bodies, source):
    """Each keyframe's body exists, and keyframes with a body and without one (every particle) are not mixed."""
    for k, kf in enumerate(keyframes):
        if kf.body is not None and kf.body >= len(bodies):
            raise SceneError(f'{source}: keyframes[{k}].body: {kf.body} is not a body here (0 to {len(bodies) - 1})')
    given = {kf.body is not None for kf in keyframes}
    if len(given) == 2:
        raise SceneError(f'{source}: keyframes: some give a body and some do not (those steer every particle, the '
                         'same ones): give every keyframe a body, or none')


def _check_methods(keyframes, control, classes, alpha, source):
    default = control.method if control is not None else CONTROL.keys['method'].default
    weights = blend.weights(alpha, classes)
    steerable = any(cls.steers_reference and weights[name] > 0.0 for name, cls in classes.items())
    for k, kf in enumerate(keyframes):
        try:
            check_method(kf.method or default, steerable)
        except KeyframeError as exc:
            raise SceneError(f'{source}: keyframes[{k}]: {exc}') from None


def scene_from_dict(data, source='<dict>', base_dir='.'):
    """Validate a scene given as a mapping (what the YAML file holds)."""
    if not isinstance(data, dict):
        raise SceneError(f'{source}: expected a mapping of scene keys, got {type(data).__name__}')
    top = dict(quality.apply(data, source))
    bodies = top.pop('bodies', None)
    effects = top.pop('effects', None)
    spawns = top.pop('spawns', [])
    named = top.pop('materials', None)
    unknown = [k for k in top if k not in TOP.keys]
    if unknown:
        raise SceneError(f"{source}: {unknown[0]}: unknown key; valid keys here: {', '.join(TOP.keys)}")
    if not isinstance(bodies, list) or not bodies:
        raise SceneError(f'{source}: bodies: expected a non-empty list of bodies, each with a shape '
                         f"({', '.join(BODY_SHAPES)})")
    plain = {k: v for k, v in TOP.keys.items() if k not in ('bodies', 'effects', 'spawns', 'materials')}
    dt = check_section(top.get('time'), TIME, source, 'time').dt
    _check_retired(top.get('control'), CONTROL_RETIRED, 'control', dt, 1.0, source)
    checked = check_section(top, Section(TOP.doc, plain), source, '')
    checked_effects = _check_effects(effects, source, checked.time.dt, checked.alpha)
    classes = effect_registry.classes(checked_effects, source)
    blend.check_scene(checked.alpha, classes, source)
    keyframes = _check_keyframes(checked.keyframes, checked.time.dt, source, base_dir)
    _check_methods(keyframes, checked.control, classes, checked.alpha, source)
    _check_bodies(keyframes, bodies, source)
    own = materials.of_scene(checked.density, checked.alpha, checked_effects, source)
    kinds = SimpleNamespace(material=own, effects=checked_effects,
                            materials=materials.check_all(named, own, checked_effects, source))
    spawns = _check_spawns(spawns, source, kinds)
    if spawns and any(kf.body is None for kf in keyframes):
        raise SceneError(f'{source}: spawns: a keyframe without a body pairs every particle of the run with its '
                         'shape, so bodies cannot be added or removed beside it: give each keyframe the body it '
                         'steers (keyframes[k].body), or drop the spawns')
    return Scene(
        name=checked.name, spacing=checked.spacing, density=checked.density, alpha=checked.alpha,
        reorder_every=checked.reorder_every,
        bodies=[check_body(b, source, f'bodies[{k}]', kinds) for k, b in enumerate(bodies)],
        time=checked.time, effects=checked_effects, source=source, base_dir=base_dir,
        keyframes=keyframes, control=checked.control, guard=checked.guard, surface=checked.surface,
        camera=checked.camera, quality=checked.quality, spawns=spawns, material=own, materials=kinds.materials,
    )


def load_scene(path, quality_preset=None):
    """Read and validate a scene file, at `quality_preset` in place of its own quality (None: its own)."""
    data = read_yaml(path, 'scene file', 'config/scenes/')
    if quality_preset is not None and isinstance(data, dict):
        data = {**data, 'quality': quality_preset}
    return scene_from_dict(data, source=path,
                           base_dir=os.path.dirname(os.path.abspath(path)))
