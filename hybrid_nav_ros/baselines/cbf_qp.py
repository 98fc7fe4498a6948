"""CBF quadratic-program safety filter with an exact 2-D active-set solver (controller.md §6.3)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .common import CbfConstants, PointBaseline, nearest_points, scaled_constants
from ..control.automaton import saturate
from ..control.geometry import Obstacles, Vec
from ..control.params import ControllerParams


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
        rel = x - nearest_points(x, obstacles)           # capsules: h = dist(x, S_i)² − r²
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
