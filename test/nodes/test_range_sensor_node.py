"""The ``range_sensor`` node in-process under a test-driven /clock (use_sim_time)."""

from __future__ import annotations

import math
from test.nodes.conftest import SimClock, sim_time_override

import numpy as np
import pytest
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from hybrid_nav_ros.nodes.range_sensor_node import RangeSensorNode
from hybrid_nav_ros.sim.pointmass import yaw_to_quaternion
from hybrid_nav_ros.sim.raycast import cast_scan

pytestmark = pytest.mark.ros

PERIOD = 0.1        # default scan_rate_hz = 10


class Rig:
    """The sensor on robot_1_single (one disk at (1.4, 0), radius 0.5), a clock and a probe."""

    def __init__(self, ros, *extra: Parameter) -> None:
        self.ros = ros
        self.sensor = ros.add(RangeSensorNode(context=ros.context, parameter_overrides=[
            sim_time_override(), Parameter('world', value='robot_1_single'), *extra]))
        self.clock = SimClock(ros)
        self.clock.watch(self.sensor)
        self.probe = ros.node('probe')
        self.scans: list[LaserScan] = []
        self.arrays: list[PoseArray] = []
        self.probe.create_subscription(LaserScan, 'scan', self.scans.append,
                                       qos_profile_sensor_data)
        self.probe.create_subscription(PoseArray, 'obstacles', self.arrays.append, 10)
        self.odom_pub = self.probe.create_publisher(Odometry, 'odom', 10)
        self.clock.set(self.clock.now_s)
        assert ros.spin_until(lambda: self.odom_pub.get_subscription_count() > 0)

    def odom(self, x: float, y: float, yaw: float = 0.0) -> None:
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.header.stamp = self.sensor.get_clock().now().to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = yaw_to_quaternion(yaw)
        self.odom_pub.publish(msg)
        self.ros.spin_for(0.05)

    def tick(self) -> None:
        """Advance the sim clock by one scan period and let the timer and messages run."""
        self.clock.advance(PERIOD)
        self.ros.spin_for(0.05)


def beam(scan: LaserScan, angle: float) -> float:
    index = round((angle - scan.angle_min) / scan.angle_increment)
    return scan.ranges[index]


def test_scan_ray_casts_the_true_disk_in_the_laser_frame(ros) -> None:
    rig = Rig(ros)
    rig.odom(0.0, 0.0)
    rig.tick()
    assert ros.spin_until(lambda: rig.scans and rig.arrays)
    scan = rig.scans[-1]
    assert scan.header.frame_id == 'laser'            # base_link → laser: /tf_static
    assert len(scan.ranges) == rig.sensor.params.beams
    assert beam(scan, 0.0) == pytest.approx(1.4 - 0.5, abs=1e-6)
    assert beam(scan, math.pi / 2) == math.inf                     # REP-117: no return
    assert (scan.range_min, scan.range_max) == pytest.approx((0.12, 3.5))
    poses = rig.arrays[-1]
    assert poses.header.frame_id == 'odom'
    assert [(p.position.x, p.position.y) for p in poses.poses] == [(1.4, 0.0)]
    assert scan.header.stamp == poses.header.stamp


def test_scan_follows_robot_yaw(ros) -> None:
    rig = Rig(ros)
    rig.odom(1.4, -1.5, yaw=math.pi / 2)      # disk straight ahead along the body x axis
    rig.tick()
    assert ros.spin_until(lambda: rig.scans)
    assert beam(rig.scans[-1], 0.0) == pytest.approx(1.0, abs=1e-6)
    assert beam(rig.scans[-1], -math.pi / 2) == math.inf


def test_out_of_range_obstacle_is_not_published(ros) -> None:
    rig = Rig(ros, Parameter('range_max_m', value=1.0))
    rig.odom(0.0, 2.0)                        # surface 2.44 - 0.5 m away > 1 m
    rig.tick()
    assert ros.spin_until(lambda: rig.arrays)
    assert rig.arrays[-1].poses == []
    assert all(r == math.inf for r in rig.scans[-1].ranges)


def test_scans_only_on_sim_clock_and_only_for_fresh_poses(ros) -> None:
    rig = Rig(ros)
    rig.ros.spin_for(0.3)                     # frozen sim clock: the timer must not fire
    rig.odom(0.0, 0.0)
    rig.ros.spin_for(0.3)
    assert rig.scans == []
    rig.tick()
    assert ros.spin_until(lambda: len(rig.scans) == 1)
    rig.tick()                                # no new odom: no scan of a stale pose
    rig.tick()
    assert len(rig.scans) == 1
    rig.odom(0.1, 0.0)
    rig.tick()
    assert ros.spin_until(lambda: len(rig.scans) == 2)
    assert beam(rig.scans[-1], 0.0) == pytest.approx(0.8, abs=1e-6)


def test_non_finite_pose_gives_no_scan(ros) -> None:
    rig = Rig(ros)
    rig.odom(math.nan, 0.0)
    rig.tick()
    rig.ros.spin_for(0.1)
    assert rig.scans == [] and rig.arrays == []
    rig.odom(0.0, 0.0)
    rig.tick()
    assert ros.spin_until(lambda: len(rig.scans) == 1)


def test_noise_is_reproducible_from_the_seed(ros) -> None:
    rig = Rig(ros, Parameter('range_noise_sigma_m', value=0.01), Parameter('seed', value=7))
    rig.odom(0.0, 0.0)
    rig.tick()
    assert ros.spin_until(lambda: rig.scans)
    expected = cast_scan((0.0, 0.0, 0.0), rig.sensor.world.obstacles, rig.sensor.params,
                         np.random.default_rng(7))
    assert list(rig.scans[-1].ranges) == expected.ranges.tolist()
    assert beam(rig.scans[-1], 0.0) != pytest.approx(0.9, abs=1e-6)
