"""One hostile input, published at a fixed rate until SIGTERM (test_hardening_multiprocess).

``python -m test.nodes.hostile_publisher KIND`` with KIND one of :data:`KINDS`; it prints
``ready`` once the message is built (building a 178,000-pose PoseArray takes a while).
"""

from __future__ import annotations

import math
import sys

import rclpy
from geometry_msgs.msg import Pose, PoseArray
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

#: Bytes of the largest hostile messages (the issue's budget: any single input up to 10 MB).
TEN_MB = 10_000_000


def pose_array(count: int) -> PoseArray:
    """``count`` poses spread over 100 m x 100 m, in odom."""
    msg = PoseArray()
    msg.header.frame_id = 'odom'
    side = max(1, int(math.sqrt(count)))
    msg.poses = [Pose() for _ in range(count)]
    for k, pose in enumerate(msg.poses):
        pose.position.x, pose.position.y = 100.0 * (k % side) / side, 100.0 * (k // side) / side
        pose.orientation.w = 1.0
    return msg


def cluster_scan(beams: int) -> LaserScan:
    """A full-circle scan of clusters of 3 returns separated by one no-return beam."""
    # 3 returns then 3 no-returns: more +inf beams than a dropout (max_dropout_beams = 2)
    ranges = [math.inf if k % 6 >= 3 else 2.0 + 0.01 * (k % 7) for k in range(beams)]
    inc = 2.0 * math.pi / beams
    msg = LaserScan(angle_min=-math.pi, angle_max=math.pi - inc, angle_increment=inc,
                    range_min=0.05, range_max=8.0, ranges=ranges)
    msg.header.frame_id = 'laser'
    return msg


#: kind → (topic, message factory, QoS, rate [Hz]).
KINDS = {
    'poses_20k': ('obstacles', lambda: pose_array(20_000), 10, 10.0),
    'poses_10mb': ('obstacles', lambda: pose_array(TEN_MB // 56), 10, 2.0),
    'beams_20k': ('scan', lambda: cluster_scan(20_000), qos_profile_sensor_data, 10.0),
    'clusters_4096': ('scan', lambda: cluster_scan(4096), qos_profile_sensor_data, 10.0),
    'beams_10mb': ('scan', lambda: cluster_scan(TEN_MB // 4), qos_profile_sensor_data, 2.0),
}


def main(kind: str) -> None:
    topic, make, qos, rate = KINDS[kind]
    rclpy.init()
    node = rclpy.create_node('hostile_publisher')
    msg = make()
    pub = node.create_publisher(type(msg), topic, qos)
    node.create_timer(1.0 / rate, lambda: pub.publish(msg))
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main(sys.argv[1])
