"""ROS 2 controller node: odom + scan (or PoseArray) + goal → cmd_vel through the hybrid automaton.

Everything between messages and the core lives in :class:`~..control.pipeline.ControlPipeline`;
this node only converts messages and parameters (controller.md §8.2, §8.8):

Subscriptions (relative names): ``odom`` (nav_msgs/Odometry, reliable 10), ``scan``
(sensor_msgs/LaserScan, sensor-data QoS, frame must be ``laser_frame_id``), ``goal_pose``
(PoseStamped, depth 5, frame must be ``frame_id``; its orientation only matters to a unicycle
with ``unicycle.align_goal_yaw``), ``obstacles`` (PoseArray of centres in ``frame_id``). Only
the topics of the configured ``obstacle_source`` are subscribed (a PoseArray is never even
decoded with ``obstacle_source:=scan``), and scans and PoseArrays arrive serialized: one larger
than any message within ``max_scan_beams`` / ``max_pose_array_poses`` is rejected by its size,
before decoding (bounded work per message, whatever arrives).
Publications: ``cmd_vel`` (Twist, or TwistStamped in ``base_frame_id`` when
``enable_stamped_cmd_vel``), ``~/state`` (std_msgs/String JSON each tick), ``~/markers``
(MarkerArray in ``frame_id``, only while subscribed), ``/diagnostics`` (about 1 Hz).
Global plan (issue 15): subscribes ``plan`` (nav_msgs/Path in ``frame_id``, reliable and
volatile, so it matches both Nav2's volatile ``plan`` and the planner node's latched one;
another frame is rejected with the reason),
publishes ``~/status`` (std_msgs/String JSON each tick, transient local depth 1: status
NAVIGATING | REACHED | BLOCKED | STUCK | INFEASIBLE | RECOVERING | FAILED | IDLE | STOPPED,
reason, recoveries, carrot changes, ...; see ControlPipeline.status_dict) and ``replan``
(std_msgs/Empty, once per recovery while a plan is followed: the planner node replans).
Their parameters are CarrotParams under ``carrot.``, ProgressParams under ``progress.`` and
RecoveryParams under ``recovery.`` (all live).
Parameters: ``profile`` (read-only; base values of ControllerParams before overrides),
``robot_model`` (read-only: ``holonomic`` point mass, cmd_vel linear.x/linear.y; or
``unicycle``, controller.md §7, cmd_vel linear.x/angular.z only, with UnicycleParams under
``unicycle.``), every ControllerParams field, SafetyParams fields, ScanParams fields under
``scan.``, ``enable_stamped_cmd_vel``, ``frame_id``, ``base_frame_id`` (read-only) and
``goal_x``/``goal_y`` (initial goal, NaN = none), CommandWatchParams (``stall_*``,
``no_subscriber_timeout_s``), the collision gate's GateParams under ``gate.`` (``gate.enabled``
read-only; ``gate.stop_margin_m`` must not exceed ``safety_margin``, checked at start and on
every live update) and the growth of moving tracks, MovingParams, under ``moving.``. With
``obstacle_source:=obstacles`` there is no scan, so the gate has no returns and passes.
``/diagnostics`` adds the gate's interventions, last reason and scale; ``~/markers`` draws the
obstacles as capsules, the boundary of the active H_q and the velocity of moving tracks.
``control_rate_hz`` is read-only, so the timer never needs re-creating.

Time: the control tick runs on ROS time, so ``use_sim_time`` works. A second timer on the
steady (wall) clock runs every control period whatever ROS time does: when no tick ran for
``clock_timeout_s`` of wall time (``/clock`` lost or never started) it publishes the zero
command (:meth:`ControlPipeline.watchdog`), and it keeps the executor waking up, so SIGINT and
SIGTERM are served even with ``use_sim_time:=true`` and no ``/clock`` at all. With sim time
and no ``/clock`` after a few seconds of wall time the node also warns.

Nothing executing the commands is reported (:mod:`~..control.command_watch`, throttled
warnings): ``cmd_vel`` matched by no subscriber while commanding motion (naming
``enable_stamped_cmd_vel`` when the topic's subscribers take the other type), and odometry
that does not move under non-zero commands.

QoS: every subscription and publication accepts ``qos_overrides`` parameters (rclpy
``QoSOverridingOptions.with_default_policies()``: history, depth, reliability; read-only,
named by the resolved topic), e.g. ``-p qos_overrides./odom.subscription.reliability:=
best_effort`` for a best-effort odometry source (in a namespace: ``/robot1/odom``).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseArray, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import LaserScan
from std_msgs.msg import ColorRGBA, Empty, String
from visualization_msgs.msg import Marker, MarkerArray

from .node_main import run_node
from .ros_params import DataclassParameters
from ..control.automaton import Mode
from ..control.carrot import CarrotParams
from ..control.command_watch import TWIST, TWIST_STAMPED, CommandWatch, CommandWatchParams
from ..control.params import PROFILES, param_field, profile
from ..control.geometry import capsule_outline
from ..control.moving import MovingParams
from ..control.pipeline import (FAILED, ROBOT_MODELS, Command, ControlPipeline, SafetyParams,
                                SupervisionParams, check_gate_margin, default_gate,
                                warm_up_kernels, yaw_from_quaternion)
from ..control.progress import ProgressParams
from ..control.recovery import RecoveryParams
from ..control.unicycle_mapping import UnicycleParams, feasibility_warnings
from ..errors import ParameterError
from ..perception.scan import ScanParams

NODE_NAME = 'controller'
DIAGNOSTICS_PERIOD_S = 1.0
#: Wall time after start-up before warning that use_sim_time is set but /clock is silent.
CLOCK_WARN_AFTER_S = 3.0
#: How long shutdown waits for every reliable cmd_vel subscriber to acknowledge the zero
#: command: a sample the transport dropped is only resent while the writer lives (§3.3).
STOP_ACK_TIMEOUT_S = 1.0
#: Bytes of a serialized message besides its variable-length items: CDR encapsulation,
#: header stamp, frame_id (up to a few KB: no real frame name is longer) and fixed fields.
MESSAGE_SLACK_BYTES = 4096
#: Serialized bytes per beam of a LaserScan: a float32 range and a float32 intensity.
SCAN_BEAM_BYTES = 8
#: Serialized bytes per pose of a PoseArray: 3 + 4 float64.
POSE_BYTES = 56
#: Modes whose zero command is an error worth an ERROR diagnostic.
_ERROR_MODES = (Mode.BLOCKED.value, Mode.JUMP_LIMIT.value, FAILED)
#: ``~/status`` values that are worth a WARN diagnostic.
_WARN_STATUSES = ('STUCK', 'BLOCKED', 'INFEASIBLE', 'RECOVERING')
#: Latched (transient local) depth-1 QoS of ``~/status`` and of the planner node's ``plan``.
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The controller's ``plan`` subscription: reliable and volatile, compatible with volatile
#: (Nav2 planner_server) and transient-local (planner node) publishers alike.
PLAN_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
_OK_MODES = ('IDLE', Mode.REACHED.value)
#: Wall seconds between two repeats of one command-watch warning.
WATCH_WARN_PERIOD_S = 5.0


@dataclass(frozen=True)
class NodeSettings:
    """Structural settings of the controller node (read-only ROS parameters)."""

    enable_stamped_cmd_vel: bool = param_field(
        False, '', 'publish cmd_vel as TwistStamped (header.frame_id = base_frame_id) instead '
        'of Twist, as Nav2 enable_stamped_cmd_vel', dynamic=False)
    frame_id: str = param_field(
        'odom', '', 'world frame of odom, goal_pose, obstacles and markers (no tf2: goals in '
        'other frames are rejected)', dynamic=False)
    base_frame_id: str = param_field(
        'base_link', '', 'body frame of cmd_vel', dynamic=False)


def parameter_sets(profile_name: str, robot_model: str = 'holonomic'
                   ) -> list[tuple[str, Any]]:
    """(prefix, defaults) of every dataclass the node declares, in declaration order.

    A ``unicycle`` adds UnicycleParams under ``unicycle.``. Also the single source of the
    generated YAML files (tools.param_files). The gate's defaults follow the profile
    (:func:`~..control.pipeline.default_gate`: its stop margin within the profile's margin).
    """
    params = profile(profile_name)
    sets = [('', params), ('', SafetyParams()), ('scan.', ScanParams()),
            ('', NodeSettings()), ('', CommandWatchParams()), ('carrot.', CarrotParams()),
            ('progress.', ProgressParams()), ('recovery.', RecoveryParams()),
            ('gate.', default_gate(params)), ('moving.', MovingParams())]
    if check_robot_model(robot_model) == 'unicycle':
        sets.append(('unicycle.', UnicycleParams()))
    return sets


def check_robot_model(name: str) -> str:
    """``name`` if it is one of :data:`ROBOT_MODELS`, else :class:`ParameterError`."""
    if name not in ROBOT_MODELS:
        raise ParameterError('robot_model', f'choose one of {" | ".join(ROBOT_MODELS)}', name)
    return name


class ControllerNode(Node):
    """The hybrid obstacle-avoidance controller as a ROS 2 node (see module docstring)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self._declare_parameters()
        self.pipeline = ControlPipeline(
            self._ctl.value, self._scan_params.value, self._safety.value,
            None if self._unicycle is None else self._unicycle.value,
            gate=self._gate.value, moving=self._moving.value)
        self.pipeline.set_supervision(SupervisionParams(*(b.value for b in self._supervision)))
        self.get_logger().info(f'compiled kernels ready in {warm_up_kernels():.2f} s')
        self._warn_feasibility()
        self._set_initial_goal()
        self._watch = CommandWatch(self._watch_params.value)
        self._cmd_pub = self._publisher(TwistStamped if self._stamped else Twist, 'cmd_vel', 10)
        self._state_pub = self._publisher(String, '~/state', 10)
        self._marker_pub = self._publisher(MarkerArray, '~/markers', 10)
        self._diag_pub = self._publisher(DiagnosticArray, '/diagnostics', 10)
        self._status_pub = self._publisher(String, '~/status', LATCHED_QOS)
        self._replan_pub = self._publisher(Empty, 'replan', 10)
        self._subscription(Path, 'plan', self._on_plan, PLAN_QOS)
        self._subscription(Odometry, 'odom', self._on_odom, 10)
        self._subscription(PoseStamped, 'goal_pose', self._on_goal, 5)
        safety = self._safety.value
        if safety.uses_scan:
            self._subscription(LaserScan, 'scan', self._on_scan, qos_profile_sensor_data,
                               raw=True)
        if safety.uses_pose_array:
            self._subscription(PoseArray, 'obstacles', self._on_obstacles, 10, raw=True)
        self._ticks_since_diag = 0
        self._last_diag_t: float | None = None
        self._last_reason = ''
        self._timer = self.create_timer(self._ctl.value.dt, self._on_tick)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._started_wall = self._last_tick_wall = time.monotonic()
        self._clock_checked = False
        self._watchdog = self.create_timer(
            self._ctl.value.dt, self._on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _publisher(self, msg_type, topic: str, qos):
        """A publisher whose history, depth and reliability ``qos_overrides`` can change."""
        return self.create_publisher(
            msg_type, topic, qos,
            qos_overriding_options=QoSOverridingOptions.with_default_policies())

    def _subscription(self, msg_type, topic: str, callback, qos, raw: bool = False):
        """A subscription whose history, depth and reliability ``qos_overrides`` can change
        (``raw``: the callback gets the serialized bytes, checked by size before decoding)."""
        return self.create_subscription(
            msg_type, topic, callback, qos, raw=raw,
            qos_overriding_options=QoSOverridingOptions.with_default_policies())

    # -- parameters -----------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        """Profile first (it sets the defaults), then the dataclasses, then the initial goal."""
        name = self.declare_parameter('profile', 'robot', ParameterDescriptor(
            description=f'base parameter profile before overrides: {" | ".join(PROFILES)}',
            read_only=True)).value
        robot_model = check_robot_model(self.declare_parameter(
            'robot_model', 'holonomic', ParameterDescriptor(
                description='robot model: holonomic (point mass, cmd_vel linear.x/y) or '
                'unicycle (differential drive, cmd_vel linear.x/angular.z, controller.md §7)',
                additional_constraints=' | '.join(ROBOT_MODELS), read_only=True)).value)
        self._params = DataclassParameters(self)
        bindings = [self._params.declare(defaults, prefix)
                    for prefix, defaults in parameter_sets(name, robot_model)]
        self._ctl, self._safety, self._scan_params, settings, self._watch_params = bindings[:5]
        self._supervision = bindings[5:8]                   # carrot, progress, recovery
        self._gate, self._moving = bindings[8:10]
        self._unicycle = bindings[10] if robot_model == 'unicycle' else None
        self._params.add_check((self._gate, self._ctl), check_gate_margin)
        self._stamped = settings.value.enable_stamped_cmd_vel
        self._frame = settings.value.frame_id
        self._base_frame = settings.value.base_frame_id
        self._initial_goal = tuple(self.declare_parameter(
            f'goal_{axis}', math.nan, ParameterDescriptor(
                description=f'initial goal {axis} in frame_id [m]; NaN = no goal',
                read_only=True)).value for axis in 'xy')

    def _set_initial_goal(self) -> None:
        if all(math.isfinite(v) for v in self._initial_goal):
            self._report(self.pipeline.set_goal(*self._initial_goal))

    def _warn_feasibility(self) -> None:
        """Log why a unicycle may move slower than commanded (controller.md §7a speed check)."""
        if self._unicycle is not None:
            for text in feasibility_warnings(self._ctl.value, self._unicycle.value):
                self.get_logger().warning(text)

    def _apply_parameter_updates(self) -> None:
        """Hand validated live updates to the pipeline at the start of a tick."""
        pairs = [(self._ctl, self.pipeline.set_params),
                 (self._scan_params, self.pipeline.set_scan_params),
                 (self._safety, self.pipeline.set_safety),
                 (self._watch_params, lambda p: setattr(self._watch, 'params', p)),
                 (self._gate, self.pipeline.set_gate), (self._moving, self.pipeline.set_moving)]
        if self._unicycle is not None:
            pairs.append((self._unicycle, self.pipeline.set_robot))
        for binding, setter in pairs:
            update = binding.take_update()
            if update is not None:
                setter(update)
        updates = [b.take_update() for b in self._supervision]
        if any(u is not None for u in updates):
            self.pipeline.set_supervision(SupervisionParams(*(
                u if u is not None else b.value for u, b in zip(updates, self._supervision))))

    # -- inputs ---------------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        self._report(self.pipeline.on_odom(self._now_s(), p.x, p.y, yaw,
                                           stamp_ns=_stamp_ns(msg)))

    def _on_scan(self, raw: bytes) -> None:
        limit = MESSAGE_SLACK_BYTES + SCAN_BEAM_BYTES * self.pipeline.safety.max_scan_beams
        if len(raw) > limit:
            self._report(self.pipeline.reject_scan(
                self._now_s(), f'scan rejected undecoded: {len(raw)} bytes, more than any scan '
                f'of max_scan_beams = {self.pipeline.safety.max_scan_beams} beams'))
            return
        msg = deserialize_message(raw, LaserScan)
        reason = self.pipeline.on_scan(
            self._now_s(), msg.ranges, msg.angle_min, msg.angle_increment, msg.range_min,
            msg.range_max, angle_max=msg.angle_max, stamp_ns=_stamp_ns(msg),
            frame_id=msg.header.frame_id)
        self._report(reason)

    def _on_goal(self, msg: PoseStamped) -> None:
        if msg.header.frame_id != self._frame:
            self.get_logger().warning(
                f"goal rejected: frame '{msg.header.frame_id}' is not '{self._frame}' "
                '(no tf2 here; set the RViz fixed frame to the odom frame)')
            return
        p, q = msg.pose.position, msg.pose.orientation
        reason = self.pipeline.set_goal(p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
        if reason is None:
            self.get_logger().info(f'new goal ({p.x:.3f}, {p.y:.3f})')
        self._report(reason)

    def _on_plan(self, msg: Path) -> None:
        points = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
        reason = self.pipeline.set_plan(points, msg.header.frame_id, self._frame)
        if reason is None:
            self.get_logger().info(f'plan of {len(points)} poses')
        self._report(reason)

    def _on_obstacles(self, raw: bytes) -> None:
        at_least = (len(raw) - MESSAGE_SLACK_BYTES) // POSE_BYTES
        problem = self.pipeline.pose_cap_problem(at_least, 'at least ')
        if problem:
            self._report(self.pipeline.reject_obstacles(self._now_s(), f'{problem} (undecoded)'))
            return
        msg = deserialize_message(raw, PoseArray)
        if msg.header.frame_id != self._frame:
            self._report(f"obstacles rejected: frame '{msg.header.frame_id}' is not "
                         f"'{self._frame}'")
            return
        centres = [(pose.position.x, pose.position.y) for pose in msg.poses]
        self._report(self.pipeline.on_obstacles(self._now_s(), centres,
                                                stamp_ns=_stamp_ns(msg)))

    def _report(self, reason: str | None) -> None:
        """Log a rejected input, at most every 2 s per call site."""
        if reason:
            self.get_logger().warning(reason, throttle_duration_sec=2.0)

    # -- the tick -------------------------------------------------------------------------
    def _on_tick(self) -> None:
        self._apply_parameter_updates()
        t = self._now_s()
        command = self.pipeline.step(t)
        self._last_tick_wall = time.monotonic()
        self._publish_command(command)
        self._watch_commands(t, command)
        self._ticks_since_diag += 1
        self._log_reason(command.stop_reason)
        self._state_pub.publish(String(data=json.dumps(self.pipeline.state_dict(t))))
        self._status_pub.publish(String(data=json.dumps(self.pipeline.status_dict(t))))
        if self.pipeline.take_replan_request():
            self._replan_pub.publish(Empty())
        if self._marker_pub.get_subscription_count() > 0:
            self._publish_markers()

    def _on_watchdog(self) -> None:
        """Steady timer: zero command while ticks have stopped (module docstring, Time)."""
        self._check_clock()
        command = self.pipeline.watchdog(time.monotonic() - self._last_tick_wall)
        if command is None:
            return
        self._publish_command(command)
        self._log_reason('no control tick (ROS time stopped)', command.stop_reason)

    def _log_reason(self, reason: str, text: str | None = None) -> None:
        """Log the zero command's reason when it changes (``text``: what to log, if longer).

        At most one line a second: inputs that alternate good and bad (a hostile publisher)
        must not flood the log; ``~/state`` carries every tick's reason.
        """
        if reason != self._last_reason:
            if reason:
                self.get_logger().info(f'zero command: {text or reason}',
                                       throttle_duration_sec=1.0)
            self._last_reason = reason

    def _publish_command(self, command: Command) -> None:
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.angular.z = command.vx, command.vy, command.wz
        if self._stamped:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self._base_frame
            self._cmd_pub.publish(msg)
        else:
            self._cmd_pub.publish(twist)

    def _watch_commands(self, t: float, command: Command) -> None:
        """Warn (throttled) when nothing executes the commands (control.command_watch)."""
        pose = None if self.pipeline.pose is None else self.pipeline.pose.value
        moving = command.speed > 0.0 or command.wz != 0.0
        infos = (self.get_subscriptions_info_by_topic(self._cmd_pub.topic_name)
                 if moving and self._cmd_pub.get_subscription_count() == 0 else [])
        unmatched = self._watch.unmatched(
            t, moving, self._cmd_pub.get_subscription_count(),
            TWIST_STAMPED if self._stamped else TWIST, [i.topic_type for i in infos])
        if unmatched:
            self.get_logger().warning(unmatched, throttle_duration_sec=WATCH_WARN_PERIOD_S)
        stalled = self._watch.stalled(t, pose, command.speed, abs(command.wz))
        if stalled:
            self.get_logger().warning(stalled, throttle_duration_sec=WATCH_WARN_PERIOD_S)

    def publish_stop(self) -> bool:
        """Publish a zero command and wait until it is acknowledged (controller.md §8.8).

        Called on shutdown right before the node is destroyed. DDS resends a reliable sample
        the transport lost (a full shared-memory port on a loaded machine) only while the
        writer exists, so without the wait a robot could keep its last non-zero command.
        Returns whether every matched subscriber acknowledged within STOP_ACK_TIMEOUT_S.
        """
        self._publish_command(Command.stop('STOPPED', 'shutdown'))
        acked = self._cmd_pub.wait_for_all_acked(Duration(seconds=STOP_ACK_TIMEOUT_S))
        if not acked:
            self.get_logger().warning(
                f'zero command not acknowledged by every cmd_vel subscriber within '
                f'{STOP_ACK_TIMEOUT_S} s')
        return acked

    # -- debug and health output ------------------------------------------------------------
    def _publish_markers(self) -> None:
        overlay = self.pipeline.overlay()
        if overlay is None:
            return
        stamp = self.get_clock().now().to_msg()
        lifetime = Duration(seconds=3.0 * self._ctl.value.dt).to_msg()

        def marker(ns: str, kind: int, rgba: tuple[float, ...], scale: tuple[float, ...],
                   points=None, at=None) -> Marker:
            m = Marker(ns=ns, id=0, type=kind, action=Marker.ADD, lifetime=lifetime,
                       color=ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
            m.header.frame_id, m.header.stamp = self._frame, stamp
            m.scale.x, m.scale.y, m.scale.z = scale
            m.pose.orientation.w = 1.0
            if at is not None:
                m.pose.position.x, m.pose.position.y = float(at[0]), float(at[1])
            if points is not None:
                m.points = [Point(x=float(a), y=float(b)) for a, b in points]
            return m

        r = overlay.detection_radius
        markers = [
            marker('target', Marker.SPHERE, (0.1, 0.8, 0.1, 1.0), (0.15, 0.15, 0.15),
                   at=overlay.target),
            marker('detection', Marker.CYLINDER, (0.2, 0.4, 1.0, 0.15), (2 * r, 2 * r, 0.01),
                   at=overlay.robot),
            marker('velocity', Marker.ARROW, (0.1, 0.9, 0.1, 1.0), (0.03, 0.06, 0.06),
                   points=[overlay.robot, (overlay.robot[0] + overlay.u[0],
                                           overlay.robot[1] + overlay.u[1])]),
        ]
        if overlay.ell is not None:
            markers.append(marker('ell', Marker.SPHERE, (0.9, 0.2, 0.1, 1.0), (0.1, 0.1, 0.1),
                                  at=overlay.ell))
            markers.append(marker('wedge', Marker.LINE_STRIP, (0.9, 0.5, 0.1, 1.0),
                                  (0.02, 0.0, 0.0), points=overlay.wedge.tolist()))
        markers += self._obstacle_markers(overlay, marker)
        self._marker_pub.publish(MarkerArray(markers=markers))

    def _obstacle_markers(self, overlay, marker) -> list[Marker]:
        """The obstacles the automaton saw as capsule outlines (ns ``obstacles``, one id each)
        and an arrow of 1 s of travel for each moving track (ns ``track_velocity``)."""
        out: list[Marker] = []
        seen = overlay.obstacles
        if seen is None:
            return out
        slow = self.pipeline.moving.min_speed_mps
        for k in range(len(seen)):
            centre, half = seen.centres[k], seen.half_axes[k]
            m = marker('obstacles', Marker.LINE_STRIP, (0.8, 0.1, 0.8, 0.9), (0.02, 0.0, 0.0),
                       points=capsule_outline(centre, half, float(seen.radii[k])).tolist())
            m.id = k
            out.append(m)
            vx, vy = overlay.velocities[k]
            if math.hypot(vx, vy) >= max(slow, 1e-3):
                arrow = marker('track_velocity', Marker.ARROW, (1.0, 0.6, 0.0, 1.0),
                               (0.03, 0.06, 0.06),
                               points=[centre, (centre[0] + vx, centre[1] + vy)])
                arrow.id = k
                out.append(arrow)
        return out

    def _publish_diagnostics(self) -> None:
        t = self._now_s()
        rate = (math.nan if self._last_diag_t is None or t <= self._last_diag_t
                else self._ticks_since_diag / (t - self._last_diag_t))
        self._last_diag_t, self._ticks_since_diag = t, 0
        command = self.pipeline.last_command
        mode = 'NONE' if command is None else command.mode
        reason = '' if command is None else command.stop_reason
        nav = self.pipeline.status_dict(t)
        level = (DiagnosticStatus.ERROR if mode in _ERROR_MODES
                 else DiagnosticStatus.WARN if nav['status'] in _WARN_STATUSES
                 else DiagnosticStatus.OK if not reason or mode in _OK_MODES
                 else DiagnosticStatus.WARN)
        ages = self.pipeline.ages(t)
        values = {
            'control_rate_hz': _fmt(rate), 'control_rate_target_hz': _fmt(
                self.pipeline.params.control_rate_hz),
            **{f'{k}_age_s': _fmt(v) for k, v in ages.items()},
            'mode': mode, 'stop_reason': reason,
            'last_rejected_parameter_update': self._params.last_rejection or '',
            'status': nav['status'], 'status_reason': nav['reason'] or '',
            'recoveries': str(nav['recoveries']), 'carrot_changes': str(nav['carrot_changes']),
            'gate_interventions': str(self.pipeline.gate_interventions),
            'gate_last_reason': self.pipeline.gate_last_reason,
            'gate_scale': _fmt(1.0 if command is None else command.gate_scale),
        }
        status = DiagnosticStatus(
            level=level, name=f'{self.get_name()}: hybrid controller',
            message=reason or mode, hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def _check_clock(self) -> None:
        """Warn once if use_sim_time is set and /clock has not arrived (controller.md §8.6)."""
        if self._clock_checked or time.monotonic() - self._started_wall < CLOCK_WARN_AFTER_S:
            return
        self._clock_checked = True
        if self.get_parameter('use_sim_time').value and self.get_clock().now().nanoseconds == 0:
            self.get_logger().warning(
                f'use_sim_time is true but no /clock arrived in {CLOCK_WARN_AFTER_S:g} s: '
                'the controller publishes zero until a clock source (simulator, bag player) runs')


def _stamp_ns(msg: Odometry | LaserScan | PoseArray) -> int:
    """The message's header stamp in ns (reported in ``~/state`` as ``input_stamps``)."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _fmt(value: float | None) -> str:
    return 'never' if value is None else f'{value:.3f}'


def main(args: list[str] | None = None) -> int:
    """Run the node; on SIGINT/SIGTERM publish a zero command before exiting (§3.3).

    A bad parameter gives exit code 1 (``controller: error: ...``).
    """
    return run_node(NODE_NAME, ControllerNode, args, on_exit=ControllerNode.publish_stop,
                    failure_code=1)


if __name__ == '__main__':
    sys.exit(main())
