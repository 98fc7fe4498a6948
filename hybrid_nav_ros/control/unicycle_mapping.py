"""Differential-drive (unicycle) robots under the point-mass hybrid controller (controller.md §7).

Model: ``ẋ = v cosθ, ẏ = v sinθ, θ̇ = ω``. The hybrid controller of controller.md §3–§5 is
unchanged; it steers a *controlled point* and its command ``u = (u1, u2)`` (world frame) is
mapped to ``(v, ω)`` by one of two mappings:

* ``lookahead`` (controller.md §7a, recommended): the near-identity diffeomorphism of Olfati-Saber.
  The controlled point is ``p = (x, y) + l(cosθ, sinθ)`` and
  ``v = cosθ u1 + sinθ u2``, ``ω = (−sinθ u1 + cosθ u2)/l``, so ``ṗ = u`` exactly.
  Saturation scales ``u`` by ``s = min(1, v_max/|v|, ω_max/|ω|)`` *before* the mapping, so
  ``ṗ = s·u`` keeps the direction of ``u`` (still a descent direction of V_q, and a shorter
  step never breaks the step guard of controller.md §5.2). With ``allow_reverse = false`` the robot
  turns on the spot while u points behind it; then ṗ ≠ u (weaker guarantee).
* ``heading`` (controller.md §7b, [TBT4] form, for comparison): the controlled point is the axle
  centre itself (as in [TBT4]); ``e = wrap(θ − atan2(u2, u1))``,
  ``v = min(v_max, k_v|u|(1 + cos e)/2)``, ``ω = sat_ω_max(−k_sin sin e − k_e e)``.
  No guarantee transfers: the body lags the heading of u.

Goal reached: the automaton's REACHED concerns the controlled point, l ahead of base_link;
with ``final_approach`` (default) :mod:`.final_approach` then drives base_link itself onto
the goal (and, with ``align_goal_yaw``, turns to the goal's yaw), so "reached" means base_link
within ``goal_tolerance``. Otherwise the goal orientation is ignored.

Obstacle radii (the rule used by every function here):

* A world disk radius is the controller's ``b_o = r_obs + robot_radius + margin``
  (controller.md §2): the physical obstacle ``r_obs`` grown by the body radius and a safety margin.
* The controller of the look-ahead mapping sees every disk grown by ``l`` more
  (:func:`inflated_params`, :func:`inflated_obstacles`): the body centre is within ``l`` of
  p, so p outside ``b_o + l`` keeps the axle outside ``b_o``.
* Body clearance (what :func:`~..sim.unicycle_model.simulate_unicycle` reports) is the
  distance from the axle centre to each physical obstacle minus the robot radius,
  ``|c − o_i| − r_obs,i − robot_radius = |c − o_i| − (b_o,i − margin)``; negative is contact.
  The look-ahead guarantee therefore means body clearance ≥ margin (+ δ while avoiding).

Speed check (controller.md §7a, "check that v_max/l ≤ ω_max"): decided as a *warning*
(:func:`feasibility_warnings`), not an error. When the controller's v_max exceeds
l·ω_max (or the body v_max), the direction-preserving saturation only slows p down; every
property of controller.md §3–§5 that holds for ṗ = u holds for ṗ = s·u with s ∈ (0, 1], but the
controller's own speed figure is no longer what the robot does. The TurtleBot default
l = 0.1 m is below v_max/ω_max = 0.147 m on purpose (controller.md §7a.2): with l = 0.15
the grown obstacles left no room in 0.85 m gaps; by controller.md eq. (7a.1) the saturation
only slows the flow of p down, to no less than l·ω_max/v_max = 68 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import HybridNavError, ParameterError
from .geometry import Obstacles, Vec
from .params import ControllerParams, SQRT2, check_fields, param_field

MAPPINGS = ('lookahead', 'heading')
Pose = tuple[float, float, float]


@dataclass(frozen=True)
class UnicycleParams:
    """Unicycle robot and mapping parameters (controller.md §7). Defaults: TurtleBot 4 ([TBT4])."""

    mapping: str = param_field(
        'lookahead', '', "u -> (v, omega) mapping: 'lookahead' (near-identity "
        "diffeomorphism, controller.md §7a) or 'heading' (heading alignment, §7b)",
        dynamic=False)
    lookahead_m: float = param_field(
        0.1, 'm', 'l: distance of the controlled point p ahead of the axle; b_o is '
        'inflated by l (controller.md §7a.2: 0.1 lets the TurtleBot through 0.85 m gaps)',
        low=0.0, low_open=True, dynamic=False)
    v_max: float = param_field(
        0.31, 'm/s', 'body speed limit |v| (TurtleBot 4: 0.31)', low=0.0, low_open=True)
    omega_max: float = param_field(
        1.9, 'rad/s', 'turn-rate limit |omega| (TurtleBot 4: 1.9)', low=0.0, low_open=True)
    allow_reverse: bool = param_field(
        True, '', 'lookahead mapping: allow v < 0; false clamps v >= 0 (weaker guarantee)')
    heading_speed_gain: float = param_field(
        1.0, '1', 'k_v of the heading law, v = min(v_max, k_v |u| (1 + cos e)/2); [TBT4] '
        'uses 0.1 on its unsaturated u = 1.5(x_d - x), ours is a velocity already',
        low=0.0, low_open=True)
    heading_sin_gain: float = param_field(
        0.8, 'rad/s', 'k_sin of the heading law, omega = sat(-k_sin sin e - k_e e) [TBT4]',
        low=0.0)
    heading_angle_gain: float = param_field(
        0.8, 'rad/s', 'k_e of the heading law, omega = sat(-k_sin sin e - k_e e) [TBT4]',
        low=0.0)
    v_accel_limit: float = param_field(
        0.0, 'm/s^2', 'model: |dv/dt| limit of the simulated base; 0 = off', low=0.0)
    omega_accel_limit: float = param_field(
        0.0, 'rad/s^2', 'model: |domega/dt| limit of the simulated base; 0 = off', low=0.0)
    final_approach: bool = param_field(
        True, '', 'after the controlled point reached the goal, drive base_link onto it: '
        'goal reached = base_link within goal_tolerance (control.final_approach); false = '
        'the controlled point only, base_link stops up to l short')
    approach_speed_gain: float = param_field(
        1.5, '1/s', 'k_a of the final approach, v = k_a d cos e (d: base_link to goal)',
        low=0.0, low_open=True)
    approach_turn_gain: float = param_field(
        2.0, '1/s', 'k_w of the final approach and the yaw alignment, omega = sat(k_w e)',
        low=0.0, low_open=True)
    align_goal_yaw: bool = param_field(
        False, '', 'after the final approach, turn on the spot to the yaw of the goal pose '
        '(goal_pose orientation); false ignores the goal orientation')
    yaw_tolerance_rad: float = param_field(
        0.05, 'rad', 'yaw alignment stops within this of the goal yaw', low=0.0,
        low_open=True, high=math.pi)
    robot_radius_m: float = param_field(
        0.18, 'm', 'radius of the robot body disk around the axle centre', low=0.0,
        low_open=True, dynamic=False)
    safety_margin_m: float = param_field(
        0.05, 'm', 'margin in b_o = r_obs + robot_radius + margin (localisation error)',
        low=0.0, dynamic=False)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.mapping not in MAPPINGS:
            raise ParameterError('mapping', f'choose one of {", ".join(MAPPINGS)}',
                                 self.mapping)
        if self.heading_sin_gain + self.heading_angle_gain <= 0.0:
            raise ParameterError('heading_angle_gain', 'needs k_sin + k_e > 0, else the '
                                 'heading law never turns', self.heading_angle_gain)

    @property
    def point_offset(self) -> float:
        """Distance of the controlled point ahead of the axle: l, or 0 for ``heading``."""
        return self.lookahead_m if self.mapping == 'lookahead' else 0.0


# -- mappings (controller.md §7a, §7b) ------------------------------------------------------------
def wrap_angle(a: float) -> float:
    """a wrapped into [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def lookahead_point(x: float, y: float, theta: float, lookahead: float) -> Vec:
    """p = (x, y) + l(cosθ, sinθ) (controller.md §7a)."""
    return (x + lookahead * math.cos(theta), y + lookahead * math.sin(theta))


def control_point(pose: Sequence[float], params: UnicycleParams) -> Vec:
    """The point the hybrid controller steers: p (lookahead) or the axle centre (heading)."""
    x, y, theta = finite_values(pose, 3, 'pose')
    return lookahead_point(x, y, theta, params.point_offset)


def lookahead_command(u: Sequence[float], theta: float, params: UnicycleParams
                      ) -> tuple[float, float]:
    """(v, ω) = s·diag(1, 1/l)·R(θ)ᵀ·u with s = min(1, v_max/|v|, ω_max/|ω|) (controller.md §7a).

    The scaling acts on u as a whole, so ṗ = s·u keeps the direction of u.

    No-reverse mode (``allow_reverse`` false): when u points behind the axle (v < 0) the
    robot turns on the spot toward u's side, v = 0 and lω = ±|u| (before the scaling), so
    p moves at the commanded speed across the heading with ṗ·u ≥ 0: V_q does not increase
    to first order, but ṗ ≠ u (the weaker guarantee of controller.md §7a). Plain clamping of v
    would deadlock with u straight behind (ω = 0); the tie turns left.
    """
    u1, u2 = finite_values(u, 2, 'u')
    (theta,) = finite_values((theta,), 1, 'theta')
    c, s_ = math.cos(theta), math.sin(theta)
    v = c * u1 + s_ * u2
    lateral = -s_ * u1 + c * u2
    if v < 0.0 and not params.allow_reverse:
        v, lateral = 0.0, math.hypot(u1, u2) * (1.0 if lateral >= 0.0 else -1.0)
    omega = lateral / params.lookahead_m
    scale = min(1.0, _ratio(params.v_max, v), _ratio(params.omega_max, omega))
    return scale * v, scale * omega


def heading_command(u: Sequence[float], theta: float, params: UnicycleParams
                    ) -> tuple[float, float]:
    """[TBT4] heading alignment (controller.md §7b): turn toward u, drive when roughly aligned.

    e = wrap(θ − atan2(u2, u1)); v = min(v_max, k_v|u|(1 + cos e)/2) ≥ 0;
    ω = sat_ω_max(−k_sin sin e − k_e e). u = 0 gives (0, 0).
    """
    u1, u2 = finite_values(u, 2, 'u')
    (theta,) = finite_values((theta,), 1, 'theta')
    speed = math.hypot(u1, u2)
    if speed == 0.0:
        return 0.0, 0.0
    e = wrap_angle(theta - math.atan2(u2, u1))
    v = min(params.v_max, params.heading_speed_gain * speed * 0.5 * (1.0 + math.cos(e)))
    omega = -params.heading_sin_gain * math.sin(e) - params.heading_angle_gain * e
    return v, max(-params.omega_max, min(params.omega_max, omega))


def unicycle_command(u: Sequence[float], theta: float, params: UnicycleParams
                     ) -> tuple[float, float]:
    """(v, ω) for the world-frame command u by ``params.mapping``."""
    if params.mapping == 'lookahead':
        return lookahead_command(u, theta, params)
    return heading_command(u, theta, params)


# -- radii: inflation by l and the physical obstacles ---------------------------------------
def inflated_params(params: ControllerParams, lookahead: float) -> ControllerParams:
    """Controller parameters for the look-ahead point: b_o + l, re-validated (controller.md §7a).

    Raises :class:`ParameterError` naming ``c0`` with the least value that makes the
    inflated radius feasible (b_o + l + c0 > √2(b_o + l + δ), controller.md §3.5).
    """
    if lookahead == 0.0:
        return params
    bo = params.obstacle_radius + lookahead
    try:
        return params.replace(obstacle_radius=bo)
    except ParameterError as exc:
        raise ParameterError('c0', f'inflating b_o = {params.obstacle_radius:g} by the '
                             f'look-ahead l = {lookahead:g} to {bo:g} breaks "{exc.rule}"; '
                             'raise c0 '
                             f'above {_least_c0(params, bo):.4g} or reduce lookahead_m or '
                             'delta', params.c0) from None


def inflated_obstacles(obstacles: Obstacles, lookahead: float) -> Obstacles:
    """The obstacles the controller of p must avoid: every b_o,i (capsule radius ρ_i) grown
    by l (controller.md §7a); capsules keep their segments.

    No checks, so a node can grow perceived disks every tick; :func:`check_inflated`
    validates a world's disks once.
    """
    return Obstacles(obstacles.centres, obstacles.radii + lookahead, obstacles.ids,
                     obstacles.half_axes)


def check_inflated(grown: Obstacles, params: ControllerParams) -> None:
    """Grown disks must be feasible radii (controller.md §3.5) and pairwise disjoint (paper eq. 4).

    Raises :class:`ParameterError` naming ``c0`` (with its least feasible value) or
    ``lookahead_m`` (with the overlapping pair).
    """
    for k, r in enumerate(grown.radii):
        try:
            params.check_obstacle_radius(float(r), f'obstacles[{k}].radius')
        except ParameterError as exc:
            raise ParameterError('c0', f'obstacle {grown.ids[k]} grown to {r:g} by the '
                                 f'look-ahead: {exc.rule}; raise c0 above '
                                 f'{_least_c0(params, float(r)):.4g} or reduce lookahead_m',
                                 params.c0) from None
    for k in range(len(grown)):
        for j in range(k):
            gap = float(np.hypot(*(grown.centres[k] - grown.centres[j]))
                        - grown.radii[k] - grown.radii[j])
            if gap <= 0.0:
                raise ParameterError('lookahead_m', f'obstacles {grown.ids[j]} and '
                                     f'{grown.ids[k]} overlap by {-gap:.3g} m once grown by '
                                     'the look-ahead (paper eq. 4); reduce lookahead_m')


def feasibility_warnings(params: ControllerParams, uparams: UnicycleParams) -> list[str]:
    """Why the robot may move slower than the controller commands (controller.md §7a checks).

    The controller's |u| ≤ v_max_ctrl; the look-ahead map gives |v| ≤ |u| and |ω| ≤ |u|/l,
    so saturation never acts if v_max_ctrl ≤ v_max and v_max_ctrl/l ≤ ω_max; otherwise the
    scale s of :func:`lookahead_command` stays at least min(1, v_max/v_max_ctrl,
    l·ω_max/v_max_ctrl) (controller.md eq. 7a.1: a slower flow, not a different one).
    """
    out = []
    if params.v_max > uparams.v_max:
        out.append(f'controller v_max = {params.v_max:g} m/s exceeds the body v_max = '
                   f'{uparams.v_max:g} m/s: the command is scaled down')
    if uparams.mapping == 'lookahead' and params.v_max / uparams.lookahead_m > uparams.omega_max:
        floor = uparams.lookahead_m * uparams.omega_max / params.v_max
        out.append(f'v_max/l = {params.v_max / uparams.lookahead_m:.3g} rad/s exceeds '
                   f'omega_max = {uparams.omega_max:g} rad/s: turns are scaled down, to no '
                   f'less than {floor:.0%} of the commanded speed (keep '
                   f'l >= {params.v_max / uparams.omega_max:.3g} m or lower v_max to avoid it)')
    return out


# -- helpers ------------------------------------------------------------------------------------
def _least_c0(params: ControllerParams, bo: float) -> float:
    """Least c0 with b_o + c0 > √2(b_o + δ) (controller.md §3.5)."""
    return (SQRT2 - 1.0) * bo + SQRT2 * params.delta


def _ratio(limit: float, value: float) -> float:
    """limit/|value|, +inf for value = 0 (no constraint)."""
    return limit / abs(value) if value else math.inf


def finite_values(values: Sequence[float], n: int, name: str) -> tuple[float, ...]:
    """n finite floats, or :class:`HybridNavError` naming ``name``."""
    try:
        out = tuple(float(values[i]) for i in range(n))
    except (TypeError, ValueError, IndexError):
        raise HybridNavError(f'{name}: expected {n} numbers, got {values!r}') from None
    if not all(math.isfinite(v) for v in out):
        raise HybridNavError(f'{name}: must be finite, got {out}')
    return out
