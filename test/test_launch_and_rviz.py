"""Files for users with a full ROS install: kept correct by reading them here."""
import ast

import pytest
import yaml


def test_rviz_config_shows_the_published_topics_in_the_node_frame():
    rviz = yaml.safe_load(open('config/slime.rviz'))
    manager = rviz['Visualization Manager']
    params = yaml.safe_load(open('config/sim_node.yaml'))['slime_sim']['ros__parameters']
    assert manager['Global Options']['Fixed Frame'] == params['frame_id']
    topics = {d['Class']: d['Topic']['Value'] for d in manager['Displays'] if 'Topic' in d}
    assert topics['rviz_default_plugins/Marker'] == '/' + params['keyframe_topic']
    clouds = [d['Topic']['Value'] for d in manager['Displays'] if d['Class'].endswith('PointCloud2')]
    assert clouds == ['/' + params['topic'], '/slime_sim/keyframe_points']


def test_launch_file_names_the_installed_executable_and_files():
    tree = ast.parse(open('launch/sim.launch.py').read())
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert {'slime_ros', 'sim_node', 'slime_sim', 'sim_node.yaml', 'slime.rviz'} <= strings


def test_launch_file_builds_a_description_where_launch_ros_exists():
    pytest.importorskip('launch_ros')  # not on these machines (no wheel); runs on a full ROS install
    import runpy
    description = runpy.run_path('launch/sim.launch.py')['generate_launch_description']()
    assert len(description.entities) == 4
