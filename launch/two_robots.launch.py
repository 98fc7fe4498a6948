"""Two simulated robots in namespaces ``robot1`` and ``robot2`` sharing one ``/clock``.

``ros2 launch hybrid_nav_ros two_robots.launch.py world1:=robot_1_single world2:=robot_2_two``

Each namespace runs its own simulator, range_sensor and controller on relative topics
(``/robot1/cmd_vel``, ``/robot2/odom``, ...); only ``/clock`` is global (docs/controller.md
§8.2). Only ``robot1``'s simulator publishes ``/clock``; ``robot2``'s runs with
``publish_clock: false``. The robots do not see each other: each senses its own world file.

Note: today a simulator with ``publish_clock: false`` still steps its own simulated time on
its wall timer (at the same rate and real-time factor, so both clocks advance alike but are
not locked); making it step on the shared ``/clock`` is being added on another branch under
the same parameter.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'hybrid_nav_ros'


def robot(namespace: str, world_arg: str, goal_arg: str, publish_clock: bool) -> list[Node]:
    """Simulator, range_sensor and controller of one robot in ``namespace``."""
    world = ParameterValue(LaunchConfiguration(world_arg), value_type=str)
    sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)
    params_file = PathJoinSubstitution(
        [FindPackageShare(PACKAGE), 'config', 'controller_robot.yaml'])
    return [
        Node(package=PACKAGE, executable='simulator', name='simulator', namespace=namespace,
             output='screen',
             parameters=[{'world': world, 'publish_clock': publish_clock}]),
        Node(package=PACKAGE, executable='range_sensor', name='range_sensor',
             namespace=namespace, output='screen',
             parameters=[{'world': world, 'use_sim_time': sim_time}]),
        Node(package=PACKAGE, executable='controller', name='controller', namespace=namespace,
             output='screen',
             parameters=[params_file,
                         {'use_sim_time': sim_time,
                          'goal_x': ParameterValue(LaunchConfiguration(goal_arg + '_x'),
                                                   value_type=float),
                          'goal_y': ParameterValue(LaunchConfiguration(goal_arg + '_y'),
                                                   value_type=float)}]),
    ]


def generate_launch_description() -> LaunchDescription:
    """Arguments (worlds, goals = the default worlds' targets, use_sim_time), both robots."""
    return LaunchDescription([
        DeclareLaunchArgument('use_sim_time', default_value='true',
                              description='sensors and controllers follow /clock'),
        DeclareLaunchArgument('world1', default_value='robot_1_single',
                              description='world of robot1'),
        DeclareLaunchArgument('goal1_x', default_value='5.8', description='goal x of robot1'),
        DeclareLaunchArgument('goal1_y', default_value='0.0', description='goal y of robot1'),
        DeclareLaunchArgument('world2', default_value='robot_2_two',
                              description='world of robot2'),
        DeclareLaunchArgument('goal2_x', default_value='5.8', description='goal x of robot2'),
        DeclareLaunchArgument('goal2_y', default_value='0.0', description='goal y of robot2'),
        *robot('robot1', 'world1', 'goal1', publish_clock=True),
        *robot('robot2', 'world2', 'goal2', publish_clock=False),
    ])
