"""The differential-drive ROS loop (controller.md §7): unicycle simulator, true-yaw scans, loop.

In-process, like test_closed_loop.py for the point mass: bringup's simulator + range_sensor
+ controller with ``robot_model: unicycle`` on the TurtleBot-scale worlds must reach the
target with the robot *body* clear of every physical obstacle; every published cmd_vel has
only linear.x and angular.z, within v_max and omega_max; the odometry carries the true
orientation and the body-frame twist (v, 0, ω). The ROS loop lands close to the offline
:func:`simulate_unicycle` of the same world: it adds about one step of latency, and the scan
perception fits every disk with the world's b_o (turtlebot_2_two has one larger disk, so its
body clearance is lower than offline).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from hybrid_nav_ros.control.pipeline import yaw_from_quaternion
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams, wrap_angle
from hybrid_nav_ros.errors import HybridNavError
from hybrid_nav_ros.nodes.bringup import RunOptions, controller_overrides, run, start_yaw
from hybrid_nav_ros.nodes.range_sensor_node import RangeSensorNode
from hybrid_nav_ros.nodes.simulator_node import SimulatorNode
from hybrid_nav_ros.sim.unicycle_model import simulate_unicycle
from hybrid_nav_ros.sim.worlds import load_world

pytestmark = pytest.mark.ros

AS_FAST_AS_POSSIBLE = 50.0
TB = UnicycleParams()
TURTLEBOT_WORLDS = ('turtlebot_1_single', 'turtlebot_2_two', 'turtlebot_3_four_down',
                    'turtlebot_4_reduction')


class Recorder:
    """Extra bringup node: every cmd_vel and odometry message of the run."""

    def __init__(self) -> None:
        self.cmds: list[Twist] = []
        self.odom: list[Odometry] = []

    def factory(self, context, world):
        node = Node('unicycle_recorder', context=context)
        node.create_subscription(Twist, 'cmd_vel', self.cmds.append, 100)
        node.create_subscription(Odometry, 'odom', self.odom.append, 100)
        return node


def _run(ros, name: str, mapping: str, source: str = 'scan'):
    recorder = Recorder()
    result = run(load_world(name), RunOptions(source=source, robot_model='unicycle',
                                              mapping=mapping,
                                              real_time_factor=AS_FAST_AS_POSSIBLE),
                 ros.context, extra_nodes=[recorder.factory])
    return result, recorder


def _assert_commands_are_unicycle_twists(cmds: list[Twist]) -> None:
    assert cmds, 'no cmd_vel recorded'
    for cmd in cmds:
        assert (cmd.linear.y, cmd.linear.z, cmd.angular.x, cmd.angular.y) == (0.0,) * 4
        assert abs(cmd.linear.x) <= TB.v_max * (1 + 1e-9)
        assert abs(cmd.angular.z) <= TB.omega_max * (1 + 1e-9)


def _assert_odometry_is_true_pose_and_body_twist(odom: list[Odometry]) -> None:
    """Consecutive poses: the step is the arc of the reported (v, ω) from the reported yaw."""
    checked = 0
    for before, after in zip(odom, odom[1:]):
        dt = ((after.header.stamp.sec - before.header.stamp.sec)
              + 1e-9 * (after.header.stamp.nanosec - before.header.stamp.nanosec))
        v, omega = after.twist.twist.linear.x, after.twist.twist.angular.z
        if dt <= 0.0 or abs(v) < 0.05:
            continue
        yaw0 = _yaw(before)
        step = np.array([after.pose.pose.position.x - before.pose.pose.position.x,
                         after.pose.pose.position.y - before.pose.pose.position.y])
        heading = yaw0 + 0.5 * omega * dt                       # chord direction of the arc
        assert step @ (math.cos(heading), math.sin(heading)) == pytest.approx(v * dt, rel=1e-3)
        assert wrap_angle(_yaw(after) - yaw0) == pytest.approx(omega * dt, abs=1e-9)
        assert after.twist.twist.linear.y == 0.0
        checked += 1
    assert checked > 100


def _yaw(msg: Odometry) -> float:
    q = msg.pose.pose.orientation
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


@pytest.mark.parametrize('name', TURTLEBOT_WORLDS)
def test_lookahead_unicycle_reaches_with_the_body_clear(ros, name: str) -> None:
    result, recorder = _run(ros, name, 'lookahead')
    offline = simulate_unicycle(load_world(name), TB, 'lookahead')
    assert result.reached and not result.collided, result.summary()
    assert result.min_clearance_m > 0.0                          # body, not the point p
    assert result.controller == 'hybrid-ros-unicycle-lookahead'
    assert result.time_s == pytest.approx(offline.time_s, rel=0.05)
    assert result.path_length_m == pytest.approx(offline.path_length_m, rel=0.05)
    _assert_commands_are_unicycle_twists(recorder.cmds)
    turns = max(abs(omega) for _, omega in offline.trajectory.twist)
    steered = max(abs(c.angular.z) for c in recorder.cmds)
    # it steers as hard as offline does, give or take the loop's one-tick delay, and within
    # the limit (the peak itself depends on that delay: 1.0 offline, up to 1.21 over ROS)
    assert 0.5 * turns <= steered <= TB.omega_max + 1e-9
    _assert_odometry_is_true_pose_and_body_twist(recorder.odom)
    # REACHED means base_link on the goal (final approach), not the look-ahead point
    world = load_world(name)
    final = recorder.odom[-1].pose.pose.position
    assert math.dist((final.x, final.y), world.target) <= world.params.goal_tolerance + 0.01
    assert 'APPROACH' in result.trajectory.mode


@pytest.mark.parametrize('name', ['turtlebot_2_two', 'turtlebot_3_four_down'])
def test_heading_unicycle_reaches_without_body_contact(ros, name: str) -> None:
    result, recorder = _run(ros, name, 'heading')
    assert result.reached and not result.collided and result.min_clearance_m > 0.0
    _assert_commands_are_unicycle_twists(recorder.cmds)
    assert min(c.linear.x for c in recorder.cmds) >= 0.0          # the heading law never backs


def test_lookahead_unicycle_through_the_obstacles_pose_array(ros) -> None:
    result, recorder = _run(ros, 'turtlebot_4_reduction', 'lookahead', source='obstacles')
    assert result.reached and not result.collided and result.min_clearance_m > 0.0
    assert result.jumps['D1b'] >= 1                               # both disks seen at once
    _assert_commands_are_unicycle_twists(recorder.cmds)


def test_scan_frame_follows_the_true_yaw(ros) -> None:
    """Robot at the origin facing +y, disk at (1.8, 0): the scan sees it at −90° in base_link."""
    world = Parameter('world', value='turtlebot_1_single')
    sim = ros.add(SimulatorNode(context=ros.context, parameter_overrides=[
        world, Parameter('robot_model', value='unicycle'),
        Parameter('start_yaw_rad', value=math.pi / 2)]))
    ros.add(RangeSensorNode(context=ros.context, parameter_overrides=[
        world, Parameter('use_sim_time', value=True)]))
    probe = ros.node('scan_probe')
    scans: list[LaserScan] = []
    probe.create_subscription(LaserScan, 'scan', scans.append, qos_profile_sensor_data)
    assert ros.spin_until(lambda: scans)
    ranges = np.asarray(scans[-1].ranges, dtype=float)
    nearest = scans[-1].angle_min + scans[-1].angle_increment * int(np.argmin(ranges))
    assert wrap_angle(nearest) == pytest.approx(-math.pi / 2,
                                                abs=1.5 * scans[-1].angle_increment)
    assert ranges.min() == pytest.approx(1.8 - 0.43, abs=1e-4)
    assert sim.sim.yaw == pytest.approx(math.pi / 2)


def test_non_finite_command_stops_the_unicycle(ros) -> None:
    sim = ros.add(SimulatorNode(context=ros.context, parameter_overrides=[
        Parameter('world', value='turtlebot_1_single'),
        Parameter('robot_model', value='unicycle'), Parameter('real_time_factor', value=10.0)]))
    probe = ros.node('cmd_probe')
    odom: list[Odometry] = []
    probe.create_subscription(Odometry, 'odom', odom.append, 50)
    pub = probe.create_publisher(Twist, 'cmd_vel', 10)
    moving = Twist()
    moving.linear.x, moving.angular.z = 0.2, 0.5
    pub.publish(moving)
    assert ros.spin_until(lambda: odom and odom[-1].twist.twist.angular.z == 0.5)
    assert odom[-1].twist.twist.linear.x == 0.2
    bad = Twist()
    bad.linear.x, bad.angular.z = 0.2, math.nan
    pub.publish(bad)
    assert ros.spin_until(lambda: sim.sim.rejected_commands == 1)
    assert ros.spin_until(lambda: odom[-1].twist.twist.linear.x == 0.0
                          and odom[-1].twist.twist.angular.z == 0.0)


def test_turtlebot_worlds_default_to_the_unicycle_and_both_nodes_get_the_model() -> None:
    turtlebot, robot = load_world('turtlebot_2_two'), load_world('robot_2_two')
    assert RunOptions().model_for(turtlebot) == 'unicycle'
    assert RunOptions().model_for(robot) == 'holonomic'
    assert RunOptions(robot_model='holonomic').model_for(turtlebot) == 'holonomic'
    values = {p.name: p.value for p in controller_overrides(
        turtlebot, RunOptions(mapping='heading'))}
    assert values['robot_model'] == 'unicycle' and values['unicycle.mapping'] == 'heading'
    assert 'unicycle.mapping' not in {p.name for p in controller_overrides(robot, RunOptions())}
    assert start_yaw(turtlebot, 'unicycle') == 0.0 and start_yaw(robot, 'holonomic') == 0.0
    with pytest.raises(HybridNavError, match='mapping'):
        RunOptions(mapping='dubins')
