"""TF without tf2_ros: odom → base_link (simulator) and base_link → laser (range sensor).

tf2_msgs is not in the PyPI wheels, so both paths are covered whatever is installed:

* available: a stand-in ``tf2_msgs.msg`` module (a TFMessage with a ``transforms`` list of
  real geometry_msgs/TransformStamped) is injected through ``sys.modules``, and the
  publishers made for it record what the nodes publish (rclpy cannot create a DDS writer for
  a type without type support; every other topic of the nodes stays real);
* missing: ``tf2_msgs`` made unimportable; the nodes say so once and go on.
"""

from __future__ import annotations

import math
import sys
import types
from dataclasses import dataclass, field
from test.nodes.conftest import SimClock, sim_time_override

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from hybrid_nav_ros.nodes import tf_broadcast
from hybrid_nav_ros.nodes.range_sensor_node import RangeSensorNode
from hybrid_nav_ros.nodes.simulator_node import SimulatorNode
from hybrid_nav_ros.nodes.tf_broadcast import mount_transforms, odom_transforms
from hybrid_nav_ros.perception.laser import LaserMount

pytestmark = pytest.mark.ros


@dataclass
class FakeTFMessage:
    """Stand-in for tf2_msgs/TFMessage: ``geometry_msgs/TransformStamped[] transforms``."""

    transforms: list = field(default_factory=list)


class RecordingPublisher:
    """What the nodes published on a TF topic, with the QoS they asked for."""

    def __init__(self, topic: str, qos) -> None:
        self.topic, self.qos, self.messages = topic, qos, []

    def publish(self, msg) -> None:
        self.messages.append(msg)


@pytest.fixture
def fake_tf2(monkeypatch) -> dict[str, RecordingPublisher]:
    """Inject the stand-in tf2_msgs; returns topic → recording publisher."""
    package = types.ModuleType('tf2_msgs')
    module = types.ModuleType('tf2_msgs.msg')
    module.TFMessage = FakeTFMessage
    package.msg = module
    monkeypatch.setitem(sys.modules, 'tf2_msgs', package)
    monkeypatch.setitem(sys.modules, 'tf2_msgs.msg', module)
    publishers: dict[str, RecordingPublisher] = {}
    real = Node.create_publisher

    def create_publisher(self, msg_type, topic, qos, **kwargs):
        if msg_type is not FakeTFMessage:
            return real(self, msg_type, topic, qos, **kwargs)
        publishers[topic] = RecordingPublisher(topic, qos)
        return publishers[topic]
    monkeypatch.setattr(Node, 'create_publisher', create_publisher)
    return publishers


@pytest.fixture
def no_tf2(monkeypatch) -> None:
    """Make ``import tf2_msgs`` fail even on a full ROS install."""
    monkeypatch.setitem(sys.modules, 'tf2_msgs', None)
    monkeypatch.setitem(sys.modules, 'tf2_msgs.msg', None)


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_transforms_are_built_from_pose_and_mount() -> None:
    stamp = Odometry().header.stamp
    stamp.sec, stamp.nanosec = 12, 340
    (odom,) = odom_transforms(stamp, (1.0, -2.0, math.pi / 2))
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    assert odom.header.stamp == stamp
    t, r = odom.transform.translation, odom.transform.rotation
    assert (t.x, t.y, t.z) == (1.0, -2.0, 0.0)
    assert (r.x, r.y) == (0.0, 0.0)
    assert (r.z, r.w) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    (laser,) = mount_transforms(stamp, LaserMount(laser_x_m=0.1, laser_yaw_rad=math.pi))
    assert (laser.header.frame_id, laser.child_frame_id) == ('base_link', 'laser')
    assert laser.transform.translation.x == 0.1
    assert (laser.transform.rotation.z, laser.transform.rotation.w) == pytest.approx((1.0, 0.0))


def test_simulator_publishes_odom_to_base_link_with_the_odom_stamp(ros, fake_tf2) -> None:
    sim = ros.add(SimulatorNode(context=ros.context, parameter_overrides=[
        Parameter('world', value='robot_1_single'), Parameter('real_time_factor', value=10.0),
        Parameter('start_yaw_rad', value=0.5)]))
    probe = ros.node('probe')
    odom: list[Odometry] = []
    probe.create_subscription(Odometry, 'odom', odom.append, 50)
    cmd = probe.create_publisher(Twist, 'cmd_vel', 10)
    assert ros.spin_until(lambda: cmd.get_subscription_count() > 0)
    moving = Twist()
    moving.linear.x = 0.3
    cmd.publish(moving)
    assert ros.spin_until(lambda: len(odom) >= 20 and odom[-1].pose.pose.position.x > 0.0)
    pub = fake_tf2['/tf']
    assert pub.qos.durability == DurabilityPolicy.VOLATILE
    assert pub.qos.reliability == ReliabilityPolicy.RELIABLE and pub.qos.depth == 100
    by_stamp = {_stamp_ns(m.transforms[0].header.stamp): m.transforms[0] for m in pub.messages}
    assert all(len(m.transforms) == 1 for m in pub.messages)
    for msg in odom[-10:]:
        tf = by_stamp[_stamp_ns(msg.header.stamp)]            # one transform per odom stamp
        assert (tf.header.frame_id, tf.child_frame_id) == (msg.header.frame_id,
                                                           msg.child_frame_id)
        assert tf.transform.translation.x == msg.pose.pose.position.x
        assert tf.transform.translation.y == msg.pose.pose.position.y
        assert tf.transform.rotation == msg.pose.pose.orientation
    assert sim._tf.available


def test_range_sensor_latches_base_link_to_laser_from_its_mount(ros, fake_tf2) -> None:
    sensor = ros.add(RangeSensorNode(context=ros.context, parameter_overrides=[
        sim_time_override(), Parameter('world', value='robot_1_single'),
        Parameter('laser_x_m', value=0.12), Parameter('laser_yaw_rad', value=-0.3)]))
    clock = SimClock(ros)
    clock.watch(sensor)
    pub = fake_tf2['/tf_static']
    assert pub.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and pub.qos.depth == 1
    assert pub.qos.reliability == ReliabilityPolicy.RELIABLE
    (msg,) = pub.messages
    (tf,) = msg.transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ('base_link', 'laser')
    assert tf.transform.translation.x == 0.12 and tf.transform.translation.y == 0.0
    assert 2.0 * math.atan2(tf.transform.rotation.z, tf.transform.rotation.w) == \
        pytest.approx(-0.3)


def test_without_tf2_msgs_each_node_says_so_once_and_runs(ros, no_tf2, capfd) -> None:
    assert tf_broadcast.tf_message_type()[0] is None
    sim = ros.add(SimulatorNode(context=ros.context, parameter_overrides=[
        Parameter('world', value='robot_1_single'), Parameter('real_time_factor', value=10.0)]))
    sensor = ros.add(RangeSensorNode(context=ros.context, parameter_overrides=[
        Parameter('world', value='robot_1_single')]))
    probe = ros.node('probe')
    odom: list[Odometry] = []
    probe.create_subscription(Odometry, 'odom', odom.append, 50)
    assert ros.spin_until(lambda: len(odom) >= 30)
    assert not sim._tf.available and not sensor._tf_static.available
    assert not sim._tf.publish(odom_transforms(odom[-1].header.stamp, (0.0, 0.0, 0.0)))
    err = capfd.readouterr().err
    assert err.count('tf2_msgs cannot be imported') == 2, err
    assert 'no /tf is published' in err and 'no /tf_static is published' in err
