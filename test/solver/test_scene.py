"""Scene validation: shipped scenes load; every mistake names the file, the key
and the valid choices."""
import glob

import pytest
import yaml

from solver.scene import load_scene, scene_from_dict
from solver.schema import SceneError

BASE = {
    'spacing': 0.01, 'alpha': 0.5,
    'bodies': [{'shape': 'sphere', 'radius': 0.05}],
    'time': {'dt': 0.002},
    'effects': {'gravity': {}, 'sph': {}, 'shape_matching': {},
                'boundary': {'box': {'min': [-1, -1, -1], 'max': [1, 1, 1]}}},
}


def with_change(path, value):
    """BASE with the key at `path` (a tuple) set to value, or removed if value is KeyError."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize('path', sorted(glob.glob('config/scenes/*.yaml')))
def test_shipped_scenes_are_valid(path):
    scene = load_scene(path)
    assert scene.bodies and scene.effects


def test_defaults_are_filled():
    scene = scene_from_dict(BASE)
    assert scene.effects['sph'].kernel_radius == 2.0
    assert scene.effects['shape_matching'].reference == 'lagged'
    assert scene.time.cfl is None


@pytest.mark.parametrize('path, value, words', [
    (('spacng',), 0.01, ['spacng', 'unknown key', 'spacing', 'bodies']),
    (('effects', 'viscosityy'), {}, ['viscosityy', 'unknown effect', 'sph', 'shape_matching', 'gravity']),
    (('effects', 'sph', 'sound_sped'), 3.0, ['effects.sph.sound_sped', 'sound_speed', 'kernel_radius']),
    (('time', 'dt'), 'fast', ['time.dt', 'expected a number']),
    (('time', 'dt'), -0.1, ['time.dt', 'out of range']),
    (('time', 'dt'), float('nan'), ['time.dt', 'finite']),
    (('alpha',), 1.5, ['alpha', 'out of range', '[0, 1]']),
    (('alpha',), KeyError, ['alpha', 'missing', 'sph and shape_matching']),
    (('spacing',), KeyError, ['spacing', 'missing required key']),
    (('effects', 'shape_matching', 'reference'), 'past', ['reference', 'lagged', 'rest']),
    (('time', 'integrator'), 'implicit', ['time.integrator', 'explicit', 'sweeps']),
    (('time', 'sweeps'), 0, ['time.sweeps', 'out of range']),
    (('effects', 'shape_matching', 'rotation_iterations'), 2.5, ['rotation_iterations', 'an integer']),
    (('effects', 'boundary', 'box', 'max'), [1, 1], ['box.max', '3 numbers']),
    (('effects', 'boundary', 'box', 'max'), [1, 1, -2], ['box', 'must exceed min']),
    (('bodies',), [{'shape': 'cube', 'size': [1, 1, 1]}], ['bodies[0].shape', 'box', 'sphere', 'mesh']),
    (('bodies',), [{'shape': 'box', 'radius': 0.1}], ['bodies[0].radius', 'unknown key', 'size']),
    (('bodies',), [], ['bodies', 'non-empty list']),
])
def test_mistakes_are_errors_naming_file_key_and_choices(path, value, words):
    with pytest.raises(SceneError) as err:
        scene_from_dict(with_change(path, value), source='my_scene.yaml')
    message = str(err.value)
    assert message.startswith('my_scene.yaml: ')
    for word in words:
        assert word in message


def test_alpha_without_both_blended_effects_is_refused():
    data = with_change(('effects',), {'gravity': {}, 'sph': {}})
    with pytest.raises(SceneError, match=r'alpha: blends a viscous effect \(sph\) with an elastic one \(shape_matching\)'):
        scene_from_dict(data)


def test_missing_file_and_bad_yaml_are_clear_errors(tmp_path):
    with pytest.raises(SceneError, match='no such scene file'):
        load_scene(str(tmp_path / 'nope.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('spacing: [0.01\n')
    with pytest.raises(SceneError, match='not valid YAML'):
        load_scene(str(bad))


def test_mesh_body_is_filled_and_an_open_mesh_is_refused(tmp_path):
    trimesh = pytest.importorskip('trimesh')
    from solver.bodies import mesh
    path = tmp_path / 'cube.stl'
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(path)
    pts = mesh(str(path), (0, 0, 1), 1.0, 0.01)
    assert len(pts) == 1000  # one site per 1 cm cell of a 10 cm cube
    assert abs(pts.mean(axis=0) - [0, 0, 1]).max() < 1e-9
    open_box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    open_box.update_faces(list(range(len(open_box.faces) - 2)))
    open_path = tmp_path / 'open.stl'
    open_box.export(open_path)
    with pytest.raises(SceneError, match='not watertight'):
        mesh(str(open_path), (0, 0, 0), 1.0, 0.01)
    with pytest.raises(SceneError, match='does not exist'):
        mesh(str(tmp_path / 'missing.stl'), (0, 0, 0), 1.0, 0.01)


def keyframe_scene(**kf):
    data = with_change(('keyframes',), [{'mesh': '../meshes/star.stl', 'step': 100, **kf}])
    return scene_from_dict(data, source='kf.yaml', base_dir='config/scenes')


def test_keyframes_are_validated_at_load():
    scene = keyframe_scene(id='s', position=[0, 0, 0.1])
    assert [k.id for k in scene.keyframes] == ['s'] and scene.keyframes[0].mesh.endswith('star.stl')
    assert keyframe_scene().keyframes[0].id == 'keyframe-0'


@pytest.mark.parametrize('kf, words', [
    ({'time': 0.5}, 'exactly one of step or time'),
    ({'step': None}, 'exactly one of step or time'),
    ({'step': 0}, 'out of range'),
    ({'mesh': '../meshes/nope.stl'}, 'does not exist'),
    ({'orientation': [1, 0, 0]}, '4 numbers'),
    ({'scale': 0}, 'out of range'),
    ({'method': 'warp'}, 'direct, blend, reference'),
    ({'colour': 'red'}, 'unknown key'),
])
def test_bad_keyframe_entries_are_errors(kf, words):
    with pytest.raises(SceneError, match='kf.yaml') as err:
        keyframe_scene(**kf)
    assert words in str(err.value)


def test_duplicate_keyframe_ids_and_reference_without_shape_matching_are_errors():
    data = with_change(('keyframes',), [{'id': 'a', 'mesh': '../meshes/star.stl', 'step': 100},
                                        {'id': 'a', 'mesh': '../meshes/torus.stl', 'step': 200}])
    with pytest.raises(SceneError, match="'a' is used twice"):
        scene_from_dict(data, source='kf.yaml', base_dir='config/scenes')
    data = with_change(('keyframes',), [{'mesh': '../meshes/star.stl', 'step': 100}])
    data['effects'] = {'gravity': {}, 'sph': {}}
    del data['alpha']
    with pytest.raises(SceneError, match='method reference'):
        scene_from_dict(data, source='kf.yaml', base_dir='config/scenes')
    data['control'] = {'method': 'direct'}
    assert scene_from_dict(data, source='kf.yaml', base_dir='config/scenes').control.method == 'direct'
