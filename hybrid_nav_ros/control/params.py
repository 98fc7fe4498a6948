"""Parameters of the hybrid controller: one dataclass, its units, ranges and rules.

Every consumer derives from :class:`ControllerParams`: the ROS parameter declarations
(descriptions, ranges, read-only flags), the YAML files in ``config/`` and the validation
of live updates all read :func:`describe` and :meth:`ControllerParams.validate`.
Symbols and defaults follow controller.md §2 (table "robot" / "paper"); the cross-field rules are
controller.md §2 and §3.5.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from ..errors import ParameterError

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class FieldInfo:
    """What a parameter means: unit, allowed interval and whether it may change live."""

    name: str
    type: type
    default: Any
    unit: str
    description: str
    low: float | None
    high: float | None
    low_open: bool
    high_open: bool
    dynamic: bool

    def range_text(self) -> str:
        """Human-readable interval, e.g. ``(0, 1)`` or ``[0, inf)``."""
        lo = '-inf' if self.low is None else f'{self.low:g}'
        hi = 'inf' if self.high is None else f'{self.high:g}'
        left = '(' if self.low_open or self.low is None else '['
        right = ')' if self.high_open or self.high is None else ']'
        return f'{left}{lo}, {hi}{right}'


def param_field(default: Any, unit: str, description: str, *, low: float | None = None,
                high: float | None = None, low_open: bool = False, high_open: bool = False,
                dynamic: bool = True) -> Any:
    """Declare one dataclass field with its metadata (unit, range, live-tunable flag)."""
    return field(default=default, metadata={
        'unit': unit, 'description': description, 'low': low, 'high': high,
        'low_open': low_open, 'high_open': high_open, 'dynamic': dynamic})


@dataclass(frozen=True)
class ControllerParams:
    """Hybrid controller parameters (controller.md §2). Defaults are the ``robot`` profile.

    Construction validates every single-field range and every cross-field rule and raises
    :class:`ParameterError` naming the parameter and the rule.
    """

    obstacle_radius: float = param_field(
        0.5, 'm', 'b_o: safety radius = physical obstacle radius + rho (rho = robot_radius '
        '+ safety_margin; a unicycle adds its look-ahead l itself), the common radius of '
        'disk worlds; obstacle i is detected iff |x-o_i| <= b_o + c',
        low=0.0, low_open=True, dynamic=False)
    robot_radius: float = param_field(
        0.18, 'm', 'r_robot: radius of the robot body disk; with the margin it makes the '
        'inflation rho = r_robot + m of every physical shape (circle r -> b_o = r + rho, '
        'wall -> capsule of radius rho); 0 = a point robot', low=0.0, dynamic=False)
    safety_margin: float = param_field(
        0.05, 'm', 'm: clearance kept between the robot body and a physical surface '
        '(localisation error, braking); part of the inflation rho = r_robot + m',
        low=0.0, dynamic=False)
    delta: float = param_field(
        0.1, 'm', 'delta: margin between the wedge boundary and the ball; r_s = b_o + delta',
        low=0.0, low_open=True, dynamic=False)
    c0: float = param_field(
        0.6, 'm', 'c_o: nominal detection margin; must satisfy b_o + c_o > sqrt(2)(b_o + delta)',
        low=0.0, low_open=True, dynamic=False)
    c_min: float = param_field(
        0.02, 'm', 'c_min: floor of the detection-radius reduction; must exceed v_max*dt',
        low=0.0, low_open=True, dynamic=False)
    eta: float = param_field(
        0.9, '1', 'eta: reduction factor of c at a multiple detection (jump G1b)',
        low=0.0, high=1.0, low_open=True, high_open=True, dynamic=False)
    epsilon: float = param_field(
        0.1, 'm', 'epsilon: exit band; reset (G3) only when nothing is within b_o + c_o + epsilon',
        low=0.0, low_open=True)
    epsilon_hold: float = param_field(
        0.03, 'm', 'epsilon_l: hold band keeping the stored obstacle detected (Schmitt trigger)',
        low=0.0)
    mu: float = param_field(
        1.2, '1', 'mu: hysteresis flow bound, flow while V_q <= mu V_(3-q)', low=1.0,
        low_open=True)
    lam: float = param_field(
        0.1, '1', 'lambda: hysteresis, switch q when V_q >= (mu - lambda) V_(3-q); '
        'needs 0 < lambda < mu - 1', low=0.0, low_open=True)
    k: float = param_field(
        1.0, '1/s', 'k: gradient gain of the steering law kappa = -k grad V_q (eq. 12)',
        low=0.0, low_open=True)
    kappa_b: float = param_field(
        1.0, 'm', 'kappa_B: barrier weight per length scale, k_B = kappa_B * L_b '
        '(controller.md §4.2)',
        low=0.0, low_open=True)
    barrier_length: float = param_field(
        0.0, 'm', 'L_b: barrier length scale y = d/L_b; 0 derives L_b = (b_o + c_o)/sqrt(2) - r_s '
        '(controller.md §3.5)', low=0.0, dynamic=False)
    v_max: float = param_field(
        0.3, 'm/s', 'v_max: speed saturation (keeps the direction of the command)',
        low=0.0, low_open=True)
    control_rate_hz: float = param_field(
        20.0, 'Hz', '1/dt: rate of the discrete-time hybrid tick', low=0.0, low_open=True,
        high=1000.0, dynamic=False)
    beta: float = param_field(
        0.5, '1', 'beta: discrete-time step guard |u| dt <= beta * d (controller.md §5.2)',
        low=0.0, high=1.0, low_open=True, high_open=True)
    attraction_cap: float = param_field(
        0.0, 'm', 'rho_a: Huber cap on the attractive gradient; 0 = off (paper-faithful)',
        low=0.0)
    goal_tolerance: float = param_field(
        0.05, 'm', 'tol_goal: stop radius around the target', low=0.0, low_open=True)

    def __post_init__(self) -> None:
        self.validate()

    # -- derived quantities (controller.md §2, §3.5, §5.3) ---------------------------------------
    @property
    def dt(self) -> float:
        """Control period Δt [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def inflation(self) -> float:
        """ρ = robot_radius + safety_margin: growth of a physical shape into Ō = O ⊕ ρ·B̄ (R1)."""
        return self.robot_radius + self.safety_margin

    @property
    def hysteresis(self) -> float:
        """h = μ − λ, the only hysteresis figure that matters with jump priority."""
        return self.mu - self.lam

    def safety_radius(self, obstacle_radius: float | None = None) -> float:
        """r_s = b_o + δ, radius of the rounded forbidden cone H_q (controller.md §3.3)."""
        bo = self.obstacle_radius if obstacle_radius is None else obstacle_radius
        return bo + self.delta

    def barrier_scale(self, obstacle_radius: float | None = None) -> float:
        """L_b: explicit value, or d_entry = (b_o + c_o)/√2 − r_s (controller.md §3.5)."""
        if self.barrier_length > 0.0:
            return self.barrier_length
        bo = self.obstacle_radius if obstacle_radius is None else obstacle_radius
        return (bo + self.c0) / SQRT2 - self.safety_radius(bo)

    @property
    def max_reductions(self) -> int:
        """m_max = ⌊ln(c_min/c_o)/ln η⌋, the most G1b factors ever applied (controller.md §5.3)."""
        return max(0, math.floor(math.log(self.c_min / self.c0) / math.log(self.eta)))

    @property
    def max_jumps_per_tick(self) -> int:
        """J_MAX = m_max + 4 (controller.md §5.3)."""
        return self.max_reductions + 4

    # -- validation -----------------------------------------------------------------------
    def validate(self) -> None:
        """Raise :class:`ParameterError` on the first violated range or cross-field rule."""
        for info in describe():
            _check_field(info, getattr(self, info.name))
        self.check_obstacle_radius(self.obstacle_radius, 'obstacle_radius')
        if not self.lam < self.mu - 1.0:
            raise ParameterError('lam', f'needs 0 < lambda < mu - 1 = {self.mu - 1.0:g} so '
                                 'that h = mu - lambda > 1 (controller.md §5.3)', self.lam)
        if not self.c_min < self.c0:
            raise ParameterError('c_min', f'needs c_min < c0 = {self.c0:g}', self.c_min)
        if not self.c_min > self.v_max * self.dt:
            raise ParameterError(
                'c_min', f'needs c_min > v_max*dt = {self.v_max * self.dt:g} so that one step '
                'cannot cross the detection margin (controller.md §5.3)', self.c_min)

    def check_obstacle_radius(self, bo: float, name: str = 'obstacle_radius') -> None:
        """Rules involving b_o: feasibility of head-on entry and L_b > 0 (controller.md §3.5)."""
        if not bo > 0.0:
            raise ParameterError(name, 'needs b_o > 0', bo)
        r_s = self.safety_radius(bo)
        if not bo + self.c0 > SQRT2 * r_s:
            raise ParameterError(
                'c0', f'needs b_o + c0 > sqrt(2)*(b_o + delta) = {SQRT2 * r_s:.4g} for b_o = '
                f'{bo:g} (head-on entry outside H_1 and H_2, controller.md §3.5)', self.c0)
        if not self.barrier_scale(bo) > 0.0:
            raise ParameterError('barrier_length', 'needs L_b > 0', self.barrier_scale(bo))

    # -- construction helpers -------------------------------------------------------------
    def replace(self, **changes: Any) -> 'ControllerParams':
        """A validated copy with ``changes`` applied (values are coerced to float)."""
        return dataclasses.replace(self, **coerce_values(changes))

    def to_dict(self) -> dict[str, float]:
        """Field name → value, for YAML, JSON and ROS parameter files."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def unchecked(cls, **values: Any) -> 'ControllerParams':
        """Build WITHOUT validation, for experiments that break a rule on purpose.

        The hysteresis study needs μ − λ = 1, which the rules forbid; nodes never use this.
        """
        obj = cls.__new__(cls)
        for f in fields(cls):
            object.__setattr__(obj, f.name, float(values.get(f.name, f.default)))
        return obj


#: controller.md §2 profiles. ``robot`` is the package default (a TurtleBot-class body:
#: robot_radius 0.18 m, safety_margin 0.05 m, so its b_o = 0.5 m worlds hold physical disks of
#: 0.27 m); ``paper`` reproduces the paper's scenario coordinates with the safe geometry of
#: controller.md §3.
PROFILES: dict[str, dict[str, float]] = {
    'robot': {},
    # The paper's robot is a point (rho = 0): b_o is the physical obstacle radius itself.
    'paper': {
        'obstacle_radius': 0.3, 'robot_radius': 0.0, 'safety_margin': 0.0,
        'delta': 0.03, 'c0': 0.3, 'c_min': 0.01, 'eta': 0.9,
        'epsilon': 0.05, 'epsilon_hold': 0.02, 'mu': 1.2, 'lam': 0.1, 'k': 1.0,
        'kappa_b': 1.0, 'v_max': 0.5, 'control_rate_hz': 100.0, 'beta': 0.5,
        'goal_tolerance': 0.02,
    },
    # TurtleBot 4 (controller.md §7): b_o = r_obs 0.2 + robot 0.18 + margin 0.05, before the
    # look-ahead inflation by l = 0.1 (b_o + l + c0 > sqrt(2)(b_o + l + delta) holds for
    # b_o + l < 0.91); v_max/l = 2.8 > omega_max = 1.9, so the look-ahead map scales sharp
    # turns down to no less than 68 % (controller.md §7a, eq. 7a.1: the guarantees hold).
    'turtlebot': {
        'obstacle_radius': 0.43, 'robot_radius': 0.18, 'safety_margin': 0.05,
        'delta': 0.05, 'c0': 0.45, 'c_min': 0.02, 'eta': 0.9,
        'epsilon': 0.1, 'epsilon_hold': 0.03, 'mu': 1.2, 'lam': 0.1, 'k': 1.0,
        'kappa_b': 1.0, 'v_max': 0.28, 'control_rate_hz': 20.0, 'beta': 0.5,
        'goal_tolerance': 0.05,
    },
}


#: The robot model each profile is made for (holonomic point mass unless listed); the
#: default of ``bringup``, ``hybrid-nav run`` and the generated parameter files.
PROFILE_ROBOT_MODELS: dict[str, str] = {'turtlebot': 'unicycle'}


def robot_model_of(profile_name: str) -> str:
    """``holonomic`` or ``unicycle``: the model of :data:`PROFILE_ROBOT_MODELS`."""
    return PROFILE_ROBOT_MODELS.get(profile_name, 'holonomic')


def profile(name: str, **overrides: Any) -> ControllerParams:
    """The named profile with ``overrides`` applied, validated."""
    if name not in PROFILES:
        raise ParameterError('profile', f'unknown profile, choose one of {sorted(PROFILES)}',
                             name)
    values = dict(PROFILES[name])
    values.update(coerce_values(overrides))
    return ControllerParams(**values)


def describe(cls: type = ControllerParams) -> list[FieldInfo]:
    """Metadata of every field of a parameter dataclass, in declaration order."""
    out = []
    for f in fields(cls):
        m = f.metadata
        out.append(FieldInfo(f.name, type(f.default), f.default, m['unit'], m['description'],
                             m['low'], m['high'], m['low_open'], m['high_open'],
                             m['dynamic']))
    return out


def coerce_values(values: Mapping[str, Any], cls: type = ControllerParams) -> dict[str, Any]:
    """Check names against ``cls`` and convert values to each field's type.

    Accepts strings (``--set k=2``), ints for float fields and bools; raises
    :class:`ParameterError` for unknown names and values that do not convert.
    """
    infos = {i.name: i for i in describe(cls)}
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name not in infos:
            raise ParameterError(name, f'unknown parameter, known: {", ".join(infos)}')
        out[name] = _convert(infos[name], value)
    return out


def _convert(info: FieldInfo, value: Any) -> Any:
    try:
        if info.type is bool:
            if isinstance(value, str):
                lowered = value.strip().lower()
                if lowered not in ('true', 'false', '1', '0'):
                    raise ValueError(value)
                return lowered in ('true', '1')
            return bool(value)
        if isinstance(value, bool):
            raise ValueError(value)
        return info.type(value)
    except (TypeError, ValueError):
        raise ParameterError(info.name, f'expected a {info.type.__name__}', value) from None


def _check_field(info: FieldInfo, value: Any) -> None:
    """Range rule of one field; NaN and ±inf are always rejected for numbers."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if info.type in (int, float):
            raise ParameterError(info.name, f'expected a number in {info.range_text()} '
                                 f'[{info.unit}]', value)
        return
    if not math.isfinite(value):
        raise ParameterError(info.name, 'must be finite', value)
    too_low = info.low is not None and (value <= info.low if info.low_open else value < info.low)
    too_high = info.high is not None and (value >= info.high if info.high_open
                                          else value > info.high)
    if too_low or too_high:
        raise ParameterError(info.name, f'must lie in {info.range_text()} [{info.unit}]', value)


def check_fields(obj: Any) -> None:
    """Validate the single-field ranges of any parameter dataclass built with ``param_field``."""
    for info in describe(type(obj)):
        _check_field(info, getattr(obj, info.name))
