"""Potential field plus a vortex, fixed sense or on the robot's side (controller.md §6.2)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .common import (PointBaseline, VortexConstants, firas_weights, scaled_constants,
                     nearest_points, surface_geometry)
from ..control.geometry import Obstacles, Vec
from ..control.params import ControllerParams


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
        rho, normals = surface_geometry(x, obstacles)
        active = rho <= c.rho0
        sigma = self._senses(x, obstacles, active)
        w = firas_weights(rho, c.k_rep, c.rho0)
        tangents = np.column_stack((-normals[:, 1], normals[:, 0]))     # J n_i
        u = u + w @ normals + (w * c.k_v * sigma) @ tangents
        return (float(u[0]), float(u[1])), bool(active.any())

    def _senses(self, x: np.ndarray, obstacles: Obstacles, active: np.ndarray) -> np.ndarray:
        """σ_i per obstacle; flips of an in-range obstacle's σ count as side switches."""
        if not self.cross:
            return np.ones(len(obstacles))
        nearest = nearest_points(x, obstacles)
        to_target = np.asarray(self.target) - nearest
        to_robot = x - nearest
        cross = to_target[:, 0] * to_robot[:, 1] - to_target[:, 1] * to_robot[:, 0]
        sigma = np.where(cross > 0.0, -1.0, 1.0)                        # −sgn, sgn(0) = +1
        current = {i: s for i, s, a in zip(obstacles.ids, sigma.tolist(), active) if a}
        self.side_switches += sum(1 for i, s in current.items()
                                  if self._last_sigma.get(i, s) != s)
        self._last_sigma = current
        return sigma
