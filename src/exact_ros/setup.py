import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'exact_ros'


def params_files() -> list[tuple[str, list[str]]]:
    """The checkout's params/ (node YAML, graphs, machine, plants, policy configs, the DBC) -> share/exact_ros/params,
    where exact.resources finds them through the ament index (no source tree needed)."""
    out = []
    for folder, _, files in sorted(os.walk(os.path.join('..', '..', 'params'))):
        if files:
            rel = os.path.relpath(folder, os.path.join('..', '..'))
            out.append((os.path.join('share', package_name, rel), sorted(os.path.join(folder, f) for f in files)))
    return out


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        *params_files(),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ExACT maintainers',
    maintainer_email='maintainers@exact-robotics.org',
    description='ExACT ROS 2 nodes',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'valve_talker = exact_ros.nodes.valve_talker:main',
            'valve_listener = exact_ros.nodes.valve_listener:main',
            'can_bridge = exact_ros.nodes.can_bridge:main',
            'sim_excavator = exact_ros.nodes.sim_excavator:main',
            'elevation_map_cropper = exact_ros.nodes.elevation_map_cropper:main',
            'camera_preprocessor = exact_ros.nodes.camera_preprocessor:main',
            'bag_player = exact_ros.nodes.bag_player:main',
            'recorder = exact_ros.nodes.recorder:main',
            'act_policy = exact_ros.nodes.act_policy:main',
            'container = exact_ros.nodes.container:main',
            'state_publisher = exact_ros.nodes.state_publisher:main',
            'live_view = exact_ros.nodes.live_view:main',
        ],
    },
)
