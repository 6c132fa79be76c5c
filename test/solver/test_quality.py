"""The quality presets (solver/quality.py): a preset fills in the time and control keys a scene leaves out,
a key the scene spells wins, and a wrong preset or a clash with the scene's integrator is a clear error."""
import subprocess

import pytest
import yaml

from solver.quality import PRESETS
from solver.scene import load_scene, scene_from_dict
from solver.schema import SceneError

DEFAULT = 'config/scenes/default.yaml'


def ball(**top):
    return {'spacing': 0.02, 'alpha': 0.5, 'bodies': [{'shape': 'sphere', 'radius': 0.05}],
            'effects': {'gravity': {}, 'sph': {}, 'shape_matching': {}}, **top}


def test_the_default_scene_at_its_preset_is_the_scene_as_spelt_out_before_presets(tmp_path):
    """config/scenes/default.yaml names `quality: default` in place of its time and control keys: it loads to
    the scene it was when it spelt them (in the parent of the commit that added the presets), key for key."""
    old = subprocess.run(['git', 'log', '--diff-filter=A', '--format=%H', '--', 'solver/quality.py'],
                         capture_output=True, text=True).stdout.split()
    if not old:
        pytest.skip('not in a git clone with the presets committed')
    text = subprocess.run(['git', 'show', f'{old[0]}~1:{DEFAULT}'], capture_output=True, text=True,
                          check=True).stdout
    spelt = yaml.safe_load(text)
    assert 'quality' not in spelt and spelt['time']['integrator'] == 'sweeps'
    now = load_scene(DEFAULT)
    before = scene_from_dict(spelt, source='<before>', base_dir='config/scenes')
    assert now.quality == 'default' and before.quality is None
    assert now.time == before.time and now.control == before.control and now.effects == before.effects


@pytest.mark.parametrize('name', list(PRESETS))
def test_a_preset_fills_the_keys_a_scene_leaves_out(name):
    scene = scene_from_dict(ball(quality=name, time={'dt': 0.01}))
    preset = PRESETS[name]
    for key, value in preset['time'].items():
        if isinstance(value, dict):
            assert {k: scene.time[key][k] for k in value} == value
        else:
            assert scene.time[key] == value
    assert scene.time.dt == 0.01 and scene.quality == name
    assert scene.spacing == pytest.approx(0.02 * preset.get('spacing_scale', 1.0), rel=1e-12)
    assert {k: scene.control[k] for k in preset['control']} == preset['control']


def test_the_scenes_own_keys_win_over_its_preset_nested_ones_key_by_key():
    scene = scene_from_dict(ball(quality='fast', time={'dt': 0.01, 'substeps': 3, 'adaptive': {'max_substeps': 5}},
                                 control={'shape_time': 0.02}))
    assert scene.time.substeps == 3 and scene.time.sweeps == PRESETS['fast']['time']['sweeps']
    assert scene.time.adaptive.max_substeps == 5 and scene.time.adaptive.cfl == PRESETS['fast']['time']['adaptive']['cfl']
    assert scene.control.shape_time == 0.02 and scene.control.pose_time == PRESETS['fast']['control']['pose_time']


def test_no_preset_leaves_the_schema_defaults():
    scene = scene_from_dict(ball(time={'dt': 0.01}))
    assert scene.quality is None and scene.time.integrator == 'explicit' and scene.time.adaptive is None
    assert scene.control is None


@pytest.mark.parametrize('top, words', [
    ({'quality': 'best'}, ["quality: 'best' is not one of: fast, default, accurate", 'leave it out']),
    ({'quality': 'accurate', 'time': {'dt': 0.01, 'integrator': 'sweeps'}},
     ['quality: accurate steps with time.integrator explicit', 'time.integrator: sweeps', 'remove one']),
    ({'quality': 'fast', 'time': {'dt': 0.01, 'integrator': 'explicit'}}, ['quality: fast', 'explicit', 'remove one']),
])
def test_an_unknown_preset_or_a_clash_with_the_scenes_integrator_is_a_clear_error(top, words):
    data = ball(**{'time': {'dt': 0.01}, **top})
    with pytest.raises(SceneError) as exc:
        scene_from_dict(data, source='s.yaml')
    assert str(exc.value).startswith('s.yaml: ') and all(w in str(exc.value) for w in words), str(exc.value)


def test_a_preset_given_at_load_replaces_the_scenes_own():
    scene = load_scene(DEFAULT, 'accurate')
    assert scene.quality == 'accurate' and scene.time.integrator == 'explicit'
    assert scene.time.adaptive.max_substeps == 64 and scene.time.adaptive.sound == 0.4
    assert scene.control.pose_time == PRESETS['accurate']['control']['pose_time']
    assert scene.control.liveliness == 0.5  # the scene's own control keys stay
    fast, default = load_scene(DEFAULT, 'fast'), load_scene(DEFAULT)
    assert fast.time == default.time and fast.spacing == pytest.approx(default.spacing * 2 ** (1 / 3))
