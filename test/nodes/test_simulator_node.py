"""The ``simulator`` node in-process: odom + /clock from its own time, cmd_vel handling."""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt32

from hybrid_nav_ros.control.pipeline import yaw_from_quaternion
from hybrid_nav_ros.errors import ParameterError, WorldError
from hybrid_nav_ros.nodes.range_sensor_node import RangeSensorNode
from hybrid_nav_ros.nodes.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

#: Fast stepping so each test needs well under a second of simulated motion per wall second.
FAST = Parameter('real_time_factor', value=10.0)


def make_sim(ros, *extra: Parameter, world: str = 'robot_1_single') -> SimulatorNode:
    overrides = [Parameter('world', value=world), FAST, *extra]
    return ros.add(SimulatorNode(context=ros.context, parameter_overrides=overrides))


class Probe:
    """Records odom, /clock and ~/collisions; publishes cmd_vel of either type."""

    def __init__(self, ros, stamped: bool = False) -> None:
        self.node = ros.node('probe')
        self.odom: list[Odometry] = []
        self.clock: list[float] = []
        self.collisions: list[int] = []
        self.node.create_subscription(Odometry, 'odom', self.odom.append, 50)
        self.node.create_subscription(
            Clock, '/clock', lambda m: self.clock.append(m.clock.sec + 1e-9 * m.clock.nanosec), 50)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(
            UInt32, 'simulator/collisions', lambda m: self.collisions.append(m.data), latched)
        self.stamped = stamped
        self.pub = self.node.create_publisher(TwistStamped if stamped else Twist, 'cmd_vel', 10)

    def send(self, vx: float, vy: float = 0.0) -> None:
        twist = Twist()
        twist.linear.x, twist.linear.y = vx, vy
        if self.stamped:
            msg = TwistStamped(twist=twist)
            msg.header.frame_id = 'base_link'
            self.pub.publish(msg)
        else:
            self.pub.publish(twist)

    @property
    def x(self) -> float:
        return self.odom[-1].pose.pose.position.x

    def stamp(self, msg: Odometry) -> float:
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def test_odom_and_clock_follow_own_time_from_world_start(ros) -> None:
    make_sim(ros, world='robot_2_two')
    probe = Probe(ros)

    def clocked() -> list[float]:
        """Odom stamps from the first /clock the probe got on (discovery may match odom first)."""
        return [t for t in map(probe.stamp, probe.odom) if probe.clock and t >= probe.clock[0]]

    def everything_asserted_arrived() -> bool:
        # odom, /clock and the latched collision count are separate topics, delivered in any
        # order: wait for 20 clocked odometry messages, the clock of each, and the count
        clocks = set(probe.clock)
        return (len(clocked()) >= 20 and bool(probe.collisions)
                and all(t in clocks for t in clocked()))

    assert ros.spin_until(everything_asserted_arrived)
    stamps = [probe.stamp(m) for m in probe.odom]
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert steps == pytest.approx([0.01] * len(steps), abs=1e-9)   # one 100 Hz step each
    assert set(clocked()) <= set(probe.clock)                        # odom stamped with /clock
    first = probe.odom[0]
    assert (first.header.frame_id, first.child_frame_id) == ('odom', 'base_link')
    assert (first.pose.pose.position.x, first.pose.pose.position.y) == (0.0, 0.0)
    q = first.pose.pose.orientation
    assert yaw_from_quaternion(q.x, q.y, q.z, q.w) == 0.0
    assert probe.collisions == [0]


def test_command_moves_robot_and_times_out_to_zero(ros) -> None:
    make_sim(ros, Parameter('cmd_timeout_s', value=0.2))
    probe = Probe(ros)
    assert ros.spin_until(lambda: probe.odom and probe.pub.get_subscription_count() > 0)
    probe.send(0.0, 0.25)
    assert ros.spin_until(lambda: probe.odom[-1].twist.twist.linear.y == 0.25)
    moving_since = probe.stamp(probe.odom[-1])
    assert ros.spin_until(lambda: probe.odom[-1].twist.twist.linear.y == 0.0)
    held = probe.stamp(probe.odom[-1]) - moving_since
    assert 0.15 <= held <= 0.25                                   # the 0.2 s sim-time timeout
    y_stop = probe.odom[-1].pose.pose.position.y
    assert y_stop == pytest.approx(0.25 * (held + 0.01), abs=0.0051)
    count = len(probe.odom)
    assert ros.spin_until(lambda: len(probe.odom) >= count + 10)
    assert probe.odom[-1].pose.pose.position.y == y_stop          # stays stopped
    assert probe.odom[-1].pose.pose.position.x == 0.0


@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_non_finite_command_is_rejected(ros, bad: float) -> None:
    sim = make_sim(ros)
    probe = Probe(ros)
    assert ros.spin_until(lambda: probe.odom and probe.pub.get_subscription_count() > 0)
    probe.send(0.3)
    assert ros.spin_until(lambda: probe.x > 0.02)
    probe.send(bad)
    assert ros.spin_until(lambda: sim.sim.rejected_commands == 1)
    t_reject = sim.sim.t
    assert ros.spin_until(lambda: probe.stamp(probe.odom[-1]) >= t_reject + 0.05)
    latest = [m for m in probe.odom if probe.stamp(m) > t_reject + 0.005]   # half a step
    assert all(m.twist.twist.linear.x == 0.0 for m in latest)
    assert len({m.pose.pose.position.x for m in latest}) == 1
    assert all(math.isfinite(m.pose.pose.position.x) for m in probe.odom)


def test_stamped_mode_takes_twist_stamped(ros) -> None:
    make_sim(ros, Parameter('enable_stamped_cmd_vel', value=True))
    probe = Probe(ros, stamped=True)
    assert ros.spin_until(lambda: probe.odom and probe.pub.get_subscription_count() > 0)
    probe.send(0.3)
    assert ros.spin_until(lambda: probe.x > 0.02)
    assert probe.odom[-1].twist.twist.linear.x == 0.3


def test_collision_is_counted_and_robot_not_moved_out(ros) -> None:
    sim = make_sim(ros, Parameter('cmd_timeout_s', value=5.0))   # obstacle at x = 1.4, r 0.5
    probe = Probe(ros)
    assert ros.spin_until(lambda: probe.odom and probe.pub.get_subscription_count() > 0)
    probe.send(1.0)
    assert ros.spin_until(lambda: probe.collisions[-1:] == [1], timeout=30.0)
    assert ros.spin_until(lambda: probe.x > 1.0, timeout=30.0)
    assert probe.collisions == [0, 1]
    assert sim.sim.min_clearance_m < 0.0
    xs = [m.pose.pose.position.x for m in probe.odom]
    assert all(b >= a for a, b in zip(xs, xs[1:]))                 # no jump back out


def test_real_time_factor_sets_wall_period_and_updates_live(ros) -> None:
    sim = make_sim(ros, Parameter('sim_rate_hz', value=50.0))
    assert sim._timer.timer_period_ns == round(1e9 / (50.0 * 10.0))
    assert sim.set_parameters([Parameter('real_time_factor', value=2.0)])[0].successful
    probe = Probe(ros)
    assert ros.spin_until(lambda: len(probe.odom) >= 2)
    assert sim._timer.timer_period_ns == round(1e9 / (50.0 * 2.0))
    result = sim.set_parameters([Parameter('real_time_factor', value=-1.0)])[0]
    assert not result.successful and 'real_time_factor' in result.reason
    read_only = sim.set_parameters([Parameter('sim_rate_hz', value=10.0)])[0]
    assert not read_only.successful


def test_bad_parameters_and_world_fail_construction(ros) -> None:
    with pytest.raises(ParameterError, match='sim_rate_hz'):
        SimulatorNode(context=ros.context, parameter_overrides=[
            Parameter('sim_rate_hz', value=0.0)])
    with pytest.raises(WorldError, match='no_such_world'):
        SimulatorNode(context=ros.context, parameter_overrides=[
            Parameter('world', value='no_such_world')])


def test_second_simulator_and_its_sensor_follow_the_shared_clock(ros) -> None:
    """Robot 2 (``publish_clock:=false``, namespace robot2) stamps odom and scans by /clock."""
    leader = make_sim(ros, world='robot_2_two')
    # the follower starts later: its own step count lags the shared clock (the 47 s of issue 13)
    probe = Probe(ros)
    assert ros.spin_until(lambda: len(probe.clock) >= 50)
    follower = ros.add(SimulatorNode(
        context=ros.context, namespace='robot2', parameter_overrides=[
            Parameter('world', value='robot_1_single'), FAST,
            Parameter('publish_clock', value=False)]))
    sensor = ros.add(RangeSensorNode(
        context=ros.context, namespace='robot2', parameter_overrides=[
            Parameter('use_sim_time', value=True), Parameter('world', value='robot_1_single')]))
    odom2: list[Odometry] = []
    scans2: list[LaserScan] = []
    probe.node.create_subscription(Odometry, '/robot2/odom', odom2.append, 50)
    probe.node.create_subscription(LaserScan, '/robot2/scan', scans2.append,
                                   qos_profile_sensor_data)
    assert ros.spin_until(lambda: len(odom2) >= 30 and len(scans2) >= 3)
    assert follower._timer is None and leader._timer is not None
    clocks = set(round(t * 1e9) for t in probe.clock)
    stamps = [round(probe.stamp(m) * 1e9) for m in odom2]
    assert stamps[0] >= 0.5e9                         # the shared time, not its own t from 0
    assert set(stamps) <= clocks                      # every stamp is a tick of /clock
    assert all(b - a == 10_000_000 for a, b in zip(stamps, stamps[1:]))   # one step each
    assert follower.sim.t < stamps[-1] * 1e-9         # while its own time started at zero
    scan_stamps = {round(probe.stamp(s) * 1e9) for s in scans2}
    assert scan_stamps <= set(stamps)                 # the sensor stamps with those poses
    assert sensor.get_clock().now().nanoseconds > 0


def test_follower_waits_for_the_first_clock(ros) -> None:
    follower = make_sim(ros, Parameter('publish_clock', value=False))
    probe = Probe(ros)
    ros.spin_for(0.3)
    assert probe.odom == [] and follower.sim.steps == 0
