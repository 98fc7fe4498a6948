"""The simulated robot of the ROS loop: a point mass ẋ = u (eq. 1), or a differential-drive
base (controller.md §7, :class:`UnicycleSim`), among the true disks.

:class:`PointMassSim` is what the ``simulator`` node steps. It owns the true pose and the
simulated time; the node only turns ``cmd_vel`` into :meth:`PointMassSim.set_command` calls
and :meth:`PointMassSim.step` results into ``/clock`` and ``odom``.

* Command: the body-frame velocity of a Twist (linear x, y), rotated by the yaw into the
  odom/world frame. The point mass has no attitude dynamics, so yaw stays at its initial
  value and angular.z is ignored. A command holds (zero-order hold) until replaced, and is
  replaced by zero once it is older than ``cmd_timeout_s`` of *simulated* time (the
  downstream watchdog of controller.md §8.8, as Nav2's loopback simulator does).
* Bad input: a command with any non-finite field is rejected; the applied command becomes
  zero (never motion from NaN/Inf) and the rejection is counted.
* Contact: each step's straight segment is checked against the true disks with
  :func:`~hybrid_nav_ros.sim.closed_loop.segment_clearance`, exactly as the offline
  simulator does, so a contact between samples is not missed. A collision is counted when
  the robot goes from free space into a disk; the robot is never moved out (no teleport),
  so a controller error stays visible in the trajectory. The least clearance is kept.

:class:`UnicycleSim` has the same interface for ``robot_model: unicycle``: it takes linear.x
= v and angular.z = ω, moves by the exact arcs of :class:`~.unicycle_model.UnicycleModel` (body
limits, optional acceleration limits), turns its yaw, and checks *body* contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from ..errors import ParameterError
from ..control.geometry import Obstacles, Vec
from ..control.params import check_fields, param_field
from ..control.pipeline import ROBOT_MODELS, world_to_body
from .closed_loop import segment_clearance


@dataclass(frozen=True)
class SimulatorParams:
    """Parameters of the ``simulator`` node (validated at construction)."""

    sim_rate_hz: float = param_field(
        100.0, 'Hz', 'integration rate of the point mass; odom and /clock are published '
        'once per step', low=0.0, low_open=True, high=1000.0, dynamic=False)
    real_time_factor: float = param_field(
        1.0, '1', 'simulated seconds per wall second; > 1 runs faster than real time '
        '(the wall-timer period is 1/(sim_rate_hz * real_time_factor))',
        low=0.0, low_open=True, high=100.0)
    cmd_timeout_s: float = param_field(
        0.5, 's', 'a command older than this (simulated time) is replaced by zero',
        low=0.0, low_open=True)
    publish_clock: bool = param_field(
        True, '', 'publish /clock from the simulated time; false for a second simulator '
        'that follows the first one\'s /clock (its steps and stamps; sim.clock_follower)',
        dynamic=False)
    world: str = param_field(
        'robot_2_two', '', 'world file path or shipped world name; its start is the initial '
        'pose and its disks the true obstacles', dynamic=False)
    enable_stamped_cmd_vel: bool = param_field(
        False, '', 'subscribe to cmd_vel as geometry_msgs/TwistStamped instead of Twist '
        '(Nav2 Jazzy convention, docs/controller.md §8.2)', dynamic=False)
    robot_model: str = param_field(
        'holonomic', '', "simulated robot: 'holonomic' point mass (cmd_vel linear.x/y) or "
        "'unicycle' differential drive (linear.x, angular.z; docs/controller.md §7) with the "
        "unicycle.* "
        'parameters', dynamic=False)
    start_yaw_rad: float = param_field(
        0.0, 'rad', 'initial heading of the robot in odom', low=-math.pi, high=math.pi,
        dynamic=False)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.robot_model not in ROBOT_MODELS:
            raise ParameterError('robot_model', f'choose one of {" | ".join(ROBOT_MODELS)}',
                                 self.robot_model)

    @property
    def step_s(self) -> float:
        """Simulated time per integration step [s]."""
        return 1.0 / self.sim_rate_hz

    @property
    def wall_period_s(self) -> float:
        """Wall-clock period of the stepping timer [s]."""
        return self.step_s / self.real_time_factor


@dataclass(frozen=True)
class StepResult:
    """What one step did: the new time and pose, the velocity applied, contact status.

    ``applied_body`` is the body-frame (linear.x, linear.y) applied over the step and ``wz``
    its angular.z (always 0 for the point mass).
    """

    t: float
    x: Vec
    applied_body: Vec
    clearance: float
    new_collision: bool
    wz: float = 0.0


def body_to_world(v_body: Sequence[float], yaw: float) -> Vec:
    """Rotate a body-frame planar vector by ``yaw`` into the odom/world frame (REP-103).

    The inverse of the controller's :func:`~..control.pipeline.world_to_body`.
    """
    return world_to_body(v_body, -yaw)


def yaw_to_quaternion(yaw: float) -> tuple[float, float]:
    """(z, w) of the unit quaternion of a rotation by ``yaw`` about +z (x = y = 0)."""
    return math.sin(0.5 * yaw), math.cos(0.5 * yaw)


class PointMassSim:
    """True state of the simulated point mass; advanced one fixed step at a time."""

    def __init__(self, start: Sequence[float], obstacles: Obstacles, step_s: float,
                 cmd_timeout_s: float, yaw: float = 0.0) -> None:
        if not (step_s > 0.0 and math.isfinite(step_s)):
            raise ValueError(f'step_s must be a finite number > 0, got {step_s!r}')
        self.obstacles = obstacles
        self.step_s = float(step_s)
        self.cmd_timeout_s = float(cmd_timeout_s)
        self.yaw = float(yaw)
        self.x: Vec = (float(start[0]), float(start[1]))
        self.steps = 0
        self.collisions = 0
        self.rejected_commands = 0
        self.path_length_m = 0.0
        self.min_clearance_m = obstacles.clearance(self.x)
        self._in_contact = self.min_clearance_m < 0.0
        self._command: Vec = (0.0, 0.0)
        self._command_time: float | None = None

    @property
    def t(self) -> float:
        """Simulated time [s]; a multiple of the step, so it does not drift."""
        return self.steps * self.step_s

    def set_command(self, twist_fields: Sequence[float]) -> bool:
        """Take a command: the six Twist fields (linear x, y, z, angular x, y, z).

        Returns False, applies zero and counts a rejection if any field is non-finite.
        Only linear x and y move the point mass; the other fields are checked, not used.
        """
        self._command_time = self.t
        if len(twist_fields) != 6 or not all(math.isfinite(v) for v in twist_fields):
            self._command = (0.0, 0.0)
            self.rejected_commands += 1
            return False
        self._command = (float(twist_fields[0]), float(twist_fields[1]))
        return True

    def applied_command(self) -> Vec:
        """The body-frame velocity the next step applies: the last command, or zero if stale."""
        if self._command_time is None or self.t - self._command_time > self.cmd_timeout_s:
            return (0.0, 0.0)
        return self._command

    def step(self) -> StepResult:
        """Advance one step: x ← x + Δt·R(yaw)·u (exact for ẋ = u under a held command)."""
        u_body = self.applied_command()
        vx, vy = body_to_world(u_body, self.yaw)
        x0 = self.x
        x1 = (x0[0] + self.step_s * vx, x0[1] + self.step_s * vy)
        clearance = segment_clearance(x0, x1, self.obstacles)
        new_collision = self._advance(x1, clearance)
        return StepResult(self.t, x1, u_body, clearance, new_collision)

    def _advance(self, x1: Vec, clearance: float) -> bool:
        """Move to ``x1`` after a step of least clearance ``clearance``: contact, path, time.

        Returns True when the step entered a disk from free space (a new collision).
        """
        self.min_clearance_m = min(self.min_clearance_m, clearance)
        contact = clearance < 0.0
        new_collision = contact and not self._in_contact
        self.collisions += int(new_collision)
        self._in_contact = contact
        self.path_length_m += math.hypot(x1[0] - self.x[0], x1[1] - self.x[1])
        self.x = x1
        self.steps += 1
        return new_collision
