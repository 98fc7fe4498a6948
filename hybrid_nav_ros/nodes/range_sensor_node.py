"""``range_sensor`` node: a fake lidar that ray-casts the world's physical shapes from ``odom``.

Topics (relative names):

* ``odom`` ← ``nav_msgs/Odometry`` (the simulator's true pose).
* ``scan`` → ``sensor_msgs/LaserScan`` with ``qos_profile_sensor_data`` (controller.md §8.5),
  ranges from :func:`..sim.raycast.cast_scan` (REP-117 special values) to the physical
  surfaces (not grown by the robot radius), moving shapes where they are at the pose's
  stamp, cast from the laser mount (the ``laser_*`` parameters, which the controller's
  ``scan.laser_*`` repeat). Frame: ``laser``.
* ``/tf_static`` → the static ``base_link → laser`` of that mount, once, latched
  (:mod:`.tf_broadcast`; where tf2_msgs cannot be imported, one log line and no TF).
* ``obstacles`` → ``geometry_msgs/PoseArray`` in ``odom``: the true centres of the disks whose
  inflated surface is within ``range_max_m`` (optional Gaussian noise; walls and boxes have
  no centre a PoseArray could carry), for the controller's ``obstacles`` source.
  Published reliable, which both reliable and best-effort subscribers accept.

Timing: a ROS-time timer at ``scan_rate_hz``, so with ``use_sim_time:=true`` it follows the
simulator's ``/clock``. A scan is cast only from a pose received since the previous scan, and
stamped with that pose's stamp (the instant it describes); if odometry stops, scans stop and
the controller's scan watchdog takes over instead of it seeing a frozen world. The node owns
no time and commands nothing: when ``/clock`` stops its scans stop, and SIGINT/SIGTERM are
still served (``node_main.spin`` never waits in rcl longer than 0.1 s, so a node with only a
ROS-time timer and no ``/clock`` at all can be stopped).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from .node_main import run_node
from .ros_params import DataclassParameters
from .tf_broadcast import LASER_FRAME, TfBroadcaster, mount_transforms
from ..control.params import check_fields, param_field
from ..control.pipeline import yaw_from_quaternion
from ..errors import HybridNavError
from ..sim.raycast import RangeSensorParams, cast_scan, visible_centres
from ..sim.worlds import World, load_world

SCAN_FRAME = LASER_FRAME


@dataclass(frozen=True)
class SensedWorldParams:
    """What the fake sensor senses: the world file, and the seed of its noise."""

    world: str = param_field(
        'robot_2_two', '', 'world file path or shipped world name whose physical shapes are '
        'sensed (the same value as the simulator\'s)', dynamic=False)
    seed: int = param_field(
        0, '1', 'seed of the range/centre noise and dropout generator (reproducible runs)',
        low=0, dynamic=False)

    def __post_init__(self) -> None:
        check_fields(self)


class RangeSensorNode(Node):
    """Publishes ``scan`` and ``obstacles`` for the latest odometry pose."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__('range_sensor', **node_kwargs)
        self._ros_params = DataclassParameters(self)
        self._sensor = self._ros_params.declare(RangeSensorParams())
        sensed = self._ros_params.declare(SensedWorldParams()).value
        self.world: World = load_world(sensed.world)
        self._rng = np.random.default_rng(sensed.seed)
        self._pose: tuple[float, float, float] | None = None
        self._pose_stamp = None
        self._scan_pub = self.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self._obstacles_pub = self.create_publisher(PoseArray, 'obstacles', 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        params = self._sensor.value
        self._tf_static = TfBroadcaster(self, static=True)
        self._tf_static.publish(mount_transforms(self.get_clock().now().to_msg(), params))
        self.create_timer(1.0 / params.scan_rate_hz, self._on_timer)
        self.get_logger().info(
            f'sensing world {self.world.name!r} ({len(self.world.shapes)} shapes): '
            f'{params.beams} beams over {params.fov_rad:.3f} rad, '
            f'{params.range_min_m:g}..{params.range_max_m:g} m at {params.scan_rate_hz:g} Hz')

    @property
    def params(self) -> RangeSensorParams:
        """The validated sensor parameters currently in force (noise ones are live)."""
        return self._sensor.value

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self._pose = (p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
        self._pose_stamp = msg.header.stamp

    def _on_timer(self) -> None:
        self._sensor.take_update()
        if self._pose is None:
            self.get_logger().info('waiting for odom', throttle_duration_sec=5.0)
            return
        pose, stamp = self._pose, self._pose_stamp
        self._pose = None                       # each pose is sensed once (see module doc)
        params = self._sensor.value
        t = stamp.sec + 1e-9 * stamp.nanosec        # the scan time moves moving shapes
        try:
            scan = cast_scan(pose, self.world.shapes_at(t), params, self._rng)
            seen = visible_centres(pose, self.world.obstacles_at(t), params, self._rng)
        except HybridNavError as err:
            self.get_logger().warning(f'no scan: {err}', throttle_duration_sec=1.0)
            return
        self._scan_pub.publish(self._laser_scan(scan, stamp, params))
        self._obstacles_pub.publish(self._pose_array(seen.centres, stamp))

    @staticmethod
    def _laser_scan(scan, stamp, params: RangeSensorParams) -> LaserScan:
        msg = LaserScan()
        msg.header.stamp = stamp
        msg.header.frame_id = SCAN_FRAME
        msg.angle_min = scan.angle_min
        msg.angle_max = scan.angle_max
        msg.angle_increment = scan.angle_increment
        msg.scan_time = 1.0 / params.scan_rate_hz
        msg.range_min = params.range_min_m
        msg.range_max = params.range_max_m
        msg.ranges = scan.ranges.tolist()
        return msg

    @staticmethod
    def _pose_array(centres: np.ndarray, stamp) -> PoseArray:
        msg = PoseArray()
        msg.header.stamp = stamp
        msg.header.frame_id = 'odom'
        for cx, cy in centres:
            pose = Pose()
            pose.position.x, pose.position.y = float(cx), float(cy)
            pose.orientation.w = 1.0
            msg.poses.append(pose)
        return msg


def main(args: list[str] | None = None) -> int:
    """Console script ``range_sensor``; SIGINT/SIGTERM end it cleanly (controller.md §8.8)."""
    return run_node('range_sensor', RangeSensorNode, args)


if __name__ == '__main__':
    sys.exit(main())
