"""ament_python package setup (ros2 pkg create layout; console scripts land in lib/<pkg>)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'hybrid_nav_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'config', 'worlds'), glob('config/worlds/*.yaml')),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
        (os.path.join('share', package_name, 'rviz'), glob('rviz/*.rviz')),
        (os.path.join('share', package_name, 'config', 'rooms'), glob('config/rooms/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='hybrid_nav_ros maintainers',
    maintainer_email='maintainers@hybrid-nav.dev',
    description='Hybrid feedback controller for reactive navigation among unknown obstacles.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'controller = hybrid_nav_ros.nodes.controller_node:main',
            'simulator = hybrid_nav_ros.nodes.simulator_node:main',
            'range_sensor = hybrid_nav_ros.nodes.range_sensor_node:main',
            'bringup = hybrid_nav_ros.nodes.bringup:main',
            'planner = hybrid_nav_ros.nodes.planner_node:main',
            'recorder = hybrid_nav_ros.nodes.recorder_node:main',
            'player = hybrid_nav_ros.nodes.player_node:main',
            'hybrid-nav = hybrid_nav_ros.cli:main',
        ],
    },
)
