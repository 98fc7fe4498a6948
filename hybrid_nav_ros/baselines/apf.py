"""Khatib's FIRAS artificial potential field (controller.md §6.1)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .common import ApfConstants, PointBaseline, firas_weights, scaled_constants, surface_geometry
from ..control.geometry import Obstacles, Vec
from ..control.params import ControllerParams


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
        rho, normals = surface_geometry(x, obstacles)
        w = firas_weights(rho, c.k_rep, c.rho0)
        u = u + w @ normals
        return (float(u[0]), float(u[1])), bool((rho <= c.rho0).any())
