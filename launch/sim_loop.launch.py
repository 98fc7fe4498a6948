"""One simulated robot: simulator → range_sensor → controller, optionally RViz.

``ros2 launch hybrid_nav_ros sim_loop.launch.py world:=robot_1_single rviz:=true``

The simulator owns simulated time and publishes ``/clock`` (it never follows it, so it gets
no ``use_sim_time``); the sensor, the controller and RViz follow it when ``use_sim_time`` is
true (docs/controller.md §8.6). A "2D Goal Pose" from RViz (fixed frame ``odom``) replaces the
initial goal ``goal_x``/``goal_y``.

Unlike ``bringup``, a launch file does not read the world file for the controller: give the
world's ``target`` as ``goal_x``/``goal_y`` (the defaults are that of ``robot_2_two`` and
``robot_1_single``) and the parameter file of the world's profile: ``robot_*`` worlds with
``controller_robot.yaml`` (the default), ``paper_*``/``code_*`` with ``controller_paper.yaml``,
``turtlebot_*`` with ``controller_turtlebot.yaml`` and ``robot_model:=unicycle``. A world's
own ``obstacle_radius`` (e.g. 0.38 in one turtlebot world) is not applied: pass it with a
params file of your own.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'hybrid_nav_ros'


def generate_launch_description() -> LaunchDescription:
    """The launch arguments and the three nodes (plus RViz when ``rviz:=true``)."""
    share = FindPackageShare(PACKAGE)
    world = ParameterValue(LaunchConfiguration('world'), value_type=str)
    robot_model = ParameterValue(LaunchConfiguration('robot_model'), value_type=str)
    sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)
    return LaunchDescription([
        DeclareLaunchArgument('world', default_value='robot_2_two',
                              description='shipped world name or world YAML path'),
        DeclareLaunchArgument('use_sim_time', default_value='true',
                              description='range_sensor, controller and RViz follow /clock'),
        DeclareLaunchArgument('robot_model', default_value='holonomic',
                              description='holonomic (point mass) or unicycle'),
        DeclareLaunchArgument('rviz', default_value='false', description='start RViz'),
        DeclareLaunchArgument(
            'params_file', default_value=PathJoinSubstitution(
                [share, 'config', 'controller_robot.yaml']),
            description='controller parameter file (config/controller_*.yaml)'),
        DeclareLaunchArgument('goal_x', default_value='5.8', description='initial goal x [m]'),
        DeclareLaunchArgument('goal_y', default_value='0.0', description='initial goal y [m]'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0',
                              description='simulated seconds per wall second'),
        Node(package=PACKAGE, executable='simulator', name='simulator', output='screen',
             parameters=[{'world': world, 'robot_model': robot_model,
                          'real_time_factor': ParameterValue(
                              LaunchConfiguration('real_time_factor'), value_type=float)}]),
        Node(package=PACKAGE, executable='range_sensor', name='range_sensor', output='screen',
             parameters=[{'world': world, 'use_sim_time': sim_time}]),
        Node(package=PACKAGE, executable='controller', name='controller', output='screen',
             parameters=[LaunchConfiguration('params_file'),
                         {'robot_model': robot_model, 'use_sim_time': sim_time,
                          'goal_x': ParameterValue(LaunchConfiguration('goal_x'),
                                                   value_type=float),
                          'goal_y': ParameterValue(LaunchConfiguration('goal_y'),
                                                   value_type=float)}]),
        Node(package='rviz2', executable='rviz2', name='rviz2',
             arguments=['-d', PathJoinSubstitution([share, 'rviz', 'hybrid_nav.rviz'])],
             parameters=[{'use_sim_time': sim_time}],
             condition=IfCondition(LaunchConfiguration('rviz'))),
    ])
