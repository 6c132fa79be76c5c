"""Quality presets: one scene key (`quality: fast | default | accurate`) that moves a scene along the cost
and accuracy frontier measured in docs/performance.md, so that a user need not know substeps, sweeps and
the adaptive limits. A preset fills in the time and control keys the scene leaves out (a key the scene
spells wins), and `fast` samples the bodies coarser than the scene's spacing (its one relative key). The
control's gains go with the integrator: a substep of the large-step one corrects more of the error at once,
so at two substeps it pulls harder to arrive and hold as the explicit reference does."""
import copy

from .schema import SceneError

_DEFAULT = {'time': {'integrator': 'sweeps', 'substeps': 2, 'sweeps': 4,
                     'adaptive': {'cfl': 1.0, 'force': None, 'sound': None}},
            'control': {'pose_time': 0.017, 'shape_time': 0.0058}}
PRESETS = {
    # half the particles (the spacing 2^(1/3) times the scene's), the default's stepping: no time setting at
    # the same particles is 1.5 times cheaper (docs/performance.md: one substep and two sweeps 1.2 times
    # cheaper, the settle 25% off); half the particles is about twice as cheap, the squash 18% off
    'fast': {**_DEFAULT, 'spacing_scale': 2.0 ** (1.0 / 3.0)},
    # config/scenes/default.yaml's: two substeps of the large-step integrator, more while a particle would
    # move over a spacing in one
    'default': _DEFAULT,
    # the explicit reference, substeps chosen by the sound, CFL and force limits (about ten per 1/60 s)
    'accurate': {'time': {'integrator': 'explicit', 'substeps': 1, 'adaptive': {'max_substeps': 64}},
                 'control': {'pose_time': 0.0189824, 'shape_time': 0.01}},
}


def _fill(block, preset):
    """`block` (a mapping or None) with the preset's keys it lacks, nested mappings filled key by key."""
    out = dict(block or {})
    for key, value in preset.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _fill(out[key], value)
        elif key not in out:
            out[key] = copy.deepcopy(value)
    return out


def apply(data, source='<dict>'):
    """The scene mapping `data` with its `quality` preset's keys filled in (the key itself kept, so that the
    scene says which preset it ran at: apply it once, as scene_from_dict does); `data` unchanged without one.
    SceneError for an unknown preset, or a scene whose own time.integrator is not its preset's (the preset's
    substeps and limits are for that one)."""
    quality = data.get('quality') if isinstance(data, dict) else None
    if quality is None:
        return data
    if quality not in PRESETS:
        raise SceneError(f"{source}: quality: {quality!r} is not one of: {', '.join(PRESETS)} "
                         '(or leave it out: the time keys as the scene gives them)')
    preset = PRESETS[quality]
    time = data.get('time')
    own = time.get('integrator') if isinstance(time, dict) else None
    if own is not None and own != preset['time']['integrator']:
        raise SceneError(f"{source}: quality: {quality} steps with time.integrator {preset['time']['integrator']}, "
                         f'but the scene sets time.integrator: {own}; remove one of the two')
    out = dict(data)
    for section in ('time', 'control'):
        if data.get(section) is None or isinstance(data[section], dict):  # else: validation names it
            out[section] = _fill(data.get(section), preset[section])
    spacing = data.get('spacing')
    if 'spacing_scale' in preset and isinstance(spacing, (int, float)) and not isinstance(spacing, bool):
        out['spacing'] = spacing * preset['spacing_scale']
    return out
