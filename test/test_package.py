"""The ROS package metadata: what colcon and ros2 run rely on."""
import glob
import os
import re
import runpy
import xml.etree.ElementTree as ET

import setuptools


def test_package_xml_is_format_3_ament_python_with_real_dependencies():
    root = ET.parse('package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'slime_ros'
    assert root.find('export/build_type').text == 'ament_python'
    deps = {e.text for e in root.findall('exec_depend')}
    assert {'rclpy', 'sensor_msgs', 'std_msgs', 'visualization_msgs', 'rosgraph_msgs', 'builtin_interfaces'} <= deps
    imported = set()
    for path in glob.glob('slime_ros/**/*.py', recursive=True):
        imported |= set(re.findall(r'^\s*from (\w+)\.(?:msg|srv) import', open(path).read(), re.M))
    assert imported and imported <= deps, f'interface packages imported but not in package.xml: {imported - deps}'
    assert 'python3-pytest' in {e.text for e in root.findall('test_depend')}


def setup_arguments(monkeypatch):
    captured = {}
    monkeypatch.setattr(setuptools, 'setup', lambda **kw: captured.update(kw))
    runpy.run_path('setup.py')
    return captured


def test_setup_installs_both_packages_the_index_marker_package_xml_and_all_of_config(monkeypatch):
    kw = setup_arguments(monkeypatch)
    on_disk = {d.replace(os.sep, '.') for top in ('slime_ros', 'solver') for d, _, fs in os.walk(top)
               if '__init__.py' in fs}
    assert {'slime_ros', 'solver'} < on_disk <= set(kw['packages'])  # every subpackage of both, not only the tops
    assert 'slime-sim = slime_ros.offline.runner:main' in kw['entry_points']['console_scripts']
    destinations = dict(kw['data_files'])
    assert destinations['share/ament_index/resource_index/packages'] == ['resource/slime_ros']
    assert destinations['share/slime_ros'] == ['package.xml']
    installed = {src for _dst, files in kw['data_files'] for src in files}
    on_disk = {os.path.join(d, f) for d, _, fs in os.walk('config') for f in fs}
    assert on_disk and on_disk <= installed
