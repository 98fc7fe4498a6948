"""Baseline controllers of controller.md §6 behind the hybrid controller's tick interface.

Every baseline is a point-mass feedback ``u = f(x)`` (controller.md §6) with the same goal
tolerance and the same direction-keeping saturation ``|u| ≤ v_max`` as
:class:`~.automaton.HybridController`, so :func:`~.simulation.simulate`, the nodes and the
benchmark drive any of them through ``tick(x, obstacles, t) -> TickResult``:

=============  ===========================================================  =========
name           law                                                          section
=============  ===========================================================  =========
hybrid         the paper's hybrid automaton                                 §5
apf            Khatib's FIRAS potential field                               §6.1
vortex-fixed   potential field plus a fixed-sense vortex                    §6.2
vortex-cross   vortex circulating on the robot's side (discontinuous)       §6.2
cbf-qp         CBF quadratic-program safety filter, exact 2-D active set    §6.3
cbt-hybrid     Cheniouni–Berkane–Tayebi locally optimal avoidance           §6.4
=============  ===========================================================  =========

The bench constants below are stated for the paper profile (b_o = 0.3 m). For another
profile every constant is rescaled by the length ratio ``b_o/0.3`` according to its unit
(a field in m scales by λ, k_rep in m⁴/s by λ⁴), which keeps the geometry of each field
similar; see :func:`scaled_constants`.

Baselines that choose a side per obstacle (vortex-cross: σ_i; cbt-hybrid: j) count how
often that choice flips while the obstacle stays in range in ``side_switches``: the
benchmark reports it in the place of the hybrid's q switches (controller.md §6.2, §6.4).
"""

from __future__ import annotations

import abc
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .automaton import (HybridController, HybridState, Mode, TickResult, finite_point,
                        saturate)
from .errors import HybridNavError
from .geometry import Obstacles, Vec
from .params import ControllerParams, check_fields, describe, param_field

#: b_o of the paper profile, for which controller.md §6 states the bench constants.
PAPER_LENGTH = 0.3

#: Power of the length scale carried by each unit used in the constants below.
_LENGTH_POWER = {'m': 1, 'm^4/s': 4}

#: Distance floor [m] inside a disk boundary: the repulsion saturates instead of diverging.
_RHO_FLOOR = 1e-9


@dataclass(frozen=True)
class ApfConstants:
    """controller.md §6.1 bench values of the Khatib potential field."""

    k_att: float = param_field(1.0, '1/s', 'k_att: attraction gain', low=0.0, low_open=True)
    k_rep: float = param_field(0.002, 'm^4/s', 'k_rep: repulsion gain', low=0.0,
                               low_open=True)
    rho0: float = param_field(0.3, 'm', 'rho_0: influence distance beyond the disk surface',
                              low=0.0, low_open=True)


@dataclass(frozen=True)
class VortexConstants(ApfConstants):
    """controller.md §6.2 bench values: the APF of §6.1 plus the vortex gain k_v."""

    k_v: float = param_field(1.0, '1', 'k_v: vortex gain (tangential over radial)', low=0.0)


@dataclass(frozen=True)
class CbfConstants:
    """controller.md §6.3 bench values of the CBF-QP safety filter."""

    gamma: float = param_field(1.0, '1/s', 'gamma: class-K gain of hdot >= -gamma h',
                               low=0.0, low_open=True)
    delta: float = param_field(0.03, 'm', 'delta: margin kept outside each disk', low=0.0)


@dataclass(frozen=True)
class CbtConstants:
    """controller.md §6.4 constants of the Cheniouni–Berkane–Tayebi controller ([TBT4] code)."""

    k_n: float = param_field(1.5, '1/s', 'k_n: nominal gain of u_d = k_n (x_d - x)', low=0.0,
                             low_open=True)
    margin: float = param_field(0.05, 'm', 'safety margin added to each disk radius', low=0.0)
    influence: float = param_field(1.15, 'm', 'R_o: avoidance starts within this distance of '
                                   'the inflated disk', low=0.0, low_open=True)
    virtual_offset: float = param_field(0.6, 'm', 'e: distance of the virtual destinations '
                                        'from the target', low=0.0, low_open=True)
    blend: float = param_field(0.05, 'm', 'epsilon_s: blending band at the edge of R_o',
                               low=0.0, low_open=True)


def scaled_constants(constants: Any, params: ControllerParams) -> Any:
    """``constants`` rescaled from the paper profile to ``params`` by λ = b_o/0.3.

    Each field is multiplied by λ^p, p being the length power of its unit (0 if unitless
    or purely in 1/s); the result is range-checked like every parameter set.
    """
    scale = params.obstacle_radius / PAPER_LENGTH
    changes = {i.name: getattr(constants, i.name) * scale ** _LENGTH_POWER.get(i.unit, 0)
               for i in describe(type(constants))}
    out = dataclasses.replace(constants, **changes)
    check_fields(out)
    return out


class PointBaseline(abc.ABC):
    """Shared tick of the baselines: input checks, goal stop, saturation, TickResult.

    Subclasses implement :meth:`_command`, returning the unsaturated command and whether an
    obstacle influenced it (mode AVOIDING rather than GO_TO_GOAL).
    """

    def __init__(self, params: ControllerParams, target: Sequence[float]) -> None:
        self.params = params
        self.target: Vec = finite_point(target, 'target')
        self.side_switches = 0

    def reset(self) -> None:
        """Forget per-run memory (side choices and their flip count)."""
        self.side_switches = 0

    def set_target(self, target: Sequence[float]) -> None:
        """New target; per-run memory resets as for the hybrid controller."""
        self.target = finite_point(target, 'target')
        self.reset()

    def set_params(self, params: ControllerParams) -> None:
        """Apply new controller parameters (v_max, goal tolerance, k) from the next tick."""
        self.params = params

    def tick(self, x: Sequence[float], obstacles: Obstacles, t: float = 0.0) -> TickResult:
        """Command for measured x; raises HybridNavError on non-finite input (no motion)."""
        x = finite_point(x, 'position')
        if not obstacles.is_finite():
            raise HybridNavError('obstacles: centres and radii must be finite')
        state = HybridState(c=self.params.c0)
        if math.dist(x, self.target) <= self.params.goal_tolerance:
            return TickResult((0.0, 0.0), Mode.REACHED, state)
        u, influenced = self._command(np.array(x), obstacles)
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            return TickResult((0.0, 0.0), Mode.BLOCKED, state)
        mode = Mode.AVOIDING if influenced else Mode.GO_TO_GOAL
        return TickResult(saturate(u, self.params.v_max), mode, state)

    @abc.abstractmethod
    def _command(self, x: np.ndarray, obstacles: Obstacles) -> tuple[Vec, bool]:
        """Unsaturated command at x and whether an obstacle influenced it."""

    def _attraction(self, x: np.ndarray, gain: float) -> np.ndarray:
        return gain * (np.asarray(self.target) - x)


def _surface_geometry(x: np.ndarray, obstacles: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """ρ_i = |x − o_i| − r_i (floored) and the unit normals n_i = (x − o_i)/|x − o_i|."""
    rel = x - obstacles.centres
    dist = np.hypot(rel[:, 0], rel[:, 1])
    normals = rel / np.where(dist > 0.0, dist, 1.0)[:, None]
    return np.maximum(dist - obstacles.radii, _RHO_FLOOR), normals


def _firas_weights(rho: np.ndarray, k_rep: float, rho0: float) -> np.ndarray:
    """w_i = k_rep(1/ρ_i − 1/ρ0)/ρ_i² inside the influence range, else 0 (controller.md §6.1)."""
    return np.where(rho <= rho0, k_rep * (1.0 / rho - 1.0 / rho0) / rho ** 2, 0.0)


class ApfController(PointBaseline):
    """B1, Khatib's FIRAS potential field (controller.md §6.1)::

        u = −k_att(x − x_t) + Σ_{ρ_i ≤ ρ0} k_rep(1/ρ_i − 1/ρ0)(1/ρ_i²)·n_i

    Known failures: the saddle behind an obstacle on the obstacle–target line, and a true
    local minimum in front of a gap narrower than the repulsion range.
    """

    def __init__(self, params: ControllerParams, target: Sequence[float],
                 constants: ApfConstants | None = None) -> None:
        super().__init__(params, target)
        self.constants = scaled_constants(constants or ApfConstants(), params)

    def _command(self, x: np.ndarray, obstacles: Obstacles) -> tuple[Vec, bool]:
        c = self.constants
        u = self._attraction(x, c.k_att)
        if not len(obstacles):
            return (float(u[0]), float(u[1])), False
        rho, normals = _surface_geometry(x, obstacles)
        w = _firas_weights(rho, c.k_rep, c.rho0)
        u = u + w @ normals
        return (float(u[0]), float(u[1])), bool((rho <= c.rho0).any())


class VortexController(PointBaseline):
    """B2, potential field plus a vortex (controller.md §6.2)::

        u = −k_att(x − x_t) + Σ_{ρ_i ≤ ρ0} w_i·(n_i + k_v·σ_i·J n_i),   J = rot(+90°)

    ``cross=False``: σ_i = +1 for every obstacle (fixed sense; opposing circulations at a
    gap make a local minimum). ``cross=True``: σ_i = −sgn((x_t − o_i) × (x − o_i)),
    sgn(0) := +1, circulating on the robot's side: a discontinuous feedback on the
    obstacle–target line (controller.md §1 item 2), whose sign flips are counted.
    """

    def __init__(self, params: ControllerParams, target: Sequence[float], cross: bool,
                 constants: VortexConstants | None = None) -> None:
        super().__init__(params, target)
        self.cross = cross
        self.constants = scaled_constants(constants or VortexConstants(), params)
        self._last_sigma: dict[int, float] = {}

    def reset(self) -> None:
        super().reset()
        self._last_sigma = {}

    def _command(self, x: np.ndarray, obstacles: Obstacles) -> tuple[Vec, bool]:
        c = self.constants
        u = self._attraction(x, c.k_att)
        if not len(obstacles):
            self._last_sigma = {}
            return (float(u[0]), float(u[1])), False
        rho, normals = _surface_geometry(x, obstacles)
        active = rho <= c.rho0
        sigma = self._senses(x, obstacles, active)
        w = _firas_weights(rho, c.k_rep, c.rho0)
        tangents = np.column_stack((-normals[:, 1], normals[:, 0]))     # J n_i
        u = u + w @ normals + (w * c.k_v * sigma) @ tangents
        return (float(u[0]), float(u[1])), bool(active.any())

    def _senses(self, x: np.ndarray, obstacles: Obstacles, active: np.ndarray) -> np.ndarray:
        """σ_i per obstacle; flips of an in-range obstacle's σ count as side switches."""
        if not self.cross:
            return np.ones(len(obstacles))
        to_target = np.asarray(self.target) - obstacles.centres
        to_robot = x - obstacles.centres
        cross = to_target[:, 0] * to_robot[:, 1] - to_target[:, 1] * to_robot[:, 0]
        sigma = np.where(cross > 0.0, -1.0, 1.0)                        # −sgn, sgn(0) = +1
        current = {i: s for i, s, a in zip(obstacles.ids, sigma.tolist(), active) if a}
        self.side_switches += sum(1 for i, s in current.items()
                                  if self._last_sigma.get(i, s) != s)
        self._last_sigma = current
        return sigma


class CbfQpController(PointBaseline):
    """B3, CBF-QP safety filter on the saturated attraction (controller.md §6.3)::

        u = argmin |u − u_nom|²  s.t.  2(x − o_i)ᵀu ≥ −γ(|x − o_i|² − (r_i + δ)²)  ∀i
        u_nom = sat(−k(x − x_t))

    solved exactly by :func:`solve_qp_2d`. Known failures: a boundary equilibrium at
    o − (r + δ)e1 behind an obstacle, and deadlocks in clusters; safe by construction.
    An infeasible QP (no safe command) stops the robot with mode BLOCKED.
    """

    def __init__(self, params: ControllerParams, target: Sequence[float],
                 constants: CbfConstants | None = None) -> None:
        super().__init__(params, target)
        self.constants = scaled_constants(constants or CbfConstants(), params)

    def _command(self, x: np.ndarray, obstacles: Obstacles) -> tuple[Vec, bool]:
        prm, c = self.params, self.constants
        nominal = saturate(tuple(self._attraction(x, prm.k).tolist()), prm.v_max)
        if not len(obstacles):
            return nominal, False
        rel = x - obstacles.centres
        a = 2.0 * rel
        h = np.einsum('ij,ij->i', rel, rel) - (obstacles.radii + c.delta) ** 2
        u = solve_qp_2d(np.asarray(nominal), a, -c.gamma * h)
        if u is None:
            return (math.nan, math.nan), True
        moved = math.hypot(u[0] - nominal[0], u[1] - nominal[1]) > 0.0
        return (float(u[0]), float(u[1])), moved


def solve_qp_2d(nominal: np.ndarray, a: np.ndarray, b: np.ndarray,
                tol: float = 1e-12) -> np.ndarray | None:
    """Exact minimiser of |u − nominal|² subject to a_i·u ≥ b_i in R² (None if infeasible).

    Active-set enumeration (controller.md §6.3): in 2-D the optimum of this strictly convex QP has
    at most two active constraints, so it is one of the candidates {nominal} ∪ {projection
    on each line a_i·u = b_i} ∪ {intersection of each pair of lines}. The feasible candidate
    of least cost is therefore optimal. O(m²) candidates, each checked in O(m).
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1)
    nominal = np.asarray(nominal, dtype=float)
    slack = tol * (1.0 + np.abs(b) + np.hypot(a[:, 0], a[:, 1]))
    if (a @ nominal >= b - slack).all():
        return nominal
    norms2 = np.einsum('ij,ij->i', a, a)
    usable = norms2 > 0.0
    shift = np.where(usable, (b - a @ nominal) / np.where(usable, norms2, 1.0), 0.0)
    singles = nominal + shift[:, None] * a
    pairs = _pair_intersections(a, b)
    candidates = np.vstack([singles[usable], pairs]) if len(pairs) else singles[usable]
    if not len(candidates):
        return None
    feasible = (candidates @ a.T >= b - slack).all(axis=1)
    if not feasible.any():
        return None
    cost = np.sum((candidates[feasible] - nominal) ** 2, axis=1)
    return candidates[feasible][int(np.argmin(cost))]


def _pair_intersections(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection points of every non-parallel pair of lines a_i·u = b_i (Cramer's rule)."""
    i, j = np.triu_indices(len(b), k=1)
    det = a[i, 0] * a[j, 1] - a[i, 1] * a[j, 0]
    scale = np.hypot(a[i, 0], a[i, 1]) * np.hypot(a[j, 0], a[j, 1])
    ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)
    i, j, det = i[ok], j[ok], det[ok]
    ux = (b[i] * a[j, 1] - b[j] * a[i, 1]) / det
    uy = (a[i, 0] * b[j] - a[j, 0] * b[i]) / det
    return np.column_stack((ux, uy))


class CbtHybridController(PointBaseline):
    """B4, locally optimal avoidance in the style of Cheniouni–Berkane–Tayebi (controller.md §6.4).

    Far from obstacles ``u_d = k_n(x_d − x)``. The active obstacle is the nearest one whose
    shadow cone seen from the target contains x and which lies ahead; within R_o of its
    inflated disk the robot heads along the tangent of the cone enclosing the obstacle,
    toward one of two virtual destinations beside the target, blended with u_d over ε_s.
    The side j is a memoryless sign test on the obstacle–target line ([TBT4] code, no
    hysteresis); its flips are counted in ``side_switches``.
    """

    def __init__(self, params: ControllerParams, target: Sequence[float],
                 constants: CbtConstants | None = None) -> None:
        super().__init__(params, target)
        self.constants = scaled_constants(constants or CbtConstants(), params)
        self._last_side: tuple[int, int] | None = None

    def reset(self) -> None:
        super().reset()
        self._last_side = None

    def _command(self, x: np.ndarray, obstacles: Obstacles) -> tuple[Vec, bool]:
        c = self.constants
        xd = np.asarray(self.target)
        u_d = c.k_n * (xd - x)
        active = self._active_obstacle(x, obstacles)
        if active is None:
            self._last_side = None
            return (float(u_d[0]), float(u_d[1])), False
        obstacle_id, o, r = active
        gap = math.dist(x, o) - r
        if gap > c.influence:
            self._last_side = None
            return (float(u_d[0]), float(u_d[1])), False
        u = self._tangent_command(x, o, r, obstacle_id)
        s = min(1.0, (c.influence - gap) / c.blend)
        blended = s * u + (1.0 - s) * u_d
        return (float(blended[0]), float(blended[1])), True

    def _active_obstacle(self, x: np.ndarray, obstacles: Obstacles
                         ) -> tuple[int, np.ndarray, float] | None:
        """(id, centre, inflated radius) of the nearest obstacle ahead whose shadow cone
        (apex x_d, half-angle φ_d = asin((r + r_r)/|o − x_d|)) contains x."""
        xd = np.asarray(self.target)
        best = None
        for k, (o, r0) in enumerate(zip(obstacles.centres, obstacles.radii)):
            r = float(r0) + self.constants.margin
            od, xr = o - xd, x - xd
            nod, nxr = math.hypot(*od), math.hypot(*xr)
            if nod == 0.0 or nxr == 0.0 or float((xd - x) @ (o - x)) < 0.0:
                continue
            cos_angle = float(od @ xr) / (nod * nxr)
            if cos_angle < math.cos(math.asin(min(1.0, r / nod))):
                continue
            dist = math.dist(x, o)
            if best is None or dist < best[0]:
                best = (dist, obstacles.ids[k], o, r)
        return None if best is None else best[1:]

    def _tangent_command(self, x: np.ndarray, o: np.ndarray, r: float,
                         obstacle_id: int) -> np.ndarray:
        """u = k_n(|x − x_dj| + (β_j/θ)|x_d − x_dj|)(V_j + (−cosβ_j + cosθ sinβ_j/sinθ)V_c)."""
        c = self.constants
        xd = np.asarray(self.target)
        v1 = (o - xd) / math.hypot(*(o - xd))
        phi = math.asin(min(1.0, r / math.hypot(*(o - xd))))
        j = 1 if float((o - x) @ np.array([(xd - o)[1], -(xd - o)[0]])) <= 0.0 else 2
        self._count_side(obstacle_id, j)
        x_dj = xd + c.virtual_offset * _rotate(v1, phi if j == 1 else -phi)
        dist_o = math.hypot(*(o - x))
        theta = math.asin(min(1.0, r / dist_o))
        v_j = (x_dj - x) / math.hypot(*(x_dj - x))
        v_c = (o - x) / dist_o
        beta = math.acos(max(-1.0, min(1.0, float(v_j @ v_c))))
        gain = c.k_n * (math.hypot(*(x - x_dj)) + beta / theta * math.hypot(*(xd - x_dj)))
        return gain * (v_j + (-math.cos(beta) + math.cos(theta) * math.sin(beta)
                              / math.sin(theta)) * v_c)

    def _count_side(self, obstacle_id: int, side: int) -> None:
        """Count a flip of j while the same obstacle stays active."""
        if self._last_side is not None and self._last_side[0] == obstacle_id \
                and self._last_side[1] != side:
            self.side_switches += 1
        self._last_side = (obstacle_id, side)


def _rotate(v: np.ndarray, angle: float) -> np.ndarray:
    ca, sa = math.cos(angle), math.sin(angle)
    return np.array([ca * v[0] - sa * v[1], sa * v[0] + ca * v[1]])


ControllerFactory = Callable[[ControllerParams, Sequence[float]], Any]

#: Name → factory(params, target) for ``hybrid-nav run --controller NAME`` and the bench.
CONTROLLERS: dict[str, ControllerFactory] = {
    'hybrid': HybridController,
    'apf': ApfController,
    'vortex-fixed': lambda params, target: VortexController(params, target, cross=False),
    'vortex-cross': lambda params, target: VortexController(params, target, cross=True),
    'cbf-qp': CbfQpController,
    'cbt-hybrid': CbtHybridController,
}


def make_controller(name: str, params: ControllerParams, target: Sequence[float]) -> Any:
    """The controller registered as ``name``; HybridNavError lists the names if unknown."""
    if name not in CONTROLLERS:
        raise HybridNavError(f'unknown controller {name!r}, choose one of '
                             f'{", ".join(CONTROLLERS)}')
    return CONTROLLERS[name](params, target)
