"""Cheniouni–Berkane–Tayebi locally optimal hybrid avoidance (controller.md §6.4)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .common import CbtConstants, PointBaseline, nearest_points, scaled_constants
from ..control.geometry import Obstacles, Vec
from ..control.params import ControllerParams


class CbtHybridController(PointBaseline):
    """B4, locally optimal avoidance in the style of Cheniouni–Berkane–Tayebi (controller.md §6.4).

    Far from obstacles ``u_d = k_n(x_d − x)``. The active obstacle is the nearest one whose
    shadow cone seen from the target contains x and which lies ahead; within R_o of its
    inflated disk the robot heads along the tangent of the cone enclosing the obstacle,
    toward one of two virtual destinations beside the target, blended with u_d over ε_s.
    The side j is a memoryless sign test on the obstacle–target line ([TBT4] code, no
    hysteresis); its flips are counted in ``side_switches``.

    Capsules: the construction is for balls (the tangent cone of a disk), so a capsule is seen
    each tick as the disk of radius ρ_i about the point of its segment nearest to x. That disk
    lies inside the capsule, so its shadow cone is too narrow: an approximation without the
    ball case's guarantees, kept so the baseline can run in the wall scenes.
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
        for k, (o, r0) in enumerate(zip(nearest_points(x, obstacles), obstacles.radii)):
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
