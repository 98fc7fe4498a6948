"""Bounded recovery from STUCK and BLOCKED, and the machine-readable navigation status.

On STUCK (progress watchdog) or BLOCKED (two obstacles detected even at c_min), the robot
backs off along the escape direction (:func:`escape_normal`): the direction that opens every
obstacle within ``backoff_m`` of the nearest one fastest in the worst case, which in a gap
between two obstacles runs along the gap, on toward the target. It moves at
``backoff_speed_mps`` for ``backoff_m`` or ``backoff_timeout_s``, whichever comes first, the
direction taken again from every tick's obstacles. It holds still for a tick rather than take
a step that brings an obstacle nearer and to within ``max(least clearance now,
backoff_min_clearance_m)``: the least clearance never decreases during a back-off. Then the
supervisor advances the carrot and asks for a new plan (when it follows one) and resets the
hybrid state (c back to c0). After ``max_recoveries`` recoveries for one goal the next
trigger gives the final status FAILED: the robot stops and says so.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .geometry import Obstacles, Vec, segment_distances
from .params import check_fields, param_field

#: Gaps between the escape directions n_i within this [rad] of the widest count as equally
#: wide (:func:`escape_directions`): x is in a gap, and the way out along it is chosen by the
#: target, not by the lidar's fit of the gap's sides. 45°: a jamb's end refitted for one scan
#: as a circle centred beyond the wall line (0.9 m door) skews the two gaps by up to 39°.
GAP_TOLERANCE = math.radians(45.0)
#: The back-off's first step waits this long [s] for its preferred way out (toward the target)
#: to become safe before it takes another: a jamb refitted for a scan or two as a circle over
#: the controlled point makes the step through the door unsafe for that scan only, while a
#: gap too narrow to pass stays so.
FALLBACK_WAIT_S = 1.0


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
        0.02, 'm', 'the back-off holds still rather than bring an obstacle closer than this',
        low=0.0, high=1.0)

    def __post_init__(self) -> None:
        check_fields(self)


def escape_directions(x: Sequence[float], obstacles: Obstacles, reach: float,
                      target: Sequence[float] | None = None) -> list[Vec]:
    """Unit directions in which x leaves the obstacles near it fastest in the worst case, the
    preferred first (none without obstacles).

    The near obstacles are those within ``reach`` of the nearest one's distance; n_i is the
    unit vector from obstacle i's nearest point to x, so a step along u changes dist(x, Ō_i)
    at the rate u·n_i. The direction maximises min_i u·n_i: the centre of the smallest arc of
    the unit circle that holds every n_i (opposite the middle of the widest gap between
    them); for one obstacle it is n_1.

    In a gap (a door's jambs, a corridor's walls) the n_i are nearly opposite, the arc nearly
    a half circle and its centre runs along the gap; which way then turns on a few degrees
    of the lidar's fit of the jambs. Every arc whose gap between the n_i is within
    :data:`GAP_TOLERANCE` of the widest is a way out, and the one toward ``target`` comes
    first: on through the door the plan leads through (backing out of it only led the
    automaton into the same door again); the other way out is the fallback when that step
    would close on an obstacle (a gap too narrow to pass). A weighted sum of the n_i, used
    before, pointed across such a gap into the other jamb.
    """
    if not len(obstacles):
        return []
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
        return []
    centres = _arc_centres(np.sort(np.arctan2(away[near, 1], away[near, 0])))
    if target is not None:
        to_target = np.asarray(target, dtype=float) - p
        centres.sort(key=lambda u: -(u[0] * to_target[0] + u[1] * to_target[1]))
    return centres


def escape_normal(x: Sequence[float], obstacles: Obstacles, reach: float,
                  target: Sequence[float] | None = None) -> Vec | None:
    """The first of :func:`escape_directions` (None without obstacles)."""
    directions = escape_directions(x, obstacles, reach, target)
    return directions[0] if directions else None


def _arc_centres(angles: np.ndarray) -> list[Vec]:
    """Unit vectors at the centres of the smallest arcs holding every sorted angle [rad]: one
    per gap between consecutive angles (circularly) within :data:`GAP_TOLERANCE` of the
    widest, the widest first. One angle: its gap is the whole circle, the centre that
    angle."""
    gaps = np.diff(np.append(angles, angles[0] + 2.0 * math.pi))
    order = np.argsort(-gaps, kind='stable')
    widest = order[gaps[order] >= gaps.max() - GAP_TOLERANCE]
    # The arc holding every angle runs from the gap's end round to its start: its centre is
    # opposite the gap's middle.
    middles = angles[widest] + 0.5 * gaps[widest] + math.pi
    return [(math.cos(m), math.sin(m)) for m in middles]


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
        self._target: Vec | None = None
        self._first_step = False
        self._started = 0.0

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

    def start(self, t: float, x: Sequence[float], obstacles: Obstacles, reason: str,
              target: Sequence[float] | None = None) -> bool:
        """Begin a back-off (counted); False if the bound is reached (the caller fails).

        ``target`` (the automaton's) chooses the way out of a gap (:func:`escape_normal`)."""
        if self.exhausted:
            return False
        self.count += 1
        self.active, self.reason = True, reason
        self._start = (float(x[0]), float(x[1]))
        self._deadline = t + self.params.backoff_timeout_s
        self._started = t
        self._target = None if target is None else (float(target[0]), float(target[1]))
        self._direction = escape_normal(x, obstacles, self.params.backoff_m, self._target)
        self._first_step = True
        return True

    def command(self, t: float, x: Sequence[float], obstacles: Obstacles, v_max: float,
                dt: float) -> Vec | None:
        """The back-off velocity for this tick, or None once the back-off is over.

        The escape direction is taken again on every tick from that tick's obstacles: the
        lidar refits a door's jambs on every scan, and a direction frozen at the start soon
        approached a refitted jamb. The tick takes the first of :func:`escape_directions`
        whose step is safe (:func:`_step_is_safe`; for :data:`FALLBACK_WAIT_S` from the start
        only the first of them) and, after the first step, lies within 90°
        of the first step's direction (a back-off never turns round: through a door it does
        not drift back out of it); with none it holds still (zero velocity) instead of ending the
        back-off: one refit of a jamb (a circle twice its size, for a scan) ended the back-off
        after a step, and the three recoveries passed in 0.5 s without moving. The back-off
        ends after ``backoff_m`` or ``backoff_timeout_s``."""
        prm = self.params
        if self._direction is None or t >= self._deadline or \
                math.dist(x, self._start) >= prm.backoff_m:
            self.active = False
            return None
        directions = escape_directions(x, obstacles, prm.backoff_m, self._target)
        if not directions:
            self.active = False
            return None
        speed = min(prm.backoff_speed_mps, v_max)
        sense, first = self._direction, self._first_step
        if first and t < self._started + FALLBACK_WAIT_S:
            directions = directions[:1]          # the preferred way only, for a while
        for d in directions:
            u = (speed * d[0], speed * d[1])
            if (first or d[0] * sense[0] + d[1] * sense[1] >= 0.0) and \
                    _step_is_safe(x, u, dt, obstacles, prm.backoff_min_clearance_m):
                if first:
                    self._direction, self._first_step = d, False
                return u
        return (0.0, 0.0)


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
