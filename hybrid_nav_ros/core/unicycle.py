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

Obstacle radii (the rule used by every function here):

* A world disk radius is the controller's ``b_o = r_obs + robot_radius + margin``
  (controller.md §2): the physical obstacle ``r_obs`` grown by the body radius and a safety margin.
* The controller of the look-ahead mapping sees every disk grown by ``l`` more
  (:func:`inflated_params`, :func:`inflated_obstacles`): the body centre is within ``l`` of
  p, so p outside ``b_o + l`` keeps the axle outside ``b_o``.
* Body clearance (what :func:`simulate_unicycle` reports) is the distance from the axle
  centre to each physical obstacle minus the robot radius,
  ``|c − o_i| − r_obs,i − robot_radius = |c − o_i| − (b_o,i − margin)``; negative is contact.
  The look-ahead guarantee therefore means body clearance ≥ margin (+ δ while avoiding).

Speed check (controller.md §7a, "check that v_max/l ≤ ω_max"): decided as a *warning*
(:func:`feasibility_warnings`), not an error. When the controller's v_max exceeds
l·ω_max (or the body v_max), the direction-preserving saturation only slows p down; every
property of controller.md §3–§5 that holds for ṗ = u holds for ṗ = s·u with s ∈ (0, 1], but the
controller's own speed figure is no longer what the robot does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .automaton import JUMP_KINDS, HybridController, Mode, TickResult
from .errors import HybridNavError, ParameterError
from .geometry import Obstacles, Vec
from .params import SQRT2, ControllerParams, check_fields, param_field
from .simulation import RunResult, Trajectory, segment_clearance
from .worlds import World

MAPPINGS = ('lookahead', 'heading')
Pose = tuple[float, float, float]


@dataclass(frozen=True)
class UnicycleParams:
    """Unicycle robot and mapping parameters (controller.md §7). Defaults: TurtleBot 4 ([TBT4])."""

    mapping: str = param_field(
        'lookahead', '', "u -> (v, omega) mapping: 'lookahead' (near-identity "
        "diffeomorphism, docs/controller.md §7a) or 'heading' (heading alignment, §7b)",
        dynamic=False)
    lookahead_m: float = param_field(
        0.15, 'm', 'l: distance of the controlled point p ahead of the axle; b_o is '
        'inflated by l (docs/controller.md §7a)', low=0.0, low_open=True, dynamic=False)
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
    x, y, theta = _finite(pose, 3, 'pose')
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
    u1, u2 = _finite(u, 2, 'u')
    (theta,) = _finite((theta,), 1, 'theta')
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
    u1, u2 = _finite(u, 2, 'u')
    (theta,) = _finite((theta,), 1, 'theta')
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
    """The disks the controller of p must avoid: every b_o,i grown by l (controller.md §7a).

    No checks, so a node can grow perceived disks every tick; :func:`check_inflated`
    validates a world's disks once.
    """
    return Obstacles(obstacles.centres, obstacles.radii + lookahead, obstacles.ids)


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


def body_obstacles(obstacles: Obstacles, params: UnicycleParams) -> Obstacles:
    """Physical disks grown by the robot radius: radii b_o,i − margin = r_obs,i + r_robot.

    The axle centre's distance to these is the body clearance. Raises
    :class:`ParameterError` if some b_o,i leaves no physical obstacle (r_obs ≤ 0).
    """
    radii = obstacles.radii - params.safety_margin_m
    physical = radii - params.robot_radius_m
    if len(physical) and physical.min() <= 0.0:
        k = int(physical.argmin())
        raise ParameterError('robot_radius_m', f'b_o = {obstacles.radii[k]:g} of obstacle '
                             f'{obstacles.ids[k]} is not larger than robot_radius_m + '
                             'safety_margin_m: the world is not built for this robot',
                             params.robot_radius_m)
    return Obstacles(obstacles.centres, radii, obstacles.ids)


def feasibility_warnings(params: ControllerParams, uparams: UnicycleParams) -> list[str]:
    """Why the robot may move slower than the controller commands (controller.md §7a checks).

    The controller's |u| ≤ v_max_ctrl; the look-ahead map gives |v| ≤ |u| and |ω| ≤ |u|/l,
    so saturation never acts if v_max_ctrl ≤ v_max and v_max_ctrl/l ≤ ω_max.
    """
    out = []
    if params.v_max > uparams.v_max:
        out.append(f'controller v_max = {params.v_max:g} m/s exceeds the body v_max = '
                   f'{uparams.v_max:g} m/s: the command is scaled down')
    if uparams.mapping == 'lookahead' and params.v_max / uparams.lookahead_m > uparams.omega_max:
        out.append(f'v_max/l = {params.v_max / uparams.lookahead_m:.3g} rad/s exceeds '
                   f'omega_max = {uparams.omega_max:g} rad/s: turns are scaled down (keep '
                   f'l >= {params.v_max / uparams.omega_max:.3g} m or lower v_max)')
    return out


# -- the model --------------------------------------------------------------------------------
def arc_step(pose: Sequence[float], v: float, omega: float, dt: float) -> Pose:
    """Exact unicycle motion for (v, ω) constant over dt (a circular arc, or a line).

    The chord has length v·dt·sinc(ωdt/2) along θ + ωdt/2, a form that needs no case split
    at ω = 0.
    """
    x, y, theta = pose
    half = 0.5 * omega * dt
    chord = v * dt * _sinc(half)
    return (x + chord * math.cos(theta + half), y + chord * math.sin(theta + half),
            wrap_angle(theta + 2.0 * half))


def arc_sagitta(v: float, omega: float, dt: float) -> float:
    """Largest distance between the arc of :func:`arc_step` and its chord, R(1 − cos(φ/2))."""
    phi = abs(omega * dt)
    if phi == 0.0:
        return 0.0
    return abs(v) * dt * 2.0 * math.sin(0.25 * phi) ** 2 / phi


class UnicycleModel:
    """Simulated differential-drive base: limits, optional acceleration limits, exact arcs.

    The velocity (v, ω) is piecewise constant: at each step it moves toward the command by
    at most a·dt (when an acceleration limit is set), is clipped to v_max and ω_max, and the
    pose then follows the exact arc. A non-finite command raises and changes nothing.
    """

    def __init__(self, params: UnicycleParams, pose: Sequence[float]) -> None:
        self.params = params
        self.pose: Pose = _finite(pose, 3, 'pose')
        self.v = 0.0
        self.omega = 0.0

    def step(self, v_cmd: float, omega_cmd: float, dt: float) -> Pose:
        """Apply (v_cmd, ω_cmd) for dt seconds; returns the new pose (x, y, θ)."""
        v_cmd, omega_cmd, dt = _finite((v_cmd, omega_cmd, dt), 3, 'command')
        if dt <= 0.0:
            raise HybridNavError(f'step: dt must be > 0, got {dt}')
        prm = self.params
        v = _toward(self.v, v_cmd, prm.v_accel_limit * dt)
        omega = _toward(self.omega, omega_cmd, prm.omega_accel_limit * dt)
        self.v = max(-prm.v_max, min(prm.v_max, v))
        self.omega = max(-prm.omega_max, min(prm.omega_max, omega))
        self.pose = arc_step(self.pose, self.v, self.omega, dt)
        return self.pose

    def body_twist(self) -> tuple[float, float]:
        """The applied (v, ω): body-frame linear.x and angular.z of the odometry twist."""
        return self.v, self.omega


# -- offline closed loop ------------------------------------------------------------------------
@dataclass
class UnicycleTrajectory(Trajectory):
    """:class:`Trajectory` whose ``x`` is the axle centre, plus heading, p and (v, ω)."""

    theta: list[float] = field(default_factory=list)
    point: list[tuple[float, float]] = field(default_factory=list)
    twist: list[tuple[float, float]] = field(default_factory=list)


def simulate_unicycle(world: World, uparams: UnicycleParams, mapping: str | None = None, *,
                      noise_sigma: float = 0.0, seed: int | None = None,
                      theta0: float | None = None, max_time_s: float | None = None
                      ) -> RunResult:
    """The hybrid controller driving a unicycle on ``world`` until an outcome.

    The controller (``world.params``, inflated by l for the look-ahead map) ticks on the
    controlled point of the measured pose and sees the inflated disks; the model integrates
    (x, y, θ) with exact arcs. ``mapping`` overrides ``uparams.mapping``; ``theta0`` is the
    initial heading (default: facing the target); ``noise_sigma`` [m] perturbs the measured
    axle position. ``min_clearance_m`` is the body clearance of the module docstring, a lower
    bound over each arc (chord clearance minus sagitta); ``collided`` means body contact.
    REACHED means the controlled point is within goal_tolerance of the target.
    """
    up = uparams if mapping is None else dataclasses.replace(uparams, mapping=mapping)
    prm = inflated_params(world.params, up.point_offset)
    seen = inflated_obstacles(world.obstacles, up.point_offset)
    check_inflated(seen, prm)
    body = body_obstacles(world.obstacles, up)
    ctl = HybridController(prm, world.target)
    if theta0 is None:
        theta0 = math.atan2(world.target[1] - world.start[1], world.target[0] - world.start[0])
    model = UnicycleModel(up, (world.start[0], world.start[1], theta0))
    rng = np.random.default_rng(seed)
    dt = prm.dt
    traj = UnicycleTrajectory()
    jumps = {k: 0 for k in JUMP_KINDS}
    escapes = q_switches = n_jumps = 0
    path, clearance = 0.0, body.clearance(world.start)
    last_mode, last_q, outcome = None, None, None
    horizon = world.max_time_s if max_time_s is None else max_time_s
    for k in range(int(math.ceil(horizon / dt)) + 1):
        t = k * dt
        x, y, theta = model.pose
        noise = rng.normal(0.0, noise_sigma, 2) if noise_sigma > 0.0 else (0.0, 0.0)
        point = control_point((x + noise[0], y + noise[1], theta), up)
        res = ctl.tick(point, seen, t)
        for ev in res.events:
            jumps[ev.kind] += 1
            traj.events.append((ev, (x, y)))
        n_jumps += len(res.events)
        q_switches += int(last_q is not None and res.state.q != last_q)
        escapes += int(res.mode == Mode.ESCAPE and last_mode != Mode.ESCAPE)
        last_q, last_mode = res.state.q, res.mode
        v, omega = unicycle_command(res.u, theta, up)
        stopped = res.mode in (Mode.REACHED, Mode.BLOCKED, Mode.JUMP_LIMIT)
        nxt = model.pose if stopped else model.step(v, omega, dt)
        _record(traj, t, n_jumps, res, (x, y, theta), point,
                (0.0, 0.0) if stopped else model.body_twist(),
                ctl.flow_potential(control_point(nxt, up)))
        if stopped:
            outcome = res.mode
            break
        clearance = min(clearance, segment_clearance((x, y), nxt[:2], body)
                        - arc_sagitta(model.v, model.omega, dt))
        path += math.hypot(nxt[0] - x, nxt[1] - y)
        if clearance < 0.0:
            break
    return RunResult(
        world=world.name, controller=f'hybrid-unicycle-{up.mapping}',
        reached=outcome == Mode.REACHED, collided=clearance < 0.0,
        blocked=outcome == Mode.BLOCKED, time_s=traj.t[-1], path_length_m=path,
        min_clearance_m=clearance, jumps=jumps, escapes=escapes, q_switches=q_switches,
        noise_sigma=noise_sigma, seed=seed, trajectory=traj)


def _record(traj: UnicycleTrajectory, t: float, n_jumps: int, res: TickResult, pose: Pose,
            point: Vec, twist: tuple[float, float], potential_next: float) -> None:
    """One row of the trajectory: the state at t and the command applied from t."""
    traj.t.append(t)
    traj.j.append(n_jumps)
    traj.x.append((pose[0], pose[1]))
    traj.theta.append(pose[2])
    traj.point.append(point)
    traj.q.append(res.state.q)
    traj.p.append(res.state.p)
    traj.c.append(res.state.c)
    traj.potential.append(res.potential)
    traj.potential_next.append(potential_next)
    traj.mode.append(res.mode.value)
    traj.u.append((float(res.u[0]), float(res.u[1])))
    traj.twist.append(twist)


# -- helpers ------------------------------------------------------------------------------------
def _least_c0(params: ControllerParams, bo: float) -> float:
    """Least c0 with b_o + c0 > √2(b_o + δ) (controller.md §3.5)."""
    return (SQRT2 - 1.0) * bo + SQRT2 * params.delta


def _ratio(limit: float, value: float) -> float:
    """limit/|value|, +inf for value = 0 (no constraint)."""
    return limit / abs(value) if value else math.inf


def _toward(current: float, target: float, max_change: float) -> float:
    """target, or current moved toward it by at most max_change (> 0; 0 = unlimited)."""
    if max_change <= 0.0:
        return target
    return current + max(-max_change, min(max_change, target - current))


def _sinc(a: float) -> float:
    """sin(a)/a, with its Taylor series near 0."""
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


def _finite(values: Sequence[float], n: int, name: str) -> tuple[float, ...]:
    """n finite floats, or :class:`HybridNavError` naming ``name``."""
    try:
        out = tuple(float(values[i]) for i in range(n))
    except (TypeError, ValueError, IndexError):
        raise HybridNavError(f'{name}: expected {n} numbers, got {values!r}') from None
    if not all(math.isfinite(v) for v in out):
        raise HybridNavError(f'{name}: must be finite, got {out}')
    return out
