"""What the controller node does between its messages and the hybrid automaton (pure, no ROS).

:class:`ControlPipeline` holds the latest odometry pose, the obstacles derived from the latest
scan (or from a ``PoseArray``), the goal and the :class:`~.automaton.HybridController`; each
control tick :meth:`ControlPipeline.step` turns them into a body-frame :class:`Command`. The
controller node only converts messages to the arguments of ``on_odom``/``on_scan``/
``on_obstacles``/``set_goal`` and the :class:`Command` back to a Twist, so the offline
evaluation tool can replay recorded odom/scan through this class tick by tick exactly as the
node would. Times are seconds of ROS time (sim or bag time under ``use_sim_time``), taken
when a message is received (controller.md §8.6: receive time is robust to stamp offsets).

Safety rules (controller.md §8.8): missing or stale odometry or obstacle input, no goal, a
failed or malformed scan, BLOCKED, REACHED and JUMP_LIMIT all give a zero command with a
reason; non-finite inputs are rejected with a reason and the last good value is kept; the
returned command is always finite with speed ≤ v_max, checked on every tick.

Hardening (:class:`SafetyParams`, none of which can switch a check off): the work per message
is bounded before it is done, a scan over ``max_scan_beams`` beams, a scan giving more than
``max_scan_detections`` detections (before the tracker) and a PoseArray over
``max_pose_array_poses`` poses are rejected with a zero command; a scan must carry
``laser_frame_id``; :func:`scan_problem` applies REP-117 in full before perception (invalid
beams are never free space, a mostly −inf scan is a blinded sensor); :meth:`watchdog` is the
steady-clock check the node runs when ROS time stops.

Obstacle identity (controller.md §5.2): scan detections and PoseArray centres each go through
their own
:class:`~..perception.tracker.ObstacleTracker`, so ids follow obstacles by position whatever
the input order. In ``both`` mode the two track sets stay separate (a PoseArray and a scan of
the same world are different measurements) and :func:`merge_obstacles` joins them: PoseArray
tracks win, their ids shifted by :data:`POSE_ARRAY_ID_OFFSET`, and a scan track within the
association radius of one of them is dropped as the same obstacle.

Robot models: without :class:`~.unicycle_mapping.UnicycleParams` the robot is the holonomic
point mass (command ``(vx, vy)`` in base_link). With them it is a differential-drive base
(controller.md §7): the automaton runs with b_o inflated by the point offset l
(:func:`~.unicycle_mapping.inflated_params`), ticks at the controlled point
(:func:`~.unicycle_mapping.control_point`) on the perceived disks grown by l, and its u is
mapped to ``(v, ω)`` (:func:`~.unicycle_mapping.unicycle_command`); the command is then ``vx =
v``, ``vy = 0``, ``wz = ω``, checked against the body limits v_max and omega_max. Perception
(shape fit, tracking, PoseArray radii) is not grown by l: only the automaton sees the grown
capsules. Once the automaton reports REACHED for the controlled point, the
:class:`~.final_approach.FinalApproach` (mode ``APPROACH``) drives base_link onto the goal
and, if asked, turns it to the goal's yaw; REACHED then means base_link within
``goal_tolerance``. The holonomic point mass keeps its yaw, so a goal orientation is ignored.

Scan perception fits circles and segments of the surface the lidar sees and grows them by
ρ = robot radius + margin (``ControllerParams.inflation``); the tracker also estimates each
obstacle's velocity (``self.tracker.velocities()``, row for row with ``self.scan.value``).

Plans, STUCK and recovery: every tick goes through a :class:`~.supervisor.Supervisor` around
the automaton (created with it). :meth:`ControlPipeline.set_plan` hands it a global plan (a
polyline in the odom frame; another frame is rejected with the reason), whose carrot becomes
the automaton's target; :meth:`ControlPipeline.status_dict` is the machine-readable status
(``~/status``), and :meth:`ControlPipeline.take_replan_request` tells the node to ask the
planner for a new plan after a recovery.

Moving obstacles and the collision gate (REAL_WORLD R5): the automaton sees each moving scan
disk grown by min(τ·|v_i|, Δρ_max) (:mod:`~.moving`, :class:`~.moving.MovingParams`). The
last stage of :meth:`ControlPipeline.step`, after the hybrid tick, the unicycle mapping and the
final approach, is the collision gate (:mod:`~.gate`) on the valid returns of the latest
accepted scan: kept in odom with the pose the scan was placed with and brought into the
current base_link at each tick, so the robot's motion since the scan is accounted for; each
return inside a moving disk track carries the track's velocity, so the gate predicts it
forward. It scales (or stops) the translation, or yields to a moving return where stopping
would not avoid it, counts its interventions and reports them in the
:class:`Command` (``gate_reason``, ``gate_scale``); the mode stays the automaton's. With
``obstacle_source`` ``obstacles`` there is no scan, so the gate has no points and passes."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .automaton import HybridController, JumpEvent, Mode, TickResult
from .carrot import CarrotParams, in_sight
from ..compiled import kernel
from ..errors import HybridNavError, ParameterError
from .final_approach import APPROACH, ApproachCommand, FinalApproach
from .gate import GateParams, GateResult, clear_pass, gate_command, least_distance
from .geometry import CapsuleWedge, Obstacles, Vec, capsule_extra_margin
from .merging import merge_overlapping, nearest_of_overlapping
from .moving import MovingParams, any_moves, inflate_moving, return_velocities
from .params import ControllerParams, check_fields, param_field
from .pose_history import Pose, PoseHistory
from ..perception.tracker import ObstacleTracker
from ..perception.lidar_fit import beam_counts
from ..perception.scan import ScanError, ScanParams, extract_obstacles
from .progress import ProgressParams
from .recovery import RecoveryParams, Status
from .supervisor import Supervision, Supervisor
from .unicycle_mapping import (UnicycleParams, control_point, inflated_obstacles, inflated_params,
                               unicycle_command)

OBSTACLE_SOURCES = ('scan', 'obstacles', 'both')
#: Builds the tick law from (parameters, target): the hybrid automaton on the robot; the
#: offline benchmarks pass a baseline of the same tick interface to run it through the scan.
ControllerFactory = Callable[[ControllerParams, Sequence[float]], Any]
#: Robot models of the ROS loop: the point mass ẋ = u, or a differential-drive base (§7).
ROBOT_MODELS = ('holonomic', 'unicycle')
#: Ids of PoseArray obstacles in ``both`` mode start here, clear of the scan tracker's ids.
POSE_ARRAY_ID_OFFSET = 1_000_000
#: Relative slack of the speed check (saturation rescales in floating point).
SPEED_SLACK = 1e-9
#: Rounding allowance [m] of the bound on the gate points' distance (ControlPipeline.
#: _gate_least_distance): far above the 1e-13 m a distance of 100 m can round by.
GATE_BOUND_SLACK_M = 1e-9

STOPPED = 'STOPPED'     # the pipeline withheld the tick (inputs missing/stale/invalid)
IDLE = 'IDLE'           # no goal yet
RECOVERING = Status.RECOVERING.value     # backing off (a Command mode)
FAILED = Status.FAILED.value             # recoveries exhausted: stopped (a Command mode)


#: Upper bound [s] of every input timeout: beyond it a stale input is not a safety check any
#: more (0.3 m/s for 5 s is 1.5 m driven blind).
MAX_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class SafetyParams:
    """Watchdog settings of the controller: input timeouts, scan validity, caps, the source.

    None of them can switch a check off: every timeout is bounded away from 0 and above by
    :data:`MAX_TIMEOUT_S` (10 s for the PoseArray), every fraction lies strictly inside
    (0, 1] and every cap is finite, so a live update cannot disable the watchdog.
    """

    odom_timeout_s: float = param_field(
        0.5, 's', 'odometry older than this (ROS time) gives a zero command',
        low=0.0, low_open=True, high=MAX_TIMEOUT_S)
    scan_timeout_s: float = param_field(
        0.5, 's', 'a scan older than this (ROS time) gives a zero command',
        low=0.0, low_open=True, high=MAX_TIMEOUT_S)
    obstacles_timeout_s: float = param_field(
        1.0, 's', 'an obstacles PoseArray older than this (ROS time) gives a zero command',
        low=0.0, low_open=True, high=2.0 * MAX_TIMEOUT_S)
    clock_timeout_s: float = param_field(
        0.5, 's', 'wall (steady) time without a control tick after which a steady-clock '
        'watchdog publishes zero: ROS time stopped (/clock lost) or ticks starved',
        low=0.0, low_open=True, high=MAX_TIMEOUT_S)
    min_valid_fraction: float = param_field(
        0.5, '1', 'sensor failure when fewer than this fraction of the beams are valid '
        'readings (REP-117: a return in [range_min, range_max], +inf no return, -inf too '
        'close; NaN, 0, negative and other out-of-limits values are invalid)',
        low=0.0, low_open=True, high=1.0)
    max_too_close_fraction: float = param_field(
        0.9, '1', 'blinded (zero command) when more than this fraction of the beams reads -inf '
        '(an object closer than range_min, REP-117), e.g. a covered sensor; a passage '
        'narrower than 2 range_min legitimately reads -inf on more than half the beams',
        low=0.0, low_open=True, high=1.0, high_open=True)
    max_scan_beams: int = param_field(
        4096, '1', 'a scan with more beams is rejected (zero command) unprocessed: bounds the '
        'work per scan', low=1, high=65536)
    max_scan_detections: int = param_field(
        256, '1', 'a scan giving more obstacle detections than this is rejected (zero '
        'command) before the tracker: bounds the work per scan and per tick', low=1, high=4096)
    max_pose_array_poses: int = param_field(
        256, '1', 'an obstacles PoseArray with more poses is rejected (zero command) '
        'unprocessed: bounds the work per message and per tick', low=1, high=4096)
    laser_frame_id: str = param_field(
        'laser', '', 'frame_id every scan must carry (the laser frame whose mount the '
        'scan.laser_* parameters give; no tf2): a scan in another frame gives a zero command',
        dynamic=False)
    obstacle_source: str = param_field(
        'scan', '', "where obstacles come from: 'scan' (LaserScan on scan), 'obstacles' "
        "(PoseArray of centres on obstacles, ids tracked by position) or 'both' (merged); "
        'the topic of an unused source is not subscribed', dynamic=False)

    def __post_init__(self) -> None:
        if self.obstacle_source not in OBSTACLE_SOURCES:
            raise ParameterError('obstacle_source', f'must be one of {OBSTACLE_SOURCES}',
                                 self.obstacle_source)
        for name in ('max_scan_beams', 'max_scan_detections', 'max_pose_array_poses'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(name, 'expected an integer', value)
        if not self.laser_frame_id:
            raise ParameterError('laser_frame_id', 'must not be empty', self.laser_frame_id)
        check_fields(self)

    @property
    def uses_scan(self) -> bool:
        """True when scans feed the controller."""
        return self.obstacle_source in ('scan', 'both')

    @property
    def uses_pose_array(self) -> bool:
        """True when PoseArray obstacles feed the controller."""
        return self.obstacle_source in ('obstacles', 'both')


@dataclass(frozen=True)
class SupervisionParams:
    """The settings of plan following, the progress watchdog and recovery, together."""

    carrot: CarrotParams = dataclasses.field(default_factory=CarrotParams)
    progress: ProgressParams = dataclasses.field(default_factory=ProgressParams)
    recovery: RecoveryParams = dataclasses.field(default_factory=RecoveryParams)


@dataclass(frozen=True)
class Command:
    """One tick's output: body-frame velocity, and why.

    Holonomic point mass: ``vx, vy`` are in base_link (REP-103) and ``wz`` is always 0 (the
    point mass does not turn). Unicycle: ``vx = v``, ``vy = 0``, ``wz = ω``. ``u`` is the
    automaton's world-frame command (odom frame). ``stop_reason`` is empty while moving.
    """

    vx: float
    vy: float
    wz: float
    u: Vec
    mode: str
    tick: TickResult | None
    stop_reason: str
    gate_reason: str = ''          # what the collision gate did ('' = passed unchanged)
    gate_scale: float = 1.0        # the gate's scale s of the translation

    @classmethod
    def stop(cls, mode: str, reason: str, tick: TickResult | None = None) -> 'Command':
        """The zero command with its reason."""
        return cls(0.0, 0.0, 0.0, (0.0, 0.0), mode, tick, reason)

    @property
    def speed(self) -> float:
        """|v| [m/s]."""
        return math.hypot(self.vx, self.vy)


@dataclass(frozen=True)
class Overlay:
    """Geometry for debug markers, in the odom frame (controller.md §3)."""

    robot: Vec                               # the controlled point (axle or look-ahead p)
    target: Vec
    detection_radius: float                  # b_o + c: detection circle around the robot
    ell: Vec | None                          # stored obstacle centre ℓ
    wedge: np.ndarray | None                 # boundary polyline of the active H_q
    u: Vec                                   # commanded world velocity
    obstacles: Obstacles | None = None       # what the automaton ticked on (capsules)
    velocities: np.ndarray | None = None     # tracked velocity of each, row for row [m/s]


@dataclass(frozen=True)
class _Stamped:
    """A value with the ROS time [s] it was received (and its message's header stamp)."""

    t: float
    value: object
    stamp_ns: int | None = None


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about +z) of a quaternion; NaN for a zero or non-finite one."""
    norm = x * x + y * y + z * z + w * w
    if not (math.isfinite(norm) and norm > 0.0):
        return math.nan
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def default_gate(params: ControllerParams) -> GateParams:
    """The gate's defaults for a profile: the stop margin no larger than the controller's
    margin (:func:`check_gate_margin`; the point-robot ``paper`` profile has none)."""
    defaults = GateParams()
    return dataclasses.replace(defaults, stop_margin_m=min(defaults.stop_margin_m,
                                                           params.safety_margin))


def check_gate_margin(gate: GateParams, params: ControllerParams) -> None:
    """Reject a gate stop margin above the controller's safety margin (ParameterError).

    The hybrid law keeps the body ``safety_margin`` from every perceived surface; a larger
    stop margin would make the gate fight the law on every pass (it would brake where the
    law is designed to drive), instead of acting only on what perception missed.
    """
    if gate.stop_margin_m > params.safety_margin:
        raise ParameterError('gate.stop_margin_m', f'must not exceed the controller\'s '
                             f'safety_margin = {params.safety_margin:g} m (the gate acts only '
                             'where the hybrid law could not keep its margin)',
                             gate.stop_margin_m)


def world_to_body(u: Sequence[float], yaw: float) -> Vec:
    """Rotate a world-frame vector by −yaw into base_link."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * u[0] + s * u[1], -s * u[0] + c * u[1])


class ControlPipeline:
    """Latest inputs + hybrid controller → one :class:`Command` per control tick.

    ``robot`` = None drives a holonomic point mass; :class:`UnicycleParams` drive a
    differential-drive base (module docstring). ``params`` are the world's (perception's)
    parameters; :attr:`control_params` are what the automaton runs with.
    ``controller_factory`` builds the tick law on each new goal: the hybrid automaton (the
    node's, always), or a baseline of the same ``tick`` interface for offline comparisons.
    """

    def __init__(self, params: ControllerParams, scan_params: ScanParams | None = None,
                 safety: SafetyParams | None = None,
                 robot: UnicycleParams | None = None, gate: GateParams | None = None,
                 moving: MovingParams | None = None,
                 controller_factory: ControllerFactory = HybridController) -> None:
        self.robot = robot
        self.controller_factory = controller_factory
        self.params = params
        self.control_params = self._inflated(params)
        self.scan_params = scan_params if scan_params is not None else ScanParams()
        self.scan_params.check_inflation(params.inflation)
        self.safety = safety if safety is not None else SafetyParams()
        self.tracker = ObstacleTracker(self.scan_params)             # scan detections
        self.pose_array_tracker = ObstacleTracker(self.scan_params)  # PoseArray centres
        self.controller: Any = None          # the hybrid automaton (or a baseline, offline)
        self.goal_yaw: float | None = None               # orientation of the goal pose
        #: Waiting for a plan to the latest goal_pose, since the first tick after it (None
        #: until that tick).
        self._awaiting_plan = False
        self._awaited_since: float | None = None
        self.approach = (None if robot is None
                         else FinalApproach(robot, params.goal_tolerance))
        self.pose: _Stamped | None = None            # (x, y, yaw)
        #: The latest poses by header stamp: each scan is placed with its instant's pose.
        self._poses = PoseHistory()
        self.scan: _Stamped | None = None            # Obstacles from the tracker
        self.scan_failure = ''                       # reason the latest scan is unusable
        self.pose_array_failure = ''                 # reason the latest PoseArray is unusable
        self.pose_array: _Stamped | None = None      # Obstacles from a PoseArray
        self.last_event: JumpEvent | None = None
        #: Header stamp [ns] of the latest odom/scan/obstacles message handed to ``on_*``
        #: (used or not), and as ``scan_pose`` that of the newest pose the node held when it
        #: placed the latest usable scan: which inputs a tick had, in which order, where log
        #: order cannot tell.
        self.input_stamps: dict[str, int] = {}
        self.last_command: Command | None = None
        self.supervisor: Supervisor | None = None
        self.supervision = SupervisionParams()
        self.last_supervision: Supervision | None = None
        self._replan_requested = False
        self.gate_params = gate if gate is not None else default_gate(params)
        check_gate_margin(self.gate_params, params)
        self.moving = moving if moving is not None else MovingParams()
        #: Valid returns of the latest accepted scan in odom (the gate's points), the
        #: velocity of the moving track each lies on (odom, zero: static) and the tracked
        #: velocities row for row with ``self.scan.value``.
        self.gate_points = np.zeros((0, 2))
        self.gate_velocities = np.zeros((0, 2))
        self._gate_moving = False         # some gate point has a non-zero track velocity
        #: Where the latest scan was placed (x, y in odom) and its nearest gate point's
        #: distance from there: a bound on every point's distance at later ticks.
        self._gate_origin: Vec = (0.0, 0.0)
        self._gate_nearest = -math.inf
        self.scan_velocities = np.zeros((0, 2))
        self.scan_fastest = -math.inf     # the largest |v| of the scan's disk tracks
        self.gate_interventions = 0                  # ticks the gate changed the command
        self.last_gate: GateResult | None = None     # the gate's result of the latest tick
        self.gate_last_reason = ''                   # reason of the latest intervention
        self._tick_seen: Obstacles | None = None     # what the latest automaton tick saw
        #: The inputs of the latest tick's obstacles and those obstacles (_tick_obstacles).
        self._tick_inputs: tuple[tuple, Obstacles] | None = None

    # -- configuration ------------------------------------------------------------------
    @property
    def goal(self) -> Vec | None:
        """The current target x_t, or None."""
        return None if self.controller is None else self.controller.target

    def set_goal(self, x: float, y: float, yaw: float | None = None) -> str | None:
        """New target (odom frame); the hybrid state resets. Returns a reason if rejected.

        ``yaw``: the goal orientation, used only by a unicycle with ``align_goal_yaw``
        (None or NaN: none).
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            return f'goal rejected: must be finite, got ({x}, {y})'
        self.goal_yaw = yaw if yaw is not None and math.isfinite(yaw) else None
        if self.approach is not None:
            self.approach.reset()
        if self.controller is None:
            self._create_controller((x, y))
        else:
            self.supervisor.set_goal((x, y))
        following = self.supervisor.tracker.active        # a plan to this goal came first
        self._awaiting_plan = self.supervision.carrot.plan_wait_s > 0.0 and not following
        self._awaited_since = None
        return None

    def _create_controller(self, target: Vec) -> None:
        """The tick law (``controller_factory``) and the supervisor around it."""
        self.controller = self.controller_factory(self.control_params, target)
        sup = self.supervision
        self.supervisor = Supervisor(self.controller, sup.carrot, sup.progress, sup.recovery)

    def set_plan(self, points: Sequence[Sequence[float]] | np.ndarray, frame: str,
                 odom_frame: str = 'odom') -> str | None:
        """Follow a global plan (``frame`` must be ``odom_frame``); a reason if rejected.

        An empty plan stops plan following (the last final goal stays the target); before any
        goal it is ignored. A plan also sets the final goal (its last point).
        """
        if frame != odom_frame:
            return f"plan rejected: frame '{frame}' is not '{odom_frame}'"
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if not np.isfinite(points).all():
            return 'plan rejected: every point must be finite'
        if self.controller is None:
            if not len(points):
                return None
            self._create_controller((float(points[-1, 0]), float(points[-1, 1])))
        if len(points):
            self._awaiting_plan = False
        return self.supervisor.set_plan(points)

    def set_supervision(self, supervision: 'SupervisionParams') -> None:
        """Carrot, progress and recovery settings, used from the next tick on."""
        self.supervision = supervision
        if self.supervisor is not None:
            self.supervisor.tracker.set_params(supervision.carrot)
            self.supervisor.watchdog.set_params(supervision.progress)
            self.supervisor.recovery.set_params(supervision.recovery)

    def take_replan_request(self) -> bool:
        """True once after a recovery asked for a new plan (the node then publishes it)."""
        requested, self._replan_requested = self._replan_requested, False
        return requested

    def set_params(self, params: ControllerParams) -> None:
        """Validated controller parameters, used from the next tick on.

        Unicycle: the automaton gets them inflated by l; raises :class:`ParameterError`
        (nothing changes) if the inflated b_o is infeasible (controller.md §3.5) or the
        perception tolerances are not below the new inflation ρ.
        """
        control_params = self._inflated(params)
        self.scan_params.check_inflation(params.inflation)
        check_gate_margin(self.gate_params, params)
        self.params, self.control_params = params, control_params
        if self.approach is not None:
            self.approach.tolerance = params.goal_tolerance
        if self.controller is not None:
            self.controller.set_params(control_params)

    def set_robot(self, robot: UnicycleParams) -> None:
        """New unicycle limits or gains (same mapping and l), used from the next tick on."""
        if self.robot is None or robot.point_offset != self.robot.point_offset:
            raise ParameterError('robot', 'the robot model and its point offset are fixed '
                                 'for the life of the pipeline', robot)
        self.robot = robot
        self.approach.params = robot

    def _inflated(self, params: ControllerParams) -> ControllerParams:
        """The automaton's parameters: b_o grown by the point offset l (controller.md §7a)."""
        if self.robot is None:
            return params
        return inflated_params(params, self.robot.point_offset)

    def set_scan_params(self, params: ScanParams) -> None:
        """Validated perception parameters, used from the next scan on (tracks kept).

        Raises :class:`ParameterError` (nothing changes) when a residual tolerance is not
        below the inflation ρ (:meth:`ScanParams.check_inflation`).
        """
        params.check_inflation(self.params.inflation)
        self.scan_params = params
        self.tracker.set_params(params)
        self.pose_array_tracker.set_params(params)

    def set_safety(self, safety: SafetyParams) -> None:
        """Validated watchdog settings, used from the next tick on."""
        self.safety = safety

    def set_gate(self, gate: GateParams) -> None:
        """New collision-gate settings from the next tick on; raises :class:`ParameterError`
        (nothing changes) when the stop margin exceeds the controller's margin."""
        check_gate_margin(gate, self.params)
        self.gate_params = gate

    def set_moving(self, moving: MovingParams) -> None:
        """New growth of moving tracks, used from the next tick on."""
        self.moving = moving

    # -- inputs ---------------------------------------------------------------------------
    def on_odom(self, t: float, x: float, y: float, yaw: float,
                stamp_ns: int | None = None) -> str | None:
        """Store the robot pose; a non-finite one is rejected (reason returned).

        ``stamp_ns`` (every ``on_*`` input takes it): the message's header stamp, reported in
        :meth:`state_dict` whatever became of the message (see :attr:`input_stamps`).
        """
        self._heard('odom', stamp_ns)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            return f'odometry rejected: pose must be finite, got ({x}, {y}, yaw {yaw})'
        self.pose = _Stamped(t, (float(x), float(y), float(yaw)), stamp_ns)
        if stamp_ns is not None:
            self._poses.add(int(stamp_ns), self.pose.value)
        return None

    def on_scan(self, t: float, ranges: Sequence[float] | np.ndarray, angle_min: float,
                angle_increment: float, range_min: float, range_max: float,
                angle_max: float | None = None, stamp_ns: int | None = None,
                frame_id: str | None = None) -> str | None:
        """Turn a scan into tracked obstacles (odom frame), placed with the pose at its stamp.

        The pose is the odometry at ``stamp_ns`` (:class:`~.pose_history.PoseHistory`:
        exact or interpolated, the newest pose outside the kept span, the latest without a
        stamp), so where the scan lands does not depend on how many odometry messages the
        executor handled before it.

        Checked in this order, each failure recorded so that :meth:`step` stops until a good
        scan arrives: the beam cap (``max_scan_beams``, before any per-beam work), the frame
        (``laser_frame_id``; ``frame_id`` None skips it, e.g. for a bag without frames), the
        ray count against ``angle_max`` when given, REP-117 validity (:func:`scan_problem`),
        the perception rules of perception.scan and the detection cap
        (``max_scan_detections``, before the tracker). A scan that cannot be placed because
        odometry is missing or stale is ignored. Returns the reason when the scan is not
        used, else None.
        """
        self._heard('scan', stamp_ns)
        safety = self.safety
        if len(ranges) > safety.max_scan_beams:
            return self._scan_failed(t, f'scan rejected: {len(ranges)} beams > max_scan_beams '
                                     f'= {safety.max_scan_beams}')
        if frame_id is not None and frame_id != safety.laser_frame_id:
            return self._scan_failed(t, f"scan rejected: frame '{frame_id}' is not "
                                     f"laser_frame_id '{safety.laser_frame_id}'")
        odom_problem = self._odom_problem(t)
        if odom_problem:
            return f'scan ignored: {odom_problem}'
        if angle_max is not None:
            count_problem = ray_count_problem(len(ranges), angle_min, angle_max, angle_increment)
            if count_problem:
                return self._scan_failed(t, f'malformed scan: {count_problem}')
        ranges = np.asarray(ranges, dtype=float).ravel()
        counts = beam_counts(ranges, range_min, range_max)
        validity = _validity_problem(len(ranges), range_min, range_max, counts, safety)
        if validity:
            return self._scan_failed(t, validity)
        if counts[2]:                           # some 0.0 or negative range: "no reading"
            ranges = invalid_as_nan(ranges)
        pose = self._scan_pose(stamp_ns)
        try:
            result = extract_obstacles(ranges, angle_min, angle_increment, range_min,
                                       range_max, pose, self.scan_params,
                                       inflation=self.params.inflation)
        except ScanError as err:
            return self._scan_failed(t, f'malformed scan: {err}')
        if not result.ok:
            return self._scan_failed(t, result.failure)
        if len(result.obstacles) > safety.max_scan_detections:
            return self._scan_failed(t, f'scan rejected: {len(result.obstacles)} detections > '
                                     f'max_scan_detections = {safety.max_scan_detections}')
        obstacles = self.tracker.update(result.obstacles, self.params.obstacle_radius, t,
                                        origin=pose[:2])
        self.scan, self.scan_failure = _Stamped(t, obstacles), ''
        self._keep_gate_inputs(result.returns, pose)
        if self.pose.stamp_ns is not None:
            self.input_stamps['scan_pose'] = self.pose.stamp_ns
        return None

    def on_obstacles(self, t: float, centres: Sequence[Sequence[float]] | np.ndarray,
                     stamp_ns: int | None = None) -> str | None:
        """Track PoseArray obstacle centres (odom frame); rejects non-finite ones.

        Ids come from :attr:`pose_array_tracker` (association by position, controller.md §5.2
        "Obstacle identity"), not from the array order: a PoseArray that gains, loses or
        reorders obstacles as they enter and leave sensor range keeps every id, so no
        spurious D1a fires. A rejected array leaves the tracks untouched; one over
        ``max_pose_array_poses`` also stops the robot until a good array arrives
        (:meth:`reject_obstacles`).
        """
        self._heard('obstacles', stamp_ns)
        if len(centres) > self.safety.max_pose_array_poses:
            return self.reject_obstacles(t, self.pose_cap_problem(len(centres)))
        points = np.asarray(centres, dtype=float).reshape(-1, 2)
        if not np.isfinite(points).all():
            return 'obstacles rejected: every centre must be finite'
        obstacles = self.pose_array_tracker.update(points, self.params.obstacle_radius, t)
        self.pose_array, self.pose_array_failure = _Stamped(t, obstacles), ''
        return None

    def pose_cap_problem(self, poses: int, bound: str = '') -> str:
        """The reason for a PoseArray of ``poses`` poses (``bound``: 'at least ', when the
        count is a lower bound estimated from the message size), '' within the cap."""
        cap = self.safety.max_pose_array_poses
        if poses <= cap:
            return ''
        return f'obstacles rejected: {bound}{poses} poses > max_pose_array_poses = {cap}'

    def reject_scan(self, t: float, reason: str) -> str:
        """Record a scan the node rejected before decoding it (e.g. by size): zero command."""
        return self._scan_failed(t, reason)

    def reject_obstacles(self, t: float, reason: str) -> str:
        """Record an unusable PoseArray: :meth:`step` stops until a good one arrives.

        The tracks are kept (a burst of bad arrays does not forget the obstacles)."""
        self.pose_array_failure = reason
        return reason

    def _heard(self, topic: str, stamp_ns: int | None) -> None:
        """Note the header stamp of the latest message of an input topic."""
        if stamp_ns is not None:
            self.input_stamps[topic] = int(stamp_ns)

    # -- the tick -------------------------------------------------------------------------
    def step(self, t: float) -> Command:
        """The command for ROS time ``t`` [s]: a hybrid tick, or zero with the reason, then
        the collision gate (:meth:`_gated`)."""
        self._tick_seen = None
        command = self._gated(self._step(t))
        self.last_command = command
        return command

    # -- the moving-obstacle and gate stages (REAL_WORLD R5) ------------------------------
    def _scan_pose(self, stamp_ns: int | None) -> Pose:
        """The pose to place a scan stamped ``stamp_ns`` with (see :meth:`on_scan`)."""
        pose = None if stamp_ns is None else self._poses.at(int(stamp_ns))
        return self.pose.value if pose is None else pose

    def _keep_gate_inputs(self, returns: np.ndarray, pose: Pose) -> None:
        """On an accepted scan: its valid returns in odom (placed with the scan's pose, as
        the obstacles are: :attr:`~..perception.scan.ScanResult.returns`) and the tracks'
        velocities, row for row with ``self.scan``."""
        self.gate_points = returns
        self.scan_velocities = self.tracker.velocities()
        self.scan_fastest = self.tracker.fastest_disk_speed
        self.gate_velocities, self._gate_moving = self._return_velocities(self.gate_points)
        self._gate_origin = pose[:2]
        self._gate_nearest = least_distance(self.gate_points, *self._gate_origin)

    def _return_velocities(self, points: np.ndarray) -> tuple[np.ndarray, bool]:
        """Velocity (odom) of the moving disk track each return lies on, zero elsewhere, and
        whether any return lies on one (else the gate treats every return as static).

        A return belongs to a track when it lies inside the track's disk of radius ρ_i (the
        physical radius grown by ρ: generous, a return beside a person is predicted along
        with it, which only makes the gate more careful). Moving as in :mod:`.moving`
        (:func:`~.moving.moves`). Work: tracks + returns × moving tracks, compiled.
        """
        scan, v = self.scan.value, self.scan_velocities
        if not len(points) or len(v) != len(scan) or not any_moves(self.scan_fastest,
                                                                   self.moving):
            return np.zeros((len(points), 2)), False
        return return_velocities(points, scan.centres, scan.radii, scan.half_axes, v,
                                 self.moving.min_speed_mps)

    def gate_points_in_base(self) -> np.ndarray:
        """The gate's points in the current base_link (pose required); none without scans."""
        if not self.safety.uses_scan or not len(self.gate_points):
            return np.zeros((0, 2))
        x, y, yaw = self.pose.value
        return _to_base(self.gate_points, x, y, math.cos(yaw), math.sin(yaw))

    def gate_velocities_in_base(self) -> np.ndarray:
        """The gate points' track velocities in the current base_link axes (pose required)."""
        if not self.safety.uses_scan or not len(self.gate_velocities):
            return np.zeros((0, 2))
        yaw = self.pose.value[2]
        return _to_base(self.gate_velocities, 0.0, 0.0, math.cos(yaw), math.sin(yaw))

    def _gated(self, command: Command) -> Command:
        """The collision gate as the last stage: scale or stop the translation so the body
        (radius ``robot_radius``) keeps ``gate.stop_margin_m`` from every return, or yield
        to a moving one (G5) with each return's track velocity and the robot's limits.

        A zero command passes untouched (a robot told to stand is left standing); the mode stays
        the automaton's, the gate's reason and scale go into the command, and a command
        the gate stops completely gets the gate's reason as its stop reason.
        """
        self.last_gate = None
        if command.vx == 0.0 and command.vy == 0.0 and command.wz == 0.0:
            return command
        gate = clear_pass(command.vx, command.vy, command.wz, self._gate_least_distance(),
                          self.params.robot_radius, self.gate_params)
        if gate is None:
            gate = gate_command(
                command.vx, command.vy, command.wz, self.gate_points_in_base(),
                self.params.robot_radius, self.gate_params, unicycle=self.robot is not None,
                velocities=self.gate_velocities_in_base() if self._gate_moving else None,
                can_reverse=self.robot is None or self.robot.allow_reverse,
                yield_speed=self._yield_speed())
        self.last_gate = gate
        if not gate.intervened:
            return command
        self.gate_interventions += 1
        self.gate_last_reason = gate.reason
        stopped = gate.vx == 0.0 and gate.vy == 0.0 and gate.wz == 0.0
        return dataclasses.replace(
            command, vx=gate.vx, vy=gate.vy, wz=gate.wz, gate_reason=gate.reason,
            gate_scale=gate.scale,
            stop_reason=f'collision gate: {gate.reason}' if stopped else command.stop_reason)

    def _gate_least_distance(self) -> float:
        """A lower bound of every gate point's distance from base_link now (−inf: none known).

        |p − x| ≥ |p − x_scan| − |x − x_scan| (triangle inequality) with the scan's nearest
        point, less GATE_BOUND_SLACK_M for rounding; only for static returns (a moving
        return is swept toward the robot, G4) and only while scans feed the gate."""
        if self._gate_moving or not self.safety.uses_scan:
            return -math.inf
        x, y, _ = self.pose.value
        moved = math.hypot(x - self._gate_origin[0], y - self._gate_origin[1])
        return self._gate_nearest - moved - GATE_BOUND_SLACK_M

    def _yield_speed(self) -> float:
        """The gate's yield speed (G5): v_max of the controller, and of the body if slower."""
        v_max = self.control_params.v_max
        return v_max if self.robot is None else min(v_max, self.robot.v_max)

    def _scan_obstacles(self) -> Obstacles:
        """The scan tracks the automaton sees: moving disks grown by τ·|v| (:mod:`.moving`)."""
        scan = self.scan.value
        if len(self.scan_velocities) != len(scan) or not any_moves(self.scan_fastest,
                                                                   self.moving):
            return scan
        return inflate_moving(scan, self.scan_velocities, self.moving)

    def velocities_of(self, obstacles: Obstacles) -> np.ndarray:
        """Tracked velocity [m/s, odom] of each obstacle, row for row (0 for a PoseArray one:
        its tracker is not a velocity source the automaton uses)."""
        scan = self.scan.value if self.scan is not None else Obstacles()
        rows = {i: k for k, i in enumerate(scan.ids)} \
            if len(self.scan_velocities) == len(scan) else {}
        out = np.zeros((len(obstacles), 2))
        for k, i in enumerate(obstacles.ids):
            if i in rows:
                out[k] = self.scan_velocities[rows[i]]
        return out

    def watchdog(self, wall_since_tick: float) -> Command | None:
        """The steady-clock check: zero when no tick ran for ``clock_timeout_s`` wall seconds.

        ``step`` runs on ROS time, so when ROS time stops (``/clock`` lost under
        ``use_sim_time``) no tick would ever replace the last command. The node calls this
        from a steady (wall) timer every control period with the wall time since the last
        :meth:`step`; the zero command (also :attr:`last_command`) follows within
        clock_timeout_s + one period of the last tick, whatever ROS time does.
        """
        timeout = self.safety.clock_timeout_s
        if not wall_since_tick > timeout:
            return None
        command = Command.stop(STOPPED, f'no control tick for {wall_since_tick:.3f} s of wall '
                               f'time > clock_timeout_s {timeout:g} s (ROS time stopped: no '
                               '/clock?)')
        self.last_command = command
        return command

    def _step(self, t: float) -> Command:
        if self.controller is None:
            return Command.stop(IDLE, 'no goal')
        problem = self._odom_problem(t) or self._obstacle_problem(t) or self._plan_awaited(t)
        if problem:
            return Command.stop(STOPPED, problem)
        yaw = self.pose.value[2]
        point, prm = self.control_point(), self.control_params
        perceived = self._tick_obstacles()
        seen = self._tick_seen = nearest_of_overlapping(perceived, point, prm.c0 + prm.epsilon)
        try:
            sup = self.supervisor.tick(point, seen, t, perceived)
        except HybridNavError as err:
            return Command.stop(STOPPED, f'controller rejected its input: {err}')
        self.last_supervision = sup
        self._replan_requested |= sup.replan
        tick = sup.tick
        if tick is None:                       # backing off, or recoveries exhausted
            if sup.status is Status.FAILED:
                return Command.stop(FAILED, sup.reason)
            backoff = TickResult(sup.u, Mode.ESCAPE, self.controller.state)
            return dataclasses.replace(self._checked(backoff, yaw), mode=RECOVERING)
        if tick.events:
            self.last_event = tick.events[-1]
        if sup.status is Status.FAILED:
            return Command.stop(FAILED, sup.reason, tick)
        if self.approach is not None:
            approach = self.approach.command(self.pose.value, self.supervisor.goal,
                                             self.goal_yaw, tick.mode == Mode.REACHED)
            if approach is not None:
                return self._approach_command(approach, tick, yaw)
        if tick.mode in (Mode.BLOCKED, Mode.REACHED, Mode.JUMP_LIMIT):
            return Command.stop(tick.mode.value, _STOP_TEXT[tick.mode], tick)
        return self._checked(tick, yaw)

    def _plan_awaited(self, t: float) -> str:
        """Why the robot holds still for a plan to its goal (``plan_wait_s``), or ''.

        A planner answers a goal_pose only after its plan reaches the controller (DDS
        discovery of a latched topic took 2 s of wall time, 8 s simulated at 4x): a robot
        that went for the goal alone meanwhile drove into the U the plan leads round."""
        if not self._awaiting_plan:
            return ''
        if self._awaited_since is None:
            self._awaited_since = t
        waited, wait = t - self._awaited_since, self.supervision.carrot.plan_wait_s
        if waited >= wait:
            self._awaiting_plan = False
            return ''
        return f'waiting for a plan to the goal ({waited:.1f} of {wait:g} s, plan_wait_s)'

    def control_point(self) -> Vec:
        """The point the automaton steers (pose required): the robot position, or p (§7)."""
        x, y, yaw = self.pose.value
        if self.robot is None:
            return (x, y)
        return control_point((x, y, yaw), self.robot)

    def _tick_obstacles(self) -> Obstacles:
        """The automaton's obstacles: the perceived ones, grown by l for a unicycle (§7a),
        with every group that overlaps once grown merged into one capsule
        (:func:`~.merging.merge_overlapping`: D1b could never separate them) where the
        cover is tight; :meth:`_step` then gives the automaton every group that still
        overlaps as its member nearest to the controlled point
        (:func:`~.merging.nearest_of_overlapping`), which depends on the tick's position.

        Once per input: a tick with the same scan, PoseArray and settings as the previous
        one (the control rate is above the scan rate) gets the same object back, so the
        automaton also reuses its per-obstacle figures (it keys them on the object)."""
        inputs = (self.scan, self.scan_velocities, self.pose_array, self.moving, self.robot,
                  self.safety, self.scan_params, self.params)
        kept = self._tick_inputs
        if kept is not None and all(a is b for a, b in zip(kept[0], inputs)):
            return kept[1]
        obstacles = self._obstacles()
        if self.robot is not None and self.robot.point_offset != 0.0:
            obstacles = inflated_obstacles(obstacles, self.robot.point_offset)
        obstacles = merge_overlapping(obstacles)
        self._tick_inputs = (inputs, obstacles)
        return obstacles

    def _checked(self, tick: TickResult, yaw: float) -> Command:
        """Body-frame command; a non-finite or over-limit command (a bug) becomes zero."""
        ux, uy = tick.u
        speed = math.hypot(ux, uy)
        v_max = self.control_params.v_max
        if not (math.isfinite(speed) and speed <= v_max * (1.0 + SPEED_SLACK)):
            return Command.stop(STOPPED, f'invalid command from the controller: u = {tick.u} '
                                f'(v_max = {v_max:g}); stopped', tick)
        if self.robot is not None:
            return self._unicycle_command(tick, yaw)
        vx, vy = world_to_body(tick.u, yaw)
        return Command(vx, vy, 0.0, (ux, uy), tick.mode.value, tick, '')

    def _unicycle_command(self, tick: TickResult, yaw: float) -> Command:
        """(v, ω) of the robot's mapping (controller.md §7), zero if it breaks the body
        limits."""
        robot = self.robot
        try:
            v, omega = unicycle_command(tick.u, yaw, robot)
        except HybridNavError as err:
            return Command.stop(STOPPED, f'invalid unicycle command: {err}; stopped', tick)
        if not (abs(v) <= robot.v_max * (1.0 + SPEED_SLACK)
                and abs(omega) <= robot.omega_max * (1.0 + SPEED_SLACK)):
            return Command.stop(STOPPED, f'invalid unicycle command (v, omega) = ({v}, {omega}) '
                                f'(limits {robot.v_max:g} m/s, {robot.omega_max:g} rad/s); '
                                'stopped', tick)
        return Command(v, 0.0, omega, (tick.u[0], tick.u[1]), tick.mode.value, tick, '')

    @staticmethod
    def _approach_command(approach: ApproachCommand, tick: TickResult, yaw: float) -> Command:
        """The final approach's (v, ω) (already within the body limits), or REACHED."""
        if approach.reached:
            return Command.stop(Mode.REACHED.value, _STOP_TEXT[Mode.REACHED], tick)
        u = (approach.v * math.cos(yaw), approach.v * math.sin(yaw))
        return Command(approach.v, 0.0, approach.omega, u, APPROACH, tick, '')

    def _odom_problem(self, t: float) -> str:
        """Why the pose cannot be used at time t ('' if it can)."""
        return _age_problem('odometry', self.pose, t, self.safety.odom_timeout_s)

    def _obstacle_problem(self, t: float) -> str:
        """Why the obstacle input cannot be used at time t ('' if it can)."""
        safety = self.safety
        if safety.uses_scan:
            if self.scan_failure:
                return self.scan_failure
            problem = _age_problem('scan', self.scan, t, safety.scan_timeout_s)
            if problem:
                return problem
        if safety.uses_pose_array:
            if self.pose_array_failure:
                return self.pose_array_failure
            return _age_problem('obstacles', self.pose_array, t, safety.obstacles_timeout_s)
        return ''

    def _obstacles(self) -> Obstacles:
        """Obstacles for the tick from the configured source(s)."""
        source = self.safety.obstacle_source
        if source == 'scan':
            return self._scan_obstacles()
        if source == 'obstacles':
            return self.pose_array.value
        return merge_obstacles(self.pose_array.value, self._scan_obstacles(),
                               self.scan_params.association_radius(self.params.obstacle_radius))

    def _scan_failed(self, t: float, reason: str) -> str:
        """Record an unusable scan: step() stops until a good scan arrives."""
        self.scan, self.scan_failure = _Stamped(t, Obstacles()), reason
        return reason

    # -- reporting ------------------------------------------------------------------------
    def ages(self, t: float) -> dict[str, float | None]:
        """Age [s] of the latest odometry, scan and PoseArray at time t (None = never)."""
        return {name: None if s is None else t - s.t
                for name, s in (('odom', self.pose), ('scan', self.scan),
                                ('obstacles', self.pose_array))}

    def state_dict(self, t: float) -> dict:
        """JSON-friendly snapshot for ``~/state``: x, q, p, c, ℓ, mode, jumps, reason.

        ``events`` lists every jump of the latest :meth:`step` in order (a tick can jump
        several times, e.g. D1b then D1a), each as ``{kind, t, before, after}`` with the
        discrete states as :meth:`HybridState.as_dict` (q, p, c, ell_id, ell); it is empty
        when that step did not jump or ran no automaton tick. ``potential`` is V_q at the
        controlled point after the tick's jumps (paper eq. 8; the value the flow descends),
        None when no automaton tick ran or V_q is not finite (ESCAPE has V = ∞), so the
        closed-loop figure of a ROS run can draw V_q(t). Publish one state per step, so a
        subscriber that sums the ``events`` of every message counts each jump once.
        ``last_event`` ({kind, t} of the latest jump of any tick so far) is kept for older
        consumers. ``input_stamps`` maps each input topic to the header stamp [ns] of its
        latest message before the tick, plus ``scan_pose`` (:attr:`input_stamps`). A
        unicycle adds ``point`` (the controlled point), ``twist`` ([v, ω] commanded) and
        ``unicycle`` (its UnicycleParams).

        ``ell_half_axis`` and ``ell_radius`` give the stored ℓ as a capsule (centre ``ell``,
        S = ell ± half axis, radius ρ_ℓ as the automaton uses it). ``obstacles`` lists what
        the latest automaton tick saw, each ``{id, centre, half_axis, radius, velocity}``
        (odom; radius ρ_i including a unicycle's l and a moving track's growth; velocity
        tracked, [0, 0] for PoseArray obstacles), empty when no tick ran. ``gate`` holds
        the collision gate's figures: ``interventions`` so far, and of the latest step
        ``reason``, ``scale``, ``contact_distance`` (null = free or no gate run) and
        ``points`` (returns it checked).
        """
        cmd = self.last_command
        state = self.controller.state.as_dict() if self.controller is not None else {}
        event = self.last_event
        tick_events = [] if cmd is None or cmd.tick is None else cmd.tick.events
        return {
            't': t,
            'x': None if self.pose is None else list(self.pose.value[:2]),
            'yaw': None if self.pose is None else self.pose.value[2],
            'goal': None if self.goal is None else list(self.goal),
            **{k: state.get(k) for k in ('q', 'p', 'c', 'ell_id', 'ell', 'ell_half_axis',
                                         'ell_radius')},
            'mode': None if cmd is None else cmd.mode,
            'u': None if cmd is None else list(cmd.u),
            'potential': _finite_or_none(None if cmd is None or cmd.tick is None
                                         else cmd.tick.potential),
            'stop_reason': None if cmd is None else cmd.stop_reason,
            'events': [event_dict(e) for e in tick_events],
            'last_event': None if event is None else {'kind': event.kind, 't': event.t},
            'scan_failure': self.scan_failure,
            'obstacles_failure': self.pose_array_failure,
            'input_stamps': dict(self.input_stamps),
            'obstacles': self._obstacles_state(),
            'gate': self._gate_state(),
            **self._unicycle_state(),
        }

    def status_dict(self, t: float) -> dict:
        """The machine-readable navigation status for ``~/status`` (JSON) and diagnostics.

        ``status`` is one of IDLE, NAVIGATING, REACHED, BLOCKED, STUCK, INFEASIBLE,
        RECOVERING, FAILED (:class:`~.recovery.Status`), or STOPPED when the pipeline withheld
        the tick (inputs missing or stale; ``reason`` says why). ``goal`` is the final goal,
        ``target`` the automaton's (the carrot while a plan is followed).
        """
        sup, cmd = self.supervisor, self.last_command
        if sup is None:
            return {'t': t, 'status': Status.IDLE.value, 'reason': 'no goal', 'mode': None,
                    'goal': None, 'target': None, 'plan': False, 'recoveries': 0,
                    'max_recoveries': self.supervision.recovery.max_recoveries,
                    'carrot_changes': 0, 'replans_requested': 0}
        stopped = cmd is not None and cmd.mode == STOPPED
        status = STOPPED if stopped else sup.status.value
        return {
            't': t, 'status': status,
            'reason': cmd.stop_reason if stopped else sup.reason,
            'mode': None if cmd is None else cmd.mode,
            'goal': list(sup.goal), 'target': list(self.controller.target),
            'plan': sup.tracker.active, 'carrot_feasible': sup.tracker.feasible,
            'recoveries': sup.recovery.count,
            'max_recoveries': sup.recovery.params.max_recoveries,
            'carrot_changes': sup.tracker.changes,
            'replans_requested': sup.replans_requested,
            'seconds_since_progress': sup.watchdog.age(t),
        }

    def _obstacles_state(self) -> list[dict]:
        """The capsules of the latest automaton tick as JSON (:meth:`state_dict`)."""
        seen = self._tick_seen
        if seen is None:
            return []
        velocities = self.velocities_of(seen)
        return [{'id': int(i), 'centre': seen.centres[k].tolist(),
                 'half_axis': seen.half_axes[k].tolist(), 'radius': float(seen.radii[k]),
                 'velocity': velocities[k].tolist()} for k, i in enumerate(seen.ids)]

    def _gate_state(self) -> dict:
        """The collision gate's figures as JSON (:meth:`state_dict`)."""
        gate = self.last_gate
        return {'interventions': self.gate_interventions,
                'reason': '' if gate is None else gate.reason,
                'scale': 1.0 if gate is None else gate.scale,
                'contact_distance': None if gate is None else _finite_or_none(
                    gate.contact_distance),
                'points': len(self.gate_points) if self.safety.uses_scan else 0}

    def _unicycle_state(self) -> dict:
        """The unicycle entries of :meth:`state_dict` (none for the point mass).

        ``unicycle`` holds the :class:`UnicycleParams` in force, so a recorded run says which
        robot model, mapping and limits produced its commands (``hybrid-nav evaluate``).
        """
        if self.robot is None:
            return {}
        cmd = self.last_command
        return {'point': None if self.pose is None else list(self.control_point()),
                'twist': None if cmd is None else [cmd.vx, cmd.wz],
                'unicycle': dataclasses.asdict(self.robot)}

    def overlay(self) -> Overlay | None:
        """Marker geometry for the latest tick; None without pose, goal or tick."""
        if self.pose is None or self.controller is None or self.last_command is None:
            return None
        prm, st = self.control_params, self.controller.state
        target = self.controller.target
        robot = self.control_point()
        ell = wedge = None
        stored = self.controller.stored_wedge
        if stored is not None:
            ell = st.ell
            wedge = stored.boundary(st.q, arm_length=2.0 * (st.ell_radius + prm.c0))
        seen = self._tick_seen
        return Overlay(robot, target, prm.obstacle_radius + st.c, ell, wedge,
                       self.last_command.u, seen,
                       None if seen is None else self.velocities_of(seen))


_STOP_TEXT = {
    Mode.BLOCKED: 'blocked: two or more obstacles detected even at c_min (controller.md §5.4)',
    Mode.REACHED: 'goal reached',
    Mode.JUMP_LIMIT: 'jump limit J_MAX reached without settling (controller.md §5.3)',
}


def _finite_or_none(value: float | None) -> float | None:
    """``value`` as a float if it is finite, else None (JSON has no NaN or infinity)."""
    return float(value) if value is not None and math.isfinite(value) else None


def event_dict(event: JumpEvent) -> dict:
    """A jump as JSON for ``~/state``: kind, t and the discrete state before and after."""
    return {'kind': event.kind, 't': event.t, 'before': event.before.as_dict(),
            'after': event.after.as_dict()}


def _age_problem(name: str, stamped: _Stamped | None, t: float, timeout: float) -> str:
    """'' if ``stamped`` exists and is at most ``timeout`` old at t, else why not."""
    if stamped is None:
        return f'no {name} received yet'
    age = t - stamped.t
    if age < 0.0:
        return f'{name} received in the future ({-age:.3f} s ahead; clock jumped back?)'
    if age > timeout:
        return f'{name} stale: {age:.3f} s old > timeout {timeout:g} s'
    return ''


def warm_up_kernels() -> float:
    """Load every compiled kernel of the scan step (hybrid_nav_ros/compiled.py) and return
    the wall time it took [s].

    numba loads a kernel from its cache, or compiles it on the first run after installation
    (some 35 s for all on a loaded 2-core machine, 0.4 s from the cache), at its first call;
    a node calls this before it subscribes, so that its first scan is not held up by that.
    Runs a synthetic scan (two overlapping disks, which the perception splits and merges, a
    wall, a NaN and a −inf beam) through the perception and the tracker, commands through
    the gate for both models, with the nearest return beyond the horizon, within it and
    inside the stop margin, and the kernels of the step's obstacles and automaton
    (:func:`_warm_up_step`).
    """
    start = time.perf_counter()
    beams = 360
    directions = np.exp(1j * (-math.pi + (2.0 * math.pi / beams) * np.arange(beams)))
    ranges = np.minimum(_disk_ranges(directions, 1.5 - 0.25j, 0.3),
                        _disk_ranges(directions, 1.5 + 0.25j, 0.3))
    right = directions.imag < -0.2
    ranges[right] = np.minimum(ranges[right], -1.5 / directions.imag[right])   # wall y = −1.5
    ranges[100], ranges[300:303] = math.nan, -math.inf      # −inf: a run too close behind
    scan_problem(ranges, 0.12, 3.5, SafetyParams())
    result = extract_obstacles(invalid_as_nan(ranges), -math.pi, 2.0 * math.pi / beams, 0.12,
                               3.5, (0.0, 0.0, 0.0), ScanParams(), inflation=0.2)
    tracker = ObstacleTracker()
    for t in (0.0, 0.1):                        # the second update associates the shapes
        tracked = tracker.update(result.obstacles, 0.5, t)
    return_velocities(result.returns, tracked.centres, tracked.radii, tracked.half_axes,
                      tracker.velocities(), 0.0)
    least_distance(result.returns, 0.0, 0.0)
    nearest = float(np.hypot(*result.returns.T).min())
    for unicycle, wz in ((False, 0.0), (True, 0.5)):
        for ahead in (1.0, 0.4, 0.21):          # beyond the horizon, within it, inside
            points = result.returns * (ahead / nearest)
            gate_command(0.3, 0.0, wz, points, 0.2, GateParams(), unicycle)
            gate_command(0.3, 0.0, wz, points, 0.2, GateParams(), unicycle,
                         velocities=np.full_like(points, -0.2))     # all walking closer
    _warm_up_step(result.returns)
    return time.perf_counter() - start


def _warm_up_step(returns: np.ndarray) -> None:
    """The kernels of :meth:`ControlPipeline.step` on a row of three overlapping legs beside
    a wall, one of them moving: its growth, the merge, the nearest rule, the automaton's
    distances and extra margins (computed together for a new obstacles object, the distances
    alone for the same object at the next tick), a stored capsule's frame and margin, the line
    of sight, and the gate points and velocities in base_link."""
    scene = Obstacles(np.array([[1.0, 0.3], [1.0, -0.3], [1.0, -0.9], [2.0, 0.0]]),
                      np.full(4, 0.35), (1, 2, 3, 4),
                      np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.0]]))
    inflate_moving(scene, np.array([[0.5, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                   MovingParams())
    merge_overlapping(scene)
    nearest_of_overlapping(scene, (0.2, 0.0), 1.0)
    params = ControllerParams()
    controller = HybridController(params, (4.0, 0.0))
    for _ in range(2):                  # a new obstacles object, then the same one again
        controller.tick((0.2, 0.0), scene)
    wedge = CapsuleWedge.build((2.0, 0.0), (0.0, 1.0), params.safety_radius(0.35), (4.0, 0.0))
    capsule_extra_margin(wedge.half_axis)
    in_sight((0.0, 0.0), (4.0, 0.0), scene)
    _to_base(returns, 0.0, 0.0, 1.0, 0.0)
    _to_base(np.zeros((len(returns), 2)), 0.0, 0.0, 1.0, 0.0)


def _disk_ranges(directions: np.ndarray, centre: complex, radius: float) -> np.ndarray:
    """Range along each unit beam direction from the origin to a disk (+inf: missed)."""
    along = (directions.conjugate() * centre).real
    across2 = abs(centre) ** 2 - along * along
    hit = (along > 0.0) & (across2 < radius * radius)
    out = np.full(len(directions), math.inf)
    out[hit] = along[hit] - np.sqrt(radius * radius - across2[hit])
    return out


def scan_problem(ranges: np.ndarray, range_min: float, range_max: float,
                 safety: SafetyParams) -> str:
    """'' if a scan's beams may be used, else why it is a sensor failure (REP-117 in full).

    Each beam is one of: a return (finite, ``range_min <= r <= range_max``), no return
    (+inf: free space along the beam), too close (−inf: an object nearer than range_min) or
    invalid (NaN, and every other value: 0.0 and negative ranges, which many drivers send
    for "no reading", finite values below range_min or beyond range_max). Invalid beams say
    nothing, so they never count as free space: a scan whose valid fraction is below
    ``min_valid_fraction`` is a failure. −inf beams are kept as returns at range_min by the
    perception (never free space); a scan with more than ``max_too_close_fraction`` of
    them is blinded (all −inf: a covered sensor, or a robot pressed against something) and
    stops the robot. Limits that are not finite with ``0 <= range_min <= range_max`` are
    left to the perception's header check.
    """
    return _validity_problem(len(ranges), range_min, range_max,
                             beam_counts(ranges, range_min, range_max), safety)


def _validity_problem(beams: int, range_min: float, range_max: float,
                      counts: tuple[int, int, bool], safety: SafetyParams) -> str:
    """:func:`scan_problem` from a scan's beam counts (valid, −inf, any ≤ 0:
    :func:`~..perception.lidar_fit.beam_counts`), which :meth:`ControlPipeline.on_scan`
    counts once for this and for the "no reading" ranges."""
    if not beams or not (math.isfinite(range_min) and math.isfinite(range_max)):
        return ''
    valid, too_close, _ = counts
    if valid < safety.min_valid_fraction * beams:
        return (f'sensor failure: {valid} of {beams} beams valid ({valid / beams:.0%} < '
                f'min_valid_fraction = {safety.min_valid_fraction:g}; NaN, 0, negative and '
                'out-of-limits ranges are invalid, REP-117)')
    if too_close > safety.max_too_close_fraction * beams:
        return (f'sensor blinded: {too_close} of {beams} beams read -inf, an object closer '
                f'than range_min ({too_close / beams:.0%} > max_too_close_fraction = '
                f'{safety.max_too_close_fraction:g})')
    return ''


def invalid_as_nan(ranges: np.ndarray) -> np.ndarray:
    """``ranges`` with 0.0 and negative finite values (a driver's "no reading") as NaN, so the
    perception takes them for invalid beams even with range_min = 0 (a copy if any)."""
    if not len(ranges) or not beam_counts(ranges, 0.0, math.inf)[2]:     # the usual scan
        return ranges
    return np.where((ranges <= 0.0) & np.isfinite(ranges), math.nan, ranges)


def ray_count_problem(rays: int, angle_min: float, angle_max: float,
                      angle_increment: float) -> str:
    """'' if ``rays`` fits the header, else why not (a truncated scan must not look free).

    Producers disagree on the count (controller.md §8.4): ``int(span/inc)`` or that plus one,
    so a count within two rays of ``span/inc + 0.5`` is accepted.
    """
    if not all(math.isfinite(v) for v in (angle_min, angle_max, angle_increment)) \
            or angle_increment == 0.0:
        return (f'angles must be finite with a non-zero increment (angle_min={angle_min!r}, '
                f'angle_max={angle_max!r}, angle_increment={angle_increment!r})')
    ideal = (angle_max - angle_min) / angle_increment
    if ideal < 0.0 or abs(rays - (ideal + 0.5)) > 2.0:
        return (f'{rays} rays do not fit angle_min={angle_min:g}, angle_max={angle_max:g}, '
                f'angle_increment={angle_increment:g} (about {ideal + 1.0:.0f} expected)')
    return ''


def merge_obstacles(known: Obstacles, scanned: Obstacles, same_within: float) -> Obstacles:
    """Known (PoseArray) obstacles plus scanned ones that are not one of them.

    A scanned centre within ``same_within`` of a known centre is the same obstacle and is
    dropped, so one obstacle is never detected twice (which would force reductions, G1b).
    Known ids are shifted by :data:`POSE_ARRAY_ID_OFFSET` to stay unique.
    """
    keep = np.ones(len(scanned), dtype=bool)
    if len(known) and len(scanned):
        gap = np.linalg.norm(scanned.centres[:, None, :] - known.centres[None, :, :], axis=2)
        keep = gap.min(axis=1) > same_within
    return Obstacles(np.vstack((known.centres, scanned.centres[keep])),
                     np.concatenate((known.radii, scanned.radii[keep])),
                     tuple(POSE_ARRAY_ID_OFFSET + i for i in known.ids)
                     + tuple(i for i, k in zip(scanned.ids, keep) if k),
                     np.vstack((known.half_axes, scanned.half_axes[keep])))


@kernel
def _to_base(points: np.ndarray, x: float, y: float, c: float, s: float) -> np.ndarray:
    """Odom points (n, 2) less (x, y), in the axes of a base_link at the heading of
    cos ``c``, sin ``s``: R(−yaw)·(p − (x, y)), one compiled pass (per tick: the gate's
    few hundred returns)."""
    out = np.empty((points.shape[0], 2))
    for i in range(points.shape[0]):
        dx, dy = points[i, 0] - x, points[i, 1] - y
        out[i, 0] = c * dx + s * dy
        out[i, 1] = -s * dx + c * dy
    return out
