"""The controller alone against a real TurtleBot 4 (Jazzy), unicycle mapping on.

``ros2 launch hybrid_nav_ros turtlebot4.launch.py goal_x:=2.0 goal_y:=0.5``

Parameters: ``config/controller_turtlebot.yaml`` (``turtlebot`` profile, ``robot_model:
unicycle``: v <= 0.28 m/s, omega <= 1.9 rad/s, the look-ahead mapping of docs/controller.md
§7). The controller's relative topics are remapped to the robot's: ``scan`` → ``/scan``
(RPLIDAR, sensor-data QoS, which the controller's best-effort subscription matches), ``odom``
→ ``/odom``, ``cmd_vel`` → ``/cmd_vel`` published as ``geometry_msgs/TwistStamped``
(``enable_stamped_cmd_vel``, the Jazzy convention; ``stamped:=false`` for a base that takes
``Twist``), ``goal_pose`` → ``/goal_pose`` (RViz "2D Goal Pose" with fixed frame ``odom``).
For a namespaced robot pass e.g. ``scan_topic:=/robot1/scan`` and the other topic arguments.

There is no tf2 in the controller: goals must be in ``odom``, and the laser mount is given by
the read-only ``scan.laser_x_m``/``scan.laser_y_m``/``scan.laser_yaw_rad`` (launch arguments
below; read the robot's ``base_link`` → laser transform with ``ros2 run tf2_ros tf2_echo
base_link rplidar_link``). The robot's own clock is used (``use_sim_time`` false).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'hybrid_nav_ros'


def _value(name: str, value_type: type) -> ParameterValue:
    """A launch argument as a typed parameter value."""
    return ParameterValue(LaunchConfiguration(name), value_type=value_type)


def generate_launch_description() -> LaunchDescription:
    """Arguments (goal, topics, laser mount, stamped, rviz) and the controller node."""
    share = FindPackageShare(PACKAGE)
    arguments = [
        DeclareLaunchArgument(
            'params_file', default_value=PathJoinSubstitution(
                [share, 'config', 'controller_turtlebot.yaml']),
            description='controller parameter file'),
        DeclareLaunchArgument('goal_x', default_value='nan',
                              description='initial goal x in odom [m]; nan = wait for goal_pose'),
        DeclareLaunchArgument('goal_y', default_value='nan',
                              description='initial goal y in odom [m]; nan = wait for goal_pose'),
        DeclareLaunchArgument('stamped', default_value='true',
                              description='cmd_vel as TwistStamped (true) or Twist (false)'),
        DeclareLaunchArgument('scan_topic', default_value='/scan'),
        DeclareLaunchArgument('odom_topic', default_value='/odom'),
        DeclareLaunchArgument('cmd_vel_topic', default_value='/cmd_vel'),
        DeclareLaunchArgument('goal_topic', default_value='/goal_pose'),
        DeclareLaunchArgument('laser_frame', default_value='rplidar_link',
                              description="the scans' frame_id (TurtleBot 4: rplidar_link)"),
        DeclareLaunchArgument('laser_x', default_value='0.0',
                              description='laser x in base_link [m]'),
        DeclareLaunchArgument('laser_y', default_value='0.0',
                              description='laser y in base_link [m]'),
        DeclareLaunchArgument('laser_yaw', default_value='0.0',
                              description='laser yaw in base_link [rad]'),
        DeclareLaunchArgument('rviz', default_value='false', description='start RViz'),
    ]
    controller = Node(
        package=PACKAGE, executable='controller', name='controller', output='screen',
        parameters=[LaunchConfiguration('params_file'),
                    {'enable_stamped_cmd_vel': _value('stamped', bool),
                     'goal_x': _value('goal_x', float), 'goal_y': _value('goal_y', float),
                     'laser_frame_id': LaunchConfiguration('laser_frame'),
                     'scan.laser_x_m': _value('laser_x', float),
                     'scan.laser_y_m': _value('laser_y', float),
                     'scan.laser_yaw_rad': _value('laser_yaw', float)}],
        remappings=[('scan', LaunchConfiguration('scan_topic')),
                    ('odom', LaunchConfiguration('odom_topic')),
                    ('cmd_vel', LaunchConfiguration('cmd_vel_topic')),
                    ('goal_pose', LaunchConfiguration('goal_topic'))])
    rviz = Node(package='rviz2', executable='rviz2', name='rviz2',
                arguments=['-d', PathJoinSubstitution([share, 'rviz', 'hybrid_nav.rviz'])],
                condition=IfCondition(LaunchConfiguration('rviz')))
    return LaunchDescription(arguments + [controller, rviz])
