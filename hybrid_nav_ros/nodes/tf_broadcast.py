"""TF without tf2_ros python: ``tf2_msgs/TFMessage`` on ``/tf`` and ``/tf_static``.

A real Jazzy install has ``tf2_msgs``; the PyPI wheels this package also runs on do not. So
:class:`TfBroadcaster` imports the message type when it is created: if it exists, it
publishes exactly what ``tf2_ros``' broadcasters publish (``/tf``: reliable, volatile, depth
100; ``/tf_static``: reliable, transient local, depth 1, so late subscribers such as RViz get
the latched transforms); if not, it logs one line saying so and every :meth:`publish` is a
no-op, so the node goes on without TF.

Frames (REP-105): the simulator publishes ``odom → base_link`` from the true pose with the
stamp of its odometry; the range sensor, which owns the laser mount, publishes the static
``base_link → laser`` from :class:`~..perception.laser.LaserMount` and stamps its scans in
``laser``. The topics are absolute as in tf2_ros; a namespaced robot remaps them
(``-r /tf:=tf -r /tf_static:=tf_static``) to keep one TF tree per robot.
"""

from __future__ import annotations

import importlib
from typing import Any, Sequence

from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ..perception.laser import LaserMount
from ..sim.pointmass import yaw_to_quaternion

ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
LASER_FRAME = 'laser'
#: tf2_ros DynamicBroadcasterQoS and StaticBroadcasterQoS (Jazzy).
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


def planar_transform(stamp: Any, parent: str, child: str, x: float, y: float,
                     yaw: float) -> TransformStamped:
    """The transform of ``child`` in ``parent``: translation (x, y, 0), rotation yaw about z."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    msg.transform.translation.x, msg.transform.translation.y = float(x), float(y)
    msg.transform.rotation.z, msg.transform.rotation.w = yaw_to_quaternion(float(yaw))
    return msg


def odom_transforms(stamp: Any, pose: Sequence[float]) -> list[TransformStamped]:
    """``odom → base_link`` for the robot pose (x, y, yaw) at ``stamp`` (the odom stamp)."""
    return [planar_transform(stamp, ODOM_FRAME, BASE_FRAME, *pose[:3])]


def mount_transforms(stamp: Any, mount: LaserMount) -> list[TransformStamped]:
    """The static ``base_link → laser`` of the laser mount."""
    return [planar_transform(stamp, BASE_FRAME, LASER_FRAME, mount.laser_x_m, mount.laser_y_m,
                             mount.laser_yaw_rad)]


def tf_message_type() -> tuple[type | None, str]:
    """``tf2_msgs.msg.TFMessage``, or None and why it cannot be imported."""
    try:
        return importlib.import_module('tf2_msgs.msg').TFMessage, ''
    except (ImportError, AttributeError) as err:
        return None, f'{type(err).__name__}: {err}'


class TfBroadcaster:
    """Publishes TFMessages on ``/tf`` (``static`` false) or ``/tf_static`` (latched).

    ``available`` is False when tf2_msgs cannot be imported; the node then logged that once
    and :meth:`publish` does nothing.
    """

    def __init__(self, node: Node, static: bool = False) -> None:
        self.topic = '/tf_static' if static else '/tf'
        message_type, why = tf_message_type()
        self._type = message_type
        self._pub = None
        if message_type is None:
            node.get_logger().info(
                f'tf2_msgs cannot be imported ({why}): no {self.topic} is published '
                '(install ros-jazzy-tf2-msgs for TF); everything else runs')
            return
        self._pub = node.create_publisher(message_type, self.topic,
                                          TF_STATIC_QOS if static else TF_QOS)

    @property
    def available(self) -> bool:
        """True when the TFMessage type exists and the publisher was created."""
        return self._pub is not None

    def publish(self, transforms: list[TransformStamped]) -> bool:
        """Publish one TFMessage with ``transforms``; False (nothing sent) without tf2_msgs."""
        if self._pub is None:
            return False
        self._pub.publish(self._type(transforms=transforms))
        return True
