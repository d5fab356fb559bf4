"""Launch the EHA system on a full ROS 2 install: ``ros2 launch eha_bringup eha.launch.py``.

Arguments: controller, trajectory, case (the registry's names), mode (lockstep|realtime),
layout (composed|processes), record (true|false), bag_path (default: a new timestamped
directory under bags/, as rosbag2 names its bags), duration (s; default: the scenario's).
Everything else is derived from the block table and the bringup's parameter sections
(:func:`eha_bringup.layouts.node_actions_data`, plain data a test checks); ``eha run``
starts the same processes without ros2launch. The launch ends by itself when the plant's
run is over (the recorder finalising its bag first) and with an error as soon as any
process exits with one.
"""

import os
import secrets

from ament_index_python.packages import get_package_share_directory
from eha_common.topics import KEY_ENV
from launch import Action, LaunchContext, LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.events.process import ProcessExited
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from eha_bringup import layouts, system
from eha_common import registry

ARGUMENTS = {
    'controller': (registry.DEFAULT_CONTROLLER, 'one of: ' + ', '.join(
        registry.controller_names())),
    'trajectory': (registry.DEFAULT_TRAJECTORY, 'one of: ' + ', '.join(registry.TRAJECTORIES)),
    'case': (registry.DEFAULT_CASE, 'one of: ' + ', '.join(registry.CASE_NAMES)),
    'mode': ('lockstep', 'one of: ' + ', '.join(registry.MODES)),
    'layout': ('composed', 'one of: ' + ', '.join(registry.LAYOUTS)),
    'record': ('true', 'record a bag (true|false)'),
    'bag_path': ('', 'bag directory (default: bags/<controller>_<trajectory>_<case>_<mode>_'
                     '<date>-<time>)'),
    'duration': ('', 'sim seconds (default: the scenario\'s)'),
}


def _actions(context: LaunchContext) -> list[Action]:
    get = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    data = layouts.node_actions_data(
        get['controller'], get['trajectory'], get['case'], get['mode'], get['layout'],
        get['record'].lower() == 'true', get['bag_path'],
        float(get['duration']) if get['duration'] else None,
        config_dir=os.path.join(get_package_share_directory('eha_bringup'), 'config'))
    actions: list[Action] = []
    for d in data:
        node = Node(package=d['package'], executable=d['executable'], name=d['name'],
                    parameters=d['parameters'], arguments=d['arguments'], output='screen')
        actions.append(node)
        ends_run = d['name'] in (None, 'plant')

        def on_exit(event: ProcessExited, _context: LaunchContext,
                    ends_run: bool = ends_run) -> list[EmitEvent]:
            if event.returncode != 0:
                return [EmitEvent(event=Shutdown(
                    reason=f'{event.action.name} exited with {event.returncode}'))]
            if ends_run:
                return [EmitEvent(event=Shutdown(reason='the plant\'s run is over'))]
            return []
        actions.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit)))
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        # synchronous publication and the project's Fast DDS profile, unless you set your own
        *[SetEnvironmentVariable(name, os.environ.get(name, value))
          for name, value in system.dds_environment().items()],
        # one run key per launch: every sample is signed, unsigned samples are refused
        SetEnvironmentVariable(KEY_ENV, os.environ.get(KEY_ENV) or secrets.token_hex(16)),
        *[DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()],
        OpaqueFunction(function=_actions),
    ])
