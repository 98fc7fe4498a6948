"""Bounded recovery from STUCK and BLOCKED, and the machine-readable navigation status.

On STUCK (progress watchdog) or BLOCKED (two obstacles detected even at c_min), the robot
backs off along the escape normal: away from the nearest obstacles (the normalised sum of the
unit vectors from each obstacle's nearest point, weighted by 1/distance, over the obstacles
within ``backoff_m`` of the nearest one), at ``backoff_speed_mps``, for ``backoff_m`` or
``backoff_timeout_s``, whichever comes first. It ends early rather than take a step that
brings an obstacle nearer and to within ``max(least clearance now, backoff_min_clearance_m)``:
the least clearance never decreases during a back-off. Then the supervisor advances the
carrot and asks for a new plan (when it follows one) and resets the hybrid state (c back to
c0). After ``max_recoveries`` recoveries for
one goal the next trigger gives the final status FAILED: the robot stops and says so.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .geometry import Obstacles, Vec, segment_distances
from .params import check_fields, param_field


class Status(str, enum.Enum):
    """Navigation status for a supervisor or behaviour tree (published on ``~/status``)."""

    IDLE = 'IDLE'                  # no goal
    NAVIGATING = 'NAVIGATING'      # moving toward the goal (or carrot)
    REACHED = 'REACHED'            # final goal reached (terminal until a new goal)
    BLOCKED = 'BLOCKED'            # two obstacles even at c_min: recovery follows
    STUCK = 'STUCK'                # no progress over the window: recovery follows
    INFEASIBLE = 'INFEASIBLE'      # the target is infeasible for an obstacle's wedge
    RECOVERING = 'RECOVERING'      # backing off
    FAILED = 'FAILED'              # recoveries exhausted: stopped (terminal until a new goal)


#: Statuses after which the robot stands still until a new goal or plan.
TERMINAL = (Status.REACHED, Status.FAILED)


@dataclass(frozen=True)
class RecoveryParams:
    """Settings of the recovery behaviour (live-tunable)."""

    max_recoveries: int = param_field(
        3, '1', 'recoveries per goal; the next STUCK/BLOCKED stops with status FAILED; 0 '
        'disables recovery (STUCK/BLOCKED are reported only)', low=0, high=100)
    backoff_m: float = param_field(
        0.3, 'm', 'distance backed off along the escape normal', low=0.0, high=5.0)
    backoff_speed_mps: float = param_field(
        0.15, 'm/s', 'speed of the back-off (capped at v_max)', low=0.0, low_open=True,
        high=5.0)
    backoff_timeout_s: float = param_field(
        4.0, 's', 'the back-off ends after this long even if short of backoff_m',
        low=0.0, low_open=True, high=60.0)
    backoff_min_clearance_m: float = param_field(
        0.02, 'm', 'the back-off ends rather than bring an obstacle closer than this',
        low=0.0, high=1.0)

    def __post_init__(self) -> None:
        check_fields(self)


def escape_normal(x: Sequence[float], obstacles: Obstacles, reach: float) -> Vec | None:
    """Unit direction away from the obstacles near x (None without obstacles or if balanced).

    Sum of the unit vectors from each obstacle's nearest point to x, weighted by
    1/max(d, 1 cm), over the obstacles within ``reach`` of the nearest one's distance d.
    """
    if not len(obstacles):
        return None
    p = np.asarray(x, dtype=float)
    a, b = obstacles.segment_starts, obstacles.segment_ends
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    f = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.where(length2 > 0, length2, 1.0), 0, 1)
    away = p - (a + f[:, None] * ab)
    norm = np.hypot(*away.T)
    dist = norm - obstacles.radii
    near = (dist <= dist.min() + reach) & (norm > 0.0)
    if not near.any():
        return None
    weights = 1.0 / np.maximum(dist[near], 0.01)
    total = (away[near] / norm[near, None] * weights[:, None]).sum(axis=0)
    n = float(np.hypot(*total))
    if n < 1e-9:
        return None
    return (float(total[0] / n), float(total[1] / n))


class Recovery:
    """The back-off in progress (or none) and the count of recoveries for this goal."""

    def __init__(self, params: RecoveryParams | None = None) -> None:
        self.params = params if params is not None else RecoveryParams()
        self.count = 0
        self.active = False
        self.reason = ''
        self._start: Vec = (0.0, 0.0)
        self._deadline = 0.0
        self._direction: Vec | None = None

    def set_params(self, params: RecoveryParams) -> None:
        """New validated settings, used from the next trigger on."""
        self.params = params

    def new_goal(self) -> None:
        """A new goal: the count starts again and any back-off ends."""
        self.count, self.active, self.reason = 0, False, ''

    @property
    def exhausted(self) -> bool:
        """True when the next trigger must give FAILED (or recovery is disabled)."""
        return self.count >= self.params.max_recoveries

    def start(self, t: float, x: Sequence[float], obstacles: Obstacles, reason: str) -> bool:
        """Begin a back-off (counted); False if the bound is reached (the caller fails)."""
        if self.exhausted:
            return False
        self.count += 1
        self.active, self.reason = True, reason
        self._start = (float(x[0]), float(x[1]))
        self._deadline = t + self.params.backoff_timeout_s
        self._direction = escape_normal(x, obstacles, self.params.backoff_m)
        return True

    def command(self, t: float, x: Sequence[float], obstacles: Obstacles, v_max: float,
                dt: float) -> Vec | None:
        """The back-off velocity for this tick, or None once the back-off is over."""
        prm = self.params
        done = (self._direction is None or t >= self._deadline
                or math.dist(x, self._start) >= prm.backoff_m)
        if not done:
            speed = min(prm.backoff_speed_mps, v_max)
            u = (speed * self._direction[0], speed * self._direction[1])
            if _step_is_safe(x, u, dt, obstacles, prm.backoff_min_clearance_m):
                return u
        self.active = False
        return None


def _step_is_safe(x: Sequence[float], u: Vec, dt: float, obstacles: Obstacles,
                  floor: float) -> bool:
    """True if every obstacle the step x → x + u·dt approaches stays beyond both the least
    clearance now and ``floor``."""
    if not len(obstacles):
        return True
    now = obstacles.distances(x)
    nxt = segment_distances((x[0] + u[0] * dt, x[1] + u[1] * dt), obstacles.segment_starts,
                            obstacles.segment_ends) - obstacles.radii
    return bool(np.all((nxt >= now) | (nxt >= max(floor, float(now.min())))))
