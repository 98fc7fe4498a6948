"""What every baseline shares: the controller.md §6 bench constants, their rescaling to a profile's
length scale, the tick interface (:class:`PointBaseline`) and the surface geometry.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..control.automaton import HybridState, Mode, TickResult, finite_point, saturate
from ..control.geometry import Obstacles, Vec, nearest_on_segments
from ..control.params import ControllerParams, check_fields, describe, param_field
from ..errors import HybridNavError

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

    @property
    def state(self) -> HybridState:
        """The hybrid state a baseline reports: it has none of its own (q = 1, c = c0)."""
        return HybridState(c=self.params.c0)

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
        state = self.state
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


def nearest_points(x: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """The point of each obstacle's segment S_i nearest to x (its centre for a disk).

    A capsule S_i ⊕ ρ_i·B̄ is, seen from x, the disk of radius ρ_i about this point: its
    distance and outward normal there are exact, which is all APF, the vortex field and the
    CBF use (REAL_WORLD R2).
    """
    if not obstacles.has_segments():
        return obstacles.centres
    return nearest_on_segments(x, obstacles.segment_starts, obstacles.segment_ends)


def surface_geometry(x: np.ndarray, obstacles: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """ρ_i = dist(x, S_i) − r_i (floored) and the unit normals n_i = (x − s_i)/|x − s_i|,
    s_i the nearest point of S_i (the centre o_i for a disk)."""
    rel = x - nearest_points(x, obstacles)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    normals = rel / np.where(dist > 0.0, dist, 1.0)[:, None]
    return np.maximum(dist - obstacles.radii, _RHO_FLOOR), normals


def firas_weights(rho: np.ndarray, k_rep: float, rho0: float) -> np.ndarray:
    """w_i = k_rep(1/ρ_i − 1/ρ0)/ρ_i² inside the influence range, 0 outside (controller.md
    §6.1)."""
    return np.where(rho <= rho0, k_rep * (1.0 / rho - 1.0 / rho0) / rho ** 2, 0.0)
