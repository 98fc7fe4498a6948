"""The offline closed loop through the controller node's pipeline and a simulated lidar.

What the ROS loop does, without DDS: every control period the fake lidar casts the world's
*physical* shapes from the true pose (range noise, REP-117 dropouts, moving shapes at the scan
time), :class:`~..control.pipeline.ControlPipeline` gets the odometry and the scan exactly as
the controller node hands them over and returns the command, and the robot model moves by it
(point mass ẋ = u, or the differential drive's exact arcs). Contact is checked between the
body and the physical shapes over each whole step (:meth:`~.shapes.Scene.sweep_clearance`
with the body radius; for an arc the chord's clearance minus the sagitta), so nothing between
samples is missed. This is the harness of the real-world benchmarks (REAL_WORLD R6): nothing
here flatters the controller — it sees only the scan. With ``plan`` the controller also
follows the planner's path among the world's inflated shapes (what the ``planner`` node
publishes), by its carrot (REAL_WORLD R4).

Outcomes: ``reached``; ``collided`` (the body touched a physical shape, whether or not it
reached the goal afterwards: the run goes on, so the contact count is reported); ``blocked``
(the command stayed zero for ``stall_s`` while the goal was not reached: BLOCKED, INFEASIBLE,
a stop for good); ``stuck`` (the robot moved less than ``stuck_progress_m`` toward the goal
over ``stuck_window_s``); ``timeout``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..control.automaton import HybridController
from ..control.gate import GateParams
from ..control.params import ControllerParams
from ..control.pipeline import ControlPipeline, SafetyParams
from ..control.unicycle_mapping import UnicycleParams
from ..perception.scan import ScanParams
from ..planning.planner import plan_path
from .raycast import RangeSensorParams, cast_scan
from .unicycle_model import UnicycleModel, arc_sagitta
from .worlds import World

ControllerFactory = Callable[[ControllerParams, Sequence[float]], Any]


@dataclass(frozen=True)
class ScanLoopSettings:
    """How one offline scan-loop run is set up (the benchmark's knobs)."""

    noise_sigma_m: float = 0.01          # lidar range noise 1σ
    dropout_probability: float = 0.05    # each beam lost independently
    dropout_value: str = 'inf'           # what a lost beam reads (REP-117: no return)
    beams: int = 360
    stall_s: float = 10.0                # zero command this long (goal not reached): blocked
    stuck_window_s: float = 30.0         # no progress toward the goal this long: stuck
    stuck_progress_m: float = 0.1
    max_time_s: float | None = None      # default: the world's max_time_s
    plan: bool = False                   # follow a global plan of the known world (R4)


@dataclass
class ScanLoopResult:
    """What one run did (the columns of the real-world benchmark)."""

    outcome: str
    time_s: float
    path_length_m: float
    contacts: int                        # steps that went from free space into contact
    min_body_clearance_m: float          # least body-to-surface distance over the run
    gate_interventions: int
    recoveries: int = 0                  # back-offs the supervisor started (STUCK/BLOCKED)
    modes: dict[str, int] = field(default_factory=dict)
    positions: list[tuple[float, float]] = field(default_factory=list)

    @property
    def reached(self) -> bool:
        """True when the run ended at the goal."""
        return self.outcome == 'reached'


def run_scan_loop(world: World, *, controller: ControllerFactory = HybridController,
                  robot: UnicycleParams | None = None, seed: int = 0,
                  settings: ScanLoopSettings = ScanLoopSettings(),
                  scan_params: ScanParams | None = None,
                  gate: GateParams | None = None) -> ScanLoopResult:
    """Run ``world`` through the scan pipeline; ``robot`` None is the holonomic point mass;
    ``gate`` None is the node's default collision gate."""
    params = world.params
    sensor = RangeSensorParams(beams=settings.beams, range_noise_sigma_m=settings.noise_sigma_m,
                               dropout_probability=settings.dropout_probability,
                               dropout_value=settings.dropout_value)
    pipeline = ControlPipeline(params, scan_params, SafetyParams(), robot, gate=gate,
                               controller_factory=controller)
    pipeline.set_goal(*world.target)
    if settings.plan:
        reason = pipeline.set_plan(plan_path(world.start, world.target, world.obstacles).points,
                                   'odom')
        if reason:
            raise ValueError(reason)
    rng = np.random.default_rng(seed)
    body = _Body(world, robot)
    dt = params.dt
    horizon = settings.max_time_s if settings.max_time_s is not None else world.max_time_s
    result = ScanLoopResult('timeout', 0.0, 0.0, 0, math.inf, 0,
                            positions=[body.position])
    watch = _Progress(settings, body.distance_to(world.target))
    t, still_since, in_contact = 0.0, None, False
    for _ in range(int(math.ceil(horizon / dt))):
        pose = body.pose
        scan = cast_scan(pose, world.shapes_at(t), sensor, rng)
        pipeline.on_odom(t, *pose)
        pipeline.on_scan(t, scan.ranges, scan.angle_min, scan.angle_increment,
                         sensor.range_min_m, sensor.range_max_m)
        command = pipeline.step(t)
        result.modes[command.mode] = result.modes.get(command.mode, 0) + 1
        result.gate_interventions = pipeline.gate_interventions
        if command.mode == 'REACHED':
            result.outcome = 'reached'
            break
        clearance, moved = body.move(command, t, dt)
        t += dt
        result.path_length_m += moved
        result.positions.append(body.position)
        result.min_body_clearance_m = min(result.min_body_clearance_m, clearance)
        touching = clearance < 0.0
        result.contacts += int(touching and not in_contact)
        in_contact = touching
        if command.speed > 0.0:
            still_since = None
        elif still_since is None:
            still_since = t
        if still_since is not None and t - still_since >= settings.stall_s:
            result.outcome = 'blocked'
            break
        if watch.stuck(t, body.distance_to(world.target)):
            result.outcome = 'stuck'
            break
    result.time_s = t
    result.recoveries = pipeline.status_dict(t)['recoveries']
    if result.contacts:
        result.outcome = 'collided'          # a run that touched anything did not succeed
    return result


class _Body:
    """The simulated robot: pose, motion over one step, and its contact check."""

    def __init__(self, world: World, robot: UnicycleParams | None) -> None:
        self.world = world
        self.robot = robot
        self.radius = world.params.robot_radius
        x, y = world.start
        self.pose = (float(x), float(y), 0.0)
        self.model = UnicycleModel(robot, self.pose) if robot is not None else None

    @property
    def position(self) -> tuple[float, float]:
        return (self.pose[0], self.pose[1])

    def distance_to(self, p: Sequence[float]) -> float:
        return math.hypot(self.pose[0] - p[0], self.pose[1] - p[1])

    def move(self, command: Any, t: float, dt: float) -> tuple[float, float]:
        """Apply the command for dt; returns (least body clearance over the step, distance)."""
        x0, y0, yaw = self.pose
        if self.model is None:
            c, s = math.cos(yaw), math.sin(yaw)
            x1 = x0 + dt * (c * command.vx - s * command.vy)
            y1 = y0 + dt * (s * command.vx + c * command.vy)
            self.pose = (x1, y1, yaw)
            sagitta = 0.0
        else:
            x1, y1, yaw1 = self.model.step(command.vx, command.wz, dt)
            self.pose = (x1, y1, yaw1)
            v, omega = self.model.body_twist()
            sagitta = arc_sagitta(v, omega, dt)
        clearance = self.world.scene.sweep_clearance((x0, y0), (x1, y1), t, t + dt,
                                                     grow=self.radius) - sagitta
        return clearance, math.hypot(x1 - x0, y1 - y0)


class _Progress:
    """The harness's own stuck test: best distance to the goal not improved for a window."""

    def __init__(self, settings: ScanLoopSettings, distance: float) -> None:
        self.settings = settings
        self.best = distance
        self.since = 0.0

    def stuck(self, t: float, distance: float) -> bool:
        if distance < self.best - self.settings.stuck_progress_m:
            self.best, self.since = distance, t
        return t - self.since > self.settings.stuck_window_s
