from setuptools import find_packages, setup

package_name = 'exact'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ExACT maintainers',
    maintainer_email='maintainers@exact-robotics.org',
    description='ExACT core library (ROS-free)',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'exact = exact.cli:main',
        ],
    },
)
