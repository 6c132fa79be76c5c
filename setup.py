"""Installs both Python packages (the ROS layer and the solver) plus the ament
index marker, package.xml and config/ as data files, so that colcon and pip
both give a package that `ros2 run` can find."""
import os

from setuptools import find_packages, setup

package_name = 'slime_ros'


def tree(src, dst_root):
    """data_files entries that copy the directory `src` below `dst_root`."""
    entries = []
    for folder, _dirs, files in os.walk(src):
        if files:
            entries.append((os.path.join(dst_root, folder), [os.path.join(folder, f) for f in files]))
    return entries


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['slime_ros', 'slime_ros.*', 'solver', 'solver.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('lib/' + package_name, ['resource/sim_node', 'resource/send_keyframe', 'resource/send_pose', 'resource/replay']),  # pip puts no scripts there
        *tree('config', 'share/' + package_name),
        ('share/' + package_name + '/launch', ['launch/sim.launch.py']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='slime_ros developers',
    maintainer_email='slime_ros@example.com',
    description='Viscoelastic slime simulation published as ROS 2 point clouds.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'slime-sim = slime_ros.offline.runner:main',
            'slime-batch = slime_ros.batch.cli:main',
            'sim_node = slime_ros.ros.sim_node:main',
            'send_keyframe = slime_ros.ros.send_keyframe:main',
            'send_pose = slime_ros.ros.send_pose:main',
            'replay = slime_ros.logs.replay:main',
        ],
    },
)
