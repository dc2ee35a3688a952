"""Launch the bifmorph node set on a regular ROS 2 Jazzy install.

    ros2 launch bifmorph_nodes bifmorph.launch.py [scenario:=mid10] [monitor:=false]

Every node is its own process with ``config/bifmorph.yaml`` and, for a
damaged scenario, ``config/scenario_<name>.yaml``; an unknown scenario stops
the launch before any node starts, with the list of valid ones. Every node but
the plant runs on the plant's ``/clock`` (``use_sim_time`` in the yaml); the
plant's sample 0 waits for the controller and, unless ``recorder:=false``, the
recorder. Where ros2launch is not available, ``python -m
bifmorph_nodes.tools.launcher`` does the same.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from bifmorph_nodes.tools.launcher import STOP_GRACE
from bifmorph_nodes.tools.scenarios import installed_config_dir, scenario_files

NODE_SET = ('recorder', 'monitor', 'detector', 'scheduler', 'controller', 'plant')


def _nodes(context):
    # raises UnknownScenarioError, which ends the launch with its message
    files = [str(path) for path in scenario_files(
        LaunchConfiguration('scenario').perform(context), installed_config_dir(),
        argument='scenario')]
    # the plant's sample 0 waits for the recorder (the bag holds the whole run)
    recording = IfCondition(LaunchConfiguration('recorder')).evaluate(context)
    plant = [{'wait_for_recorders': ['recorder'] if recording else ['']}]
    # lockstep (the yaml's plant mode): the controller answers nothing before the
    # scheduler's first lease, so that every gains change takes effect at its step
    scheduling = IfCondition(LaunchConfiguration('scheduler')).evaluate(context)
    extra = {'plant': plant, 'controller': [{'wait_for_lease': scheduling}]}
    return [
        Node(package='bifmorph_nodes', executable=name, name=name,
             parameters=files + extra.get(name, []),
             output='screen', condition=IfCondition(LaunchConfiguration(name)))
        for name in NODE_SET
    ]


def generate_launch_description():
    arguments = [DeclareLaunchArgument('scenario', default_value='healthy',
                                       description='healthy, or config/scenario_<name>.yaml')]
    arguments += [DeclareLaunchArgument(name, default_value='true',
                                        description=f'start the {name} node')
                  for name in NODE_SET]
    # Ctrl-C: a loaded machine needs more than launch's default 5 s to finish a node
    arguments += [DeclareLaunchArgument(
        timeout, default_value=str(STOP_GRACE),
        description=f'seconds a node gets to exit before {signal} after Ctrl-C')
        for timeout, signal in (('sigterm_timeout', 'SIGTERM'),
                                ('sigkill_timeout', 'SIGKILL'))]
    return LaunchDescription([*arguments, OpaqueFunction(function=_nodes)])
