"""Start sim_node with the shipped parameters and RViz showing the slime and its keyframes.

    ros2 launch slime_ros sim.launch.py [params_file:=...] [rviz:=false]

For a full ROS 2 install; these machines have no launch package (see README)."""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('slime_ros')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, 'config', 'sim_node.yaml')),
        DeclareLaunchArgument('rviz', default_value='true'),
        Node(package='slime_ros', executable='sim_node', name='slime_sim', output='screen',
             parameters=[LaunchConfiguration('params_file')]),
        Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
             arguments=['-d', os.path.join(share, 'config', 'slime.rviz')],
             parameters=[{'use_sim_time': True}], condition=IfCondition(LaunchConfiguration('rviz'))),
    ])
