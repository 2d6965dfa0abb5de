"""ROS 2 launch file of a graph of ``params/graphs/`` (default: the reach closed loop against the simulated excavator).

    ros2 launch exact_ros reach_sim.launch.py checkpoint:=/path/to/best.pt
    ros2 launch exact_ros reach_sim.launch.py checkpoint:=runs/reach graph:=/path/to/my_graph.yaml

For machines with a system ROS 2 Jazzy (launch and launch_ros installed). The processes are read from the graph
file, the one definition the bring-up without ROS 2 launch (``python -m exact_ros.demo``, exact_ros.bringup) reads
too: each becomes a ``Node`` with the same executable, params files and overrides (``ProcessSpec.launch_node``).
The params files are the installed ones (``share/exact_ros/params``, found with the ament index) unless
``params_dir`` names another folder. The simulated excavator and the CAN bridge share one process (a
ComposableNode container is C++-only; the Python ``container`` executable of exact_ros hosts both) because
python-can's virtual bus links the threads of one process only.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from exact.resources import params_dir
from exact_ros.bringup import load_graph


def _nodes(context) -> list[Node]:
    ckpt = LaunchConfiguration('checkpoint').perform(context)
    overrides = {'policy': {'checkpoint': ckpt}} if ckpt else {}
    specs = load_graph(LaunchConfiguration('graph').perform(context), overrides,
                       params=LaunchConfiguration('params_dir').perform(context))
    return [Node(**spec.launch_node()) for spec in specs]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('checkpoint', default_value='',
                              description="policy checkpoint or run directory written by exact train ('' = the "
                                          "graph's; act_policy refuses to start without one)"),
        DeclareLaunchArgument('graph', default_value='reach_sim',
                              description='a graph of params/graphs/ by name, or a graph YAML file'),
        DeclareLaunchArgument('params_dir', default_value=str(params_dir()),
                              description='the params/ folder relative params files are read from'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
        OpaqueFunction(function=_nodes),
    ])
