"""Files for users with a full ROS install: kept correct by reading them here."""
import ast
import json

import pytest
import yaml


PARAMS = yaml.safe_load(open('config/sim_node.yaml'))['slime_sim']['ros__parameters']


def node_topic(key):
    """The absolute name of one of the node's topics (an outputs.TOPICS or VIEWS key), as the shipped parameters name
    it."""
    from slime_ros.topics.outputs import TOPICS, VIEWS, resolve
    return '/' + PARAMS['topic'] if key == 'points' else resolve({**TOPICS, **VIEWS}[key][0])


def test_rviz_config_shows_the_published_topics_in_the_node_frame():
    from slime_ros.topics.messages import FIELDS, TARGET
    rviz = yaml.safe_load(open('config/slime.rviz'))
    manager = rviz['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == PARAMS['frame_id']
    markers = {d['Topic']['Value']: d for d in manager['Displays'] if d['Class'] == 'rviz_default_plugins/Marker'}
    assert set(markers) == {node_topic('keyframe_target'), node_topic('surface')}
    marker = markers[node_topic('keyframe_target')]
    assert marker['Namespaces'] == {TARGET[0]: True}
    assert marker['Topic']['Durability Policy'] == 'Transient Local'  # the target is latched: late joiners see it
    assert markers[node_topic('surface')]['Namespaces'] == {'slime_surface': True}  # surface_messages' ns
    clouds = [d for d in manager['Displays'] if d['Class'].endswith('PointCloud2')]
    assert [d['Topic']['Value'] for d in clouds] == [node_topic('points'), node_topic('keyframe_points')]
    assert clouds[0]['Channel Name'] in dict(FIELDS)


def test_foxglove_layout_shows_the_nodes_topics_coloured_by_a_field_the_cloud_has():
    from slime_ros.topics.messages import FIELDS
    layout = json.load(open('config/slime.foxglove.json'))
    panels = layout['configById']

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(panels)  # every panel placed, none missing
    (scene,) = [config for name, config in panels.items() if name.startswith('3D!')]
    assert scene['followTf'] == PARAMS['frame_id']
    slime = scene['topics'][node_topic('points')]
    assert slime['visible'] and slime['colorMode'] == 'colormap' and slime['colorField'] == 'speed' in dict(FIELDS)
    assert scene['topics'][node_topic('keyframe_target')]['visible'] and scene['topics'][node_topic('surface')]['visible']
    assert set(scene['topics']) <= {node_topic(k) for k in ('points', 'keyframe_points', 'keyframe_target', 'surface')}
    plotted = {path['value'] for name, config in panels.items() if name.startswith('Plot!') for path in config['paths']}
    assert plotted == {node_topic('rms') + '.data', node_topic('kinetic_energy') + '.data'}  # std_msgs/Float64


def test_launch_file_names_the_installed_executable_and_files():
    tree = ast.parse(open('launch/sim.launch.py').read())
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert {'slime_ros', 'sim_node', 'slime_sim', 'sim_node.yaml', 'slime.rviz'} <= strings


def test_launch_file_builds_a_description_where_launch_ros_exists():
    pytest.importorskip('launch_ros')  # not on these machines (no wheel); runs on a full ROS install
    import runpy
    description = runpy.run_path('launch/sim.launch.py')['generate_launch_description']()
    assert len(description.entities) == 4
