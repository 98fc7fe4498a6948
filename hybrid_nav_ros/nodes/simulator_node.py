"""``simulator`` node: the robot of :mod:`..sim.pointmass` behind cmd_vel → odom + /clock.

Robot (read-only ``robot_model``): ``holonomic``, the point mass (cmd_vel linear.x/y, the
yaw stays ``start_yaw_rad``); or ``unicycle``, a differential-drive base (controller.md §7)
that takes linear.x = v and angular.z = ω, with the limits of the ``unicycle.*`` parameters
(UnicycleParams: v_max, omega_max, acceleration limits live; robot radius and margin fixed).

Topics (relative names, so ``-r __ns:=/robot1`` namespaces everything but ``/clock``):

* ``cmd_vel`` ← ``geometry_msgs/Twist``, or ``TwistStamped`` when the read-only parameter
  ``enable_stamped_cmd_vel`` is true (one type only, as Nav2's loopback simulator does).
* ``odom`` → ``nav_msgs/Odometry`` once per step: frame ``odom`` (= the world frame of the
  world file), child ``base_link``, the true orientation (yaw quaternion), twist in the body
  frame = the velocity applied over the step, (vx, vy, 0) or (v, 0, ω) (zero after
  ``cmd_timeout_s`` without a command, or after a rejected one).
* ``/clock`` → ``rosgraph_msgs/Clock`` once per step, when ``publish_clock`` is true.
* ``/tf`` → ``tf2_msgs/TFMessage`` once per step: ``odom → base_link`` from the true pose with
  the odometry's stamp (:mod:`.tf_broadcast`; without tf2_msgs, one log line and no TF).
* ``~/collisions`` → ``std_msgs/UInt32``, transient-local: the number of entries into a true
  obstacle disk so far (for the unicycle: body contact with a physical obstacle); each new
  one is also logged as a warning.

Time, with ``publish_clock`` true: the simulator owns simulated time and never reads ROS
time. A steady (wall) timer with period ``1/(sim_rate_hz * real_time_factor)`` advances the
simulation by one step of ``1/sim_rate_hz`` per callback, so ``real_time_factor`` > 1 runs
faster than real time; nodes with ``use_sim_time:=true`` follow ``/clock``. If the machine
cannot keep up, rcl skips the missed timer periods and the simulation just runs slower; the
step stays the same.

Time, with ``publish_clock`` false (a second robot in the same scene): the simulator follows
``/clock`` instead (:class:`~..sim.clock_follower.ClockFollower`). It has no wall timer;
each ``/clock`` message advances it by the whole steps that bring it up to that time, and
its odometry and TF carry stamps of that shared time base (``real_time_factor`` then has no
effect: the clock's source sets the pace). Nothing moves until the first ``/clock``.
"""

from __future__ import annotations

import sys
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import UInt32

from .node_main import run_node
from .ros_params import DataclassParameters
from .tf_broadcast import TfBroadcaster, odom_transforms
from ..control.unicycle_mapping import UnicycleParams
from ..sim.clock_follower import FIRST_CLOCK, ClockFollower
from ..sim.pointmass import PointMassSim, SimulatorParams, StepResult, yaw_to_quaternion
from ..sim.unicycle_model import UnicycleSim
from ..sim.worlds import World, load_world

#: ``~/collisions`` keeps its last value for late subscribers (a supervisor, bringup).
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A follower's /clock subscription: best effort matches reliable and best-effort sources.
CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


class SimulatorNode(Node):
    """Steps a :class:`PointMassSim` of the configured world and publishes its state."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__('simulator', **node_kwargs)
        self._ros_params = DataclassParameters(self)
        self._binding = self._ros_params.declare(SimulatorParams())
        params = self._binding.value
        self.world: World = load_world(params.world)
        self._unicycle = (self._ros_params.declare(UnicycleParams(), 'unicycle.')
                          if params.robot_model == 'unicycle' else None)
        self.sim = self._make_sim(params)
        self._stamped = params.enable_stamped_cmd_vel
        self._odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self._tf = TfBroadcaster(self)
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', 10)
                           if params.publish_clock else None)
        self._collisions_pub = self.create_publisher(UInt32, '~/collisions', LATCHED)
        self._collisions_pub.publish(UInt32(data=0))
        self.create_subscription(TwistStamped if self._stamped else Twist, 'cmd_vel',
                                 self._on_cmd_vel, 10)
        self._wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.follower: ClockFollower | None = None
        if params.publish_clock:
            self._timer = self._start_timer(params)
            if self.get_parameter('use_sim_time').value:
                self.get_logger().warning('use_sim_time is ignored: the simulator publishes '
                                          'its own time on /clock and never follows it')
        else:
            self._timer = None
            self.follower = ClockFollower(params.step_s)
            self.create_subscription(ClockMsg, '/clock', self._on_clock, CLOCK_QOS)
        self.get_logger().info(
            f'world {self.world.name!r} from {self.world.source}: {params.robot_model} robot '
            f'at {self.world.start}, yaw {params.start_yaw_rad:g}, '
            f'{len(self.world.obstacles)} obstacles, {params.sim_rate_hz:g} Hz x '
            f'{params.real_time_factor:g} real time, cmd_vel as '
            f'{"TwistStamped" if self._stamped else "Twist"}, '
            f'{"publishing /clock" if params.publish_clock else "following /clock"}')

    def _make_sim(self, params: SimulatorParams) -> PointMassSim:
        """The point mass, or the unicycle with the declared UnicycleParams."""
        args = (self.world.start, self.world.obstacles, params.step_s, params.cmd_timeout_s)
        if self._unicycle is None:
            return PointMassSim(*args, yaw=params.start_yaw_rad)
        return UnicycleSim(*args, self._unicycle.value, yaw=params.start_yaw_rad)

    @property
    def params(self) -> SimulatorParams:
        """The validated parameters currently in force."""
        return self._binding.value

    def _start_timer(self, params: SimulatorParams):
        return self.create_timer(params.wall_period_s, self._on_timer, clock=self._wall_clock)

    def _on_cmd_vel(self, msg: Twist | TwistStamped) -> None:
        twist = msg.twist if self._stamped else msg
        fields = (twist.linear.x, twist.linear.y, twist.linear.z,
                  twist.angular.x, twist.angular.y, twist.angular.z)
        if not self.sim.set_command(fields):
            self.get_logger().warning(
                f'rejected a non-finite cmd_vel {fields}; applying zero '
                f'({self.sim.rejected_commands} rejected so far)', throttle_duration_sec=1.0)

    def _on_timer(self) -> None:
        self._apply_parameter_update()
        result = self.sim.step()
        stamp = Time(nanoseconds=round(result.t * 1e9)).to_msg()
        self._clock_pub.publish(ClockMsg(clock=stamp))   # before odom: clocks lead stamps
        self._publish_step(result, stamp)

    def _on_clock(self, msg: ClockMsg) -> None:
        """Follower: make the steps that bring the simulation up to the shared clock."""
        self._apply_parameter_update()
        due = self.follower.steps_due(Time.from_msg(msg.clock).nanoseconds, self.sim.steps)
        if due.reanchored and due.reanchored != FIRST_CLOCK:
            self.get_logger().warning(f'following /clock: {due.reanchored}; stamps re-anchored '
                                      'to it without simulating the gap')
        for _ in range(due.steps):
            result = self.sim.step()
            self._publish_step(result, self._follower_stamp())

    def _follower_stamp(self):
        return Time(nanoseconds=self.follower.stamp_ns(self.sim.steps)).to_msg()

    def _publish_step(self, result: StepResult, stamp) -> None:
        """Odometry and TF of one step, both with ``stamp``; a new collision is reported."""
        self._odom_pub.publish(self._odometry(result, stamp))
        self._tf.publish(odom_transforms(stamp, (result.x[0], result.x[1], self.sim.yaw)))
        if result.new_collision:
            self._collisions_pub.publish(UInt32(data=self.sim.collisions))
            self.get_logger().warning(
                f'collision #{self.sim.collisions} at t = {result.t:.3f} s, x = '
                f'({result.x[0]:.3f}, {result.x[1]:.3f}): entered a true '
                f'{"obstacle with the robot body" if self._unicycle else "obstacle disk"} by '
                f'{-result.clearance:.4f} m')

    def _apply_parameter_update(self) -> None:
        """Live updates (cmd_timeout_s, real_time_factor, unicycle limits) from the bridge."""
        robot = None if self._unicycle is None else self._unicycle.take_update()
        if robot is not None:
            self.sim.set_robot(robot)
        new = self._binding.take_update()
        if new is None:
            return
        self.sim.cmd_timeout_s = new.cmd_timeout_s
        if self._timer is not None and new.wall_period_s != self._timer.timer_period_ns * 1e-9:
            self.destroy_timer(self._timer)
            self._timer = self._start_timer(new)

    def _odometry(self, result: StepResult, stamp) -> Odometry:
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = result.x
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = yaw_to_quaternion(self.sim.yaw)
        msg.twist.twist.linear.x, msg.twist.twist.linear.y = result.applied_body
        msg.twist.twist.angular.z = result.wz
        return msg


def main(args: list[str] | None = None) -> int:
    """Console script ``simulator``."""
    return run_node('simulator', SimulatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
