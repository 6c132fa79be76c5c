"""Spawn markers to bodies: each shape's scale read as its size, the pose as its centre, ns/id as its name,
DELETE and DELETEALL (per namespace), and every marker a body cannot be made of refused with the reason."""
import pytest
from visualization_msgs.msg import Marker

from slime_ros.topics.spawn_messages import marker_to_spawn
from solver.keyframes.keyframe import KeyframeError
from solver.spawn import SpawnError

MESHES = 'config/meshes'


def spawn(kind=Marker.SPHERE, scale=(0.06, 0.06, 0.06), position=(0.1, 0.2, 0.3), action=Marker.ADD, ns='a', mid=1,
          mesh='', frame='', q=(1.0, 0.0, 0.0, 0.0)):
    m = Marker(ns=ns, id=mid, type=kind, action=action, mesh_resource=mesh)
    m.header.frame_id = frame
    m.scale.x, m.scale.y, m.scale.z = scale
    m.pose.position.x, m.pose.position.y, m.pose.position.z = position
    m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z = q
    return m


def read(marker):
    return marker_to_spawn(marker, 'world', [MESHES], 10**8)


def test_each_shape_becomes_its_body_block():
    assert read(spawn()) == ('add', 'a/1', {'shape': 'sphere', 'radius': 0.03, 'center': [0.1, 0.2, 0.3]})
    assert read(spawn(Marker.CUBE, (0.1, 0.2, 0.3), frame='world'))[2] == {'shape': 'box', 'size': [0.1, 0.2, 0.3],
                                                                          'center': [0.1, 0.2, 0.3]}
    assert read(spawn(Marker.CYLINDER, (0.1, 0.1, 0.4)))[2] == {'shape': 'cylinder', 'radius': 0.05, 'height': 0.4,
                                                                'center': [0.1, 0.2, 0.3]}
    action, name, body = read(spawn(Marker.MESH_RESOURCE, (2.0, 2.0, 2.0), mesh=f'{MESHES}/star.stl', q=(0, 0, 0, 0)))
    assert body['shape'] == 'mesh' and body['scale'] == 2.0 and body['mesh'].endswith('config/meshes/star.stl')
    assert read(spawn(action=Marker.DELETE, ns='b', mid=7)) == ('delete', 'b/7', None)
    assert read(spawn(action=Marker.DELETEALL, ns='b')) == ('clear', 'b', None)
    assert read(spawn(action=Marker.DELETEALL, ns='')) == ('clear', None, None)


@pytest.mark.parametrize('marker, reason', [
    (spawn(Marker.ARROW), 'marker type 0 is not one a body is made of: SPHERE'),
    (spawn(scale=(0.06, 0.06, 0.05)), 'round: give scale.x = scale.y = scale.z'),
    (spawn(Marker.CYLINDER, (0.06, 0.05, 0.1)), 'round: give scale.x = scale.y \\(its'),
    (spawn(scale=(0.0, 0.0, 0.0)), 'three positive finite numbers'),
    (spawn(position=(float('nan'), 0.0, 0.0)), 'not three finite numbers'),
    (spawn(frame='map'), "frame_id 'map' is not the node's frame 'world'"),
    (spawn(q=(0.7071, 0.7071, 0.0, 0.0)), 'not the identity'),
    (spawn(action=5), 'unknown marker action 5'),
])
def test_a_marker_no_body_is_made_of_is_refused_with_the_reason(marker, reason):
    with pytest.raises(SpawnError, match=reason):
        read(marker)


def test_a_mesh_outside_the_roots_or_missing_is_refused_as_a_keyframe_mesh_is(tmp_path):
    with pytest.raises(KeyframeError, match='outside the allowed roots'):
        read(spawn(Marker.MESH_RESOURCE, (1.0, 1.0, 1.0), mesh='/etc/passwd'))
    with pytest.raises(KeyframeError, match="spawn 'a/1': mesh .* does not exist"):
        read(spawn(Marker.MESH_RESOURCE, (1.0, 1.0, 1.0), mesh=f'{MESHES}/nope.stl'))
    with pytest.raises(KeyframeError, match='uniform'):
        read(spawn(Marker.MESH_RESOURCE, (1.0, 2.0, 1.0), mesh=f'{MESHES}/star.stl'))


def test_a_markers_text_names_the_bodys_material_and_anything_else_there_is_refused():
    m = spawn(Marker.CUBE, (0.1, 0.1, 0.1))
    m.text = ' material: light '
    assert read(m)[2] == {'shape': 'box', 'size': [0.1, 0.1, 0.1], 'center': [0.1, 0.2, 0.3], 'material': 'light'}
    m.text = 'heavy please'
    with pytest.raises(SpawnError, match=r"text 'heavy please': give material:<name>"):
        read(m)


def test_a_spawned_bodys_material_is_checked_against_the_running_scenes():
    from solver.scene import SceneError, check_body, scene_from_dict
    scene = scene_from_dict({'spacing': 0.02, 'time': {'dt': 0.002}, 'alpha': 0.5,
                             'effects': {'sph': {}, 'shape_matching': {}}, 'materials': {'light': {'density': 500}},
                             'bodies': [{'shape': 'sphere', 'radius': 0.05}]})
    m = spawn(Marker.CUBE, (0.1, 0.1, 0.1))
    m.text = 'material:light'
    body = check_body(read(m)[2], 'spawn', 'a/1', scene)
    assert body.material.density == 500.0
    m.text = 'material:gold'
    with pytest.raises(SceneError, match=r"'gold' is not a material of this scene; its materials: scene, light"):
        check_body(read(m)[2], 'spawn', 'a/1', scene)
