"""Final approach of a differential-drive base: base_link onto the goal, then its yaw
(controller.md §7).

The hybrid automaton steers the *controlled point*. With the look-ahead mapping that point
is ``p = c + l(cosθ, sinθ)``, ``l`` ahead of the axle centre ``c`` (base_link), so the
automaton's REACHED (|p − x_t| ≤ tol_goal) leaves ``c`` up to ``l + tol_goal`` short of the
goal. "Goal reached" must mean base_link, so once the automaton reports REACHED the command
comes from this final approach instead, until ``|c − x_t| ≤ tol_goal``:

* Drive: with ``d = |x_t − c|`` and the bearing error ``e = wrap(atan2(x_t − c) − θ)``,
  ``v = k_a·d·cos e`` (clamped to ±v_max; ``v ≥ 0`` unless ``allow_reverse``) and
  ``ω = sat(k_w·e')`` with ``e'`` the error from the direction of travel (``e`` driving
  forward, ``wrap(e − π)`` backward). Then ``ḋ = −v cos e ≤ 0``: the distance never grows, so
  the axle stays in the disk of radius ``d₀ ≤ l + tol_goal`` around the goal where the phase
  began. The automaton does not steer in this phase; the goal must therefore lie at least
  ``tol_goal`` clear of the grown obstacles (the body then keeps ``margin − 2·tol_goal`` of
  clearance in the worst case).
* Yaw (optional, ``align_goal_yaw``): with base_link on the goal, turn on the spot
  ``ω = sat(k_w·wrap(ψ_goal − θ))`` until ``|ψ_goal − θ| ≤ yaw_tolerance_rad``. Without it
  (or without a goal orientation) the goal's orientation is ignored.
* Leaving: the phase ends when a new goal is set, or when ``d`` exceeds ``l + 2·tol_goal``
  (the robot was pushed away), and the automaton steers again.

The heading mapping steers the axle itself (l = 0), so only the yaw stage can act there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .unicycle_mapping import UnicycleParams, wrap_angle

#: Mode of a tick in the final approach (``~/state``, trajectories).
APPROACH = 'APPROACH'


@dataclass(frozen=True)
class ApproachCommand:
    """One tick of the final approach: (v, ω) for the base, and whether the goal is reached."""

    v: float
    omega: float
    reached: bool


def approach_command(pose: Sequence[float], goal: Sequence[float], goal_yaw: float | None,
                     tolerance: float, params: UnicycleParams) -> ApproachCommand:
    """The final-approach law of the module docstring for the axle pose (x, y, θ)."""
    x, y, theta = (float(v) for v in pose)
    dx, dy = goal[0] - x, goal[1] - y
    distance = math.hypot(dx, dy)
    k_w = params.approach_turn_gain
    if distance > tolerance:
        e = wrap_angle(math.atan2(dy, dx) - theta)
        v = params.approach_speed_gain * distance * math.cos(e)
        travel_error = e
        if v < 0.0 and not params.allow_reverse:
            v = 0.0                                  # goal behind: turn toward it first
        elif v < 0.0:
            travel_error = wrap_angle(e - math.pi)   # back onto it
        return ApproachCommand(_clamp(v, params.v_max),
                               _clamp(k_w * travel_error, params.omega_max), False)
    if params.align_goal_yaw and goal_yaw is not None and math.isfinite(goal_yaw):
        error = wrap_angle(goal_yaw - theta)
        if abs(error) > params.yaw_tolerance_rad:
            return ApproachCommand(0.0, _clamp(k_w * error, params.omega_max), False)
    return ApproachCommand(0.0, 0.0, True)


class FinalApproach:
    """The phase latch around :func:`approach_command` (module docstring).

    :meth:`command` is called every tick with whether the automaton reported REACHED for
    the controlled point; it returns None while the automaton steers, else the approach.
    """

    def __init__(self, params: UnicycleParams, tolerance: float) -> None:
        self.params = params
        self.tolerance = tolerance
        self.active = False

    def reset(self) -> None:
        """Back to the automaton (a new goal)."""
        self.active = False

    def command(self, pose: Sequence[float], goal: Sequence[float], goal_yaw: float | None,
                point_reached: bool) -> ApproachCommand | None:
        """The approach command, or None when the automaton's command applies."""
        if not self.params.final_approach:
            return None
        if self.active and math.hypot(goal[0] - pose[0], goal[1] - pose[1]) > self.leave_radius:
            self.active = False
        if point_reached:
            self.active = True
        if not self.active:
            return None
        return approach_command(pose, goal, goal_yaw, self.tolerance, self.params)

    @property
    def leave_radius(self) -> float:
        """Distance of base_link from the goal beyond which the automaton steers again."""
        return self.params.point_offset + 2.0 * self.tolerance


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
