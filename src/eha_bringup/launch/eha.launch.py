"""Launch the EHA system on a full ROS 2 install: ``ros2 launch eha_bringup eha.launch.py``.

Arguments: controller (proposed|bsmcdo|dbc), trajectory (vfs|ramp), case
(case1|case2|case2-severe), mode (lockstep|realtime), record (true|false), bag_path.
The node list and parameter files are the bringup's (eha_bringup/system.py); a test checks
that this file names every one of them. ``eha run`` does the same without ros2launch.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = (
    # (package, executable, name, follows /clock in lockstep)
    ('eha_plant', 'plant_node', 'plant', False),
    ('eha_observers', 'mismatched_observer_node', 'mismatched_observer', True),
    ('eha_observers', 'matched_observer_node', 'matched_observer', True),
    ('eha_controller', 'position_loop_node', 'position_loop', True),
    ('eha_controller', 'force_loop_node', 'force_loop', True),
)
COMMON_FILES = ('plant.yaml', 'gains.yaml')


def _nodes(context):
    cfg = os.path.join(get_package_share_directory('eha_bringup'), 'config')
    trajectory = LaunchConfiguration('trajectory').perform(context)
    case = LaunchConfiguration('case').perform(context)
    mode = LaunchConfiguration('mode').perform(context)
    controller = LaunchConfiguration('controller').perform(context)
    files = [os.path.join(cfg, f) for f in COMMON_FILES]
    files.append(os.path.join(cfg, f'scenario_{trajectory}_{case}.yaml'))
    record = LaunchConfiguration('record').perform(context).lower() == 'true'
    actions = []
    if record:
        actions.append(Node(package='eha_bringup', executable='recorder_node', name='recorder',
                            parameters=[{'bag_path': LaunchConfiguration('bag_path'),
                                         'use_sim_time': mode == 'lockstep'}],
                            output='screen'))
    for package, executable, name, sim_time in NODES:
        params = [*files, {'mode': mode, 'controller': controller}]
        if name == 'plant':
            params.append({'startup.extra_subscribers': 1 if record else 0})
        if sim_time and mode == 'lockstep':
            params.append({'use_sim_time': True})
        actions.append(Node(package=package, executable=executable, name=name,
                            parameters=params, output='screen'))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('controller', default_value='proposed'),
        DeclareLaunchArgument('trajectory', default_value='vfs'),
        DeclareLaunchArgument('case', default_value='case1'),
        DeclareLaunchArgument('mode', default_value='lockstep'),
        DeclareLaunchArgument('record', default_value='true'),
        DeclareLaunchArgument('bag_path', default_value='bags/eha_launch'),
        OpaqueFunction(function=_nodes),
    ])
