"""ROS 2 launch file of the reach closed loop against the simulated excavator (params/graphs/reach_sim.yaml).

    ros2 launch exact_ros reach_sim.launch.py checkpoint:=/path/to/best.pt params_dir:=/path/to/exact/params

For machines with a system ROS 2 Jazzy (launch and launch_ros installed). Without ROS 2 launch, the same graph
comes up with ``python -m exact_ros.demo`` (exact_ros.bringup). The simulated excavator and the CAN bridge share
one process (a ComposableNode container is C++-only; the Python ``container`` executable of exact_ros hosts both)
because python-can's virtual bus links the threads of one process only.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration('params_dir')
    ckpt = LaunchConfiguration('checkpoint')

    def p(name):
        return PathJoinSubstitution([params, 'ros', name])

    return LaunchDescription([
        DeclareLaunchArgument('checkpoint', description='policy checkpoint written by exact train'),
        DeclareLaunchArgument('params_dir', description='the params/ folder of the ExACT checkout'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
        Node(package='exact_ros', executable='container', output='screen',  # no name: it would rename both
             arguments=['--node', 'exact_ros.nodes.sim_excavator:SimExcavator',
                        '--node', 'exact_ros.nodes.can_bridge:CanBridge'],
             parameters=[p('sim_excavator.yaml'), p('can_bridge.yaml'),
                         {'valve_model': 'realistic', 'command_source': 'can', 'can_channel': 'exact_demo',
                          'sensors': 'render', 'resolution': [96, 128], 'lidar_every': 0,
                          'publish_elevation': False, 'rc_mode': 'on_ready', 'can_interface': 'virtual'}]),
        Node(package='exact_ros', executable='camera_preprocessor', output='screen',
             parameters=[p('camera_preprocessor.yaml'), {'height': 96, 'width': 128}]),
        Node(package='exact_ros', executable='act_policy', output='screen',
             parameters=[p('act_policy.yaml'), {'checkpoint': ckpt, 'trigger': 'joints'}]),
    ])
