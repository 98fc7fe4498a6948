"""Following a global plan: a carrot on the path that the hybrid controller takes as its target.

A plan is a polyline in the odom frame (a nav_msgs/Path from the ``planner`` node or Nav2's
planner). :class:`CarrotTracker` projects the robot onto it (monotonically: the projection's
arc length never decreases, so a robot pushed back by an obstacle does not re-aim behind
itself) and offers a point at most ``lookahead_m`` further along as the target x_t: the
farthest one in sight that is feasible (below), so the carrot is far and moves seldom.

Target feasibility (the wedge construction generalised to capsules): for a capsule
``Ō = S ⊕ ρ·B̄`` with ``r_s = ρ + δ``, the target lies outside both forbidden sets H_1, H_2
iff the angular interval that ``S ⊕ r_s·B̄`` subtends at x_t is narrower than 90°; for a disk
iff ``|x_t − o| > √2·r_s``. The carrot must moreover keep a clearance ``D_min`` to
H_1 ∪ H_2; for a disk that is ``|x_t − o| ≥ √2·(r_s + D_min)``, i.e. the same angular test
with r_s + D_min. :func:`subtended_angle` implements the test for every capsule (the disk
formula is its special case); we use it with r_s + D_min for capsules too (exact for disks; for
a segment it is the feasibility test of the capsule grown by D_min).

Which obstacles count: only those the automaton detects from the robot's position x with the
candidate as target, dist(x, Ō_i) ≤ c0_i + ε (:func:`relevant`; c0_i = c0 + L_i·max(0, cos 2φ_i)
in the candidate's frame, docs/controller.md §9.2). A wall the robot does not detect is never
stored as ℓ, so its wedge does not constrain the target; and testing every wall in sight
leaves no feasible point in a room (a 4 m wall subtends more than 90° from anywhere within
about 2 m of it), which made the old choice fall back to near, infeasible carrots.

Which candidate: those from ``reach_radius_m`` to ``lookahead_m`` beyond the projection, in
``search_step_m``; the stretch in sight is the candidates from the nearest on up to the first
whose segment from x enters an obstacle; the carrot is the farthest feasible candidate of
that stretch, else the nearest feasible one beyond it (past a door, :meth:`_search`), else
the candidate in sight (then any) of largest margin.

Hysteresis: the carrot is piecewise constant. It moves only when the robot has come within
``reach_radius_m`` of it, has passed it along the path, an obstacle seen since hides a
carrot chosen in sight (its segment from x enters some Ō_i by more than δ), or it became
infeasible for the obstacles now relevant (margin below −3°, :data:`KEEP_MARGIN`) and a
feasible candidate exists; each move resets the hybrid state as
a new target does, so :attr:`CarrotTracker.changes` counts them. The final goal is the path's
last point; once it is the carrot it stays (the automaton's goal handling applies as for
goal_pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ParameterError
from .geometry import (Obstacles, Vec, capsule_extra_margin_toward, segment_clear,
                       segment_distances)
from .params import check_fields, param_field

HALF_PI = 0.5 * math.pi
#: A kept carrot counts as infeasible only below this margin [rad] (3°): hysteresis, so the
#: lidar's noise on a wall's fit does not move the carrot back and forth at 90°.
KEEP_MARGIN = math.radians(3.0)
#: A new carrot is chosen against the obstacles within this many times the detection radius
#: c0 + ε of the robot, a kept one against those within c0 + ε: hysteresis in x. With one
#: radius for both, an obstacle that entered and left it as the robot moved by a centimetre
#: made the kept carrot infeasible (90° → 93–102° at a U's corner disk) and the next one
#: too, from inside a U the carrot flipped between the mouth and a point behind the arm
#: (600–700 changes in 120 s, never out).
CHOICE_REACH_FACTOR = 1.5


@dataclass(frozen=True)
class CarrotParams:
    """Settings of the carrot on a global plan (all live-tunable)."""

    lookahead_m: float = param_field(
        4.0, 'm', 'farthest arc length beyond the robot\'s projection on the plan at which '
        'the carrot is taken (the farthest feasible point in sight up to it)',
        low=0.05, high=20.0)
    reach_radius_m: float = param_field(
        0.35, 'm', 'the carrot moves on when the robot is this close to it (< lookahead_m)',
        low=0.0, low_open=True, high=10.0)
    min_target_clearance_m: float = param_field(
        0.05, 'm', 'D_min: clearance the carrot keeps from every obstacle\'s forbidden sets '
        'H_1 and H_2', low=0.0, high=1.0)
    search_step_m: float = param_field(
        0.05, 'm', 'arc-length step of the search for a feasible carrot', low=0.005, high=1.0)
    projection_window_m: float = param_field(
        3.0, 'm', 'the projection searches this far ahead of its last arc length (monotone)',
        low=0.1, high=100.0)
    plan_wait_s: float = param_field(
        0.0, 's', 'after a goal_pose the robot holds still up to this long (ROS time) for a '
        'plan to it, then goes for the goal alone; set it when a planner answers goals '
        '(bringup --planner does); 0 = go at once', low=0.0, high=600.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.reach_radius_m < self.lookahead_m:
            raise ParameterError('reach_radius_m', f'must be < lookahead_m = '
                                 f'{self.lookahead_m:g}', self.reach_radius_m)


def subtended_angle(p: Sequence[float], a: np.ndarray, b: np.ndarray,
                    radius: np.ndarray) -> np.ndarray:
    """Width [rad] of the angular interval that each ``[a_i, b_i] ⊕ radius_i·B̄`` subtends at p.

    The set is the convex hull of the disks at a_i and b_i, so its interval is the hull of the
    two disks' intervals ``θ ± asin(r/|·|)``; π when p lies inside the set.
    """
    p = np.asarray(p, dtype=float)
    da, db = a - p, b - p
    na, nb = np.hypot(*da.T), np.hypot(*db.T)
    inside = segment_distances(p, a, b) <= radius
    half_a = np.arcsin(np.clip(radius / np.maximum(na, 1e-300), 0.0, 1.0))
    half_b = np.arcsin(np.clip(radius / np.maximum(nb, 1e-300), 0.0, 1.0))
    theta_a = np.arctan2(da[:, 1], da[:, 0])
    delta = (np.arctan2(db[:, 1], db[:, 0]) - theta_a + math.pi) % (2.0 * math.pi) - math.pi
    lo = np.minimum(-half_a, delta - half_b)
    hi = np.maximum(half_a, delta + half_b)
    return np.where(inside, math.pi, hi - lo)


def feasible(target: Sequence[float], obstacles: Obstacles, delta: float,
             d_min: float, x: Sequence[float] | None = None,
             detection: float = math.inf) -> tuple[bool, float]:
    """Is ``target`` feasible for every relevant obstacle (with clearance d_min)? And the worst
    margin.

    Margin = 90° − the widest subtended angle of ``S_i ⊕ (ρ_i + δ + d_min)·B̄`` [rad];
    feasible iff it is > 0 (+π/2 without relevant obstacles). With robot position ``x`` only
    the obstacles the automaton detects from x with this target count (:func:`relevant`,
    ``detection`` = c0 + ε); without x, all.
    """
    if x is not None and len(obstacles):
        obstacles = _subset(obstacles, relevant(x, target, obstacles, delta, detection))
    if not len(obstacles):
        return True, HALF_PI
    widths = subtended_angle(target, obstacles.segment_starts, obstacles.segment_ends,
                             obstacles.radii + delta + d_min)
    margin = HALF_PI - float(widths.max())
    return margin > 0.0, margin


def relevant(x: Sequence[float], target: Sequence[float], obstacles: Obstacles, delta: float,
             detection: float) -> np.ndarray:
    """Mask of the obstacles detected from x when ``target`` is x_t: dist(x, Ō_i) ≤ c0_i + ε.

    ``detection`` is c0 + ε; c0_i − c0 = L_i·max(0, cos 2φ_i) (docs/controller.md §9.2) in
    the frame of capsule i toward this target. Only these obstacles' wedges constrain the
    target now: a room's far wall is never stored as ℓ from here, yet a carrot near the robot
    lies in its forbidden set (a 4 m wall subtends more than 90° from anywhere within about
    2 m of it), so testing it would leave no feasible carrot in a room (docs/rooms.md).
    """
    dist = obstacles.distances(x)
    mask = dist <= detection
    far = ~mask & np.any(obstacles.half_axes != 0.0, axis=1) & np.isfinite(detection)
    for k in np.flatnonzero(far):
        extra = capsule_extra_margin_toward(obstacles.centres[k], obstacles.half_axes[k],
                                            float(obstacles.radii[k]) + delta, target)
        mask[k] = dist[k] <= detection + extra
    return mask


def _subset(obstacles: Obstacles, mask: np.ndarray) -> Obstacles:
    return Obstacles.trusted(obstacles.centres[mask], obstacles.radii[mask],
                             tuple(i for i, m in zip(obstacles.ids, mask) if m),
                             obstacles.half_axes[mask])


def in_sight(x: Sequence[float], target: Sequence[float], obstacles: Obstacles,
             margin: float = 0.0) -> bool:
    """True if the segment from x to the target keeps ``margin`` from every obstacle Ō_i
    (compiled: the carrot search tests some 70 candidates a tick)."""
    return segment_clear(float(x[0]), float(x[1]), float(target[0]), float(target[1]),
                         obstacles.centres, obstacles.half_axes, obstacles.radii, margin)


class CarrotTracker:
    """The carrot on the current plan (see the module docstring)."""

    def __init__(self, params: CarrotParams | None = None) -> None:
        self.params = params if params is not None else CarrotParams()
        self.points: np.ndarray | None = None
        self._s: np.ndarray = np.zeros(0)          # arc length at each plan point
        self.s_projection = 0.0
        self.s_carrot = 0.0
        self.carrot: Vec | None = None
        self.changes = 0                           # carrot moves, the first one included
        self.feasible = True
        self.changed = False                       # did the last update move the carrot?
        self._detection = math.inf                 # c0 + ε of the automaton (relevant())
        self._in_sight = False                     # was the carrot in sight when chosen?
        self._hide_depth = 0.0                     # δ: how deep an obstacle must hide it

    # -- the plan ------------------------------------------------------------------------
    def set_params(self, params: CarrotParams) -> None:
        """New validated settings, used from the next update on."""
        self.params = params

    def set_plan(self, points: Sequence[Sequence[float]] | np.ndarray) -> str | None:
        """A new plan (odom frame); returns a reason if rejected (the old plan is kept).

        An empty plan clears the plan (no carrot). Non-finite points are rejected.
        Consecutive duplicate points are dropped. The plan being followed, sent again (a
        planner that republishes), changes nothing: carrot and projection are kept.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2) if len(points) else \
            np.zeros((0, 2))
        if not np.isfinite(pts).all():
            return 'plan rejected: every point must be finite'
        if not len(pts):
            self.clear()
            return None
        keep = np.concatenate(([True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9))
        pts = pts[keep]
        if self.points is not None and np.array_equal(pts, self.points):
            return None
        self.points = pts
        self._s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
        self.s_projection = self.s_carrot = 0.0
        self.carrot = None
        return None

    def clear(self) -> None:
        """No plan any more."""
        self.points, self._s, self.carrot = None, np.zeros(0), None
        self.s_projection = self.s_carrot = 0.0

    @property
    def active(self) -> bool:
        """True while a plan is followed."""
        return self.points is not None

    @property
    def goal(self) -> Vec | None:
        """The final goal: the plan's last point."""
        return None if self.points is None else _vec(self.points[-1])

    @property
    def length(self) -> float:
        """Arc length of the plan [m]."""
        return float(self._s[-1]) if len(self._s) else 0.0

    @property
    def at_goal(self) -> bool:
        """True when the carrot is the final goal."""
        return self.carrot is not None and self.s_carrot >= self.length

    # -- per tick ------------------------------------------------------------------------
    def update(self, x: Sequence[float], obstacles: Obstacles, delta: float,
               detection: float = math.inf) -> Vec | None:
        """The carrot for robot position x (None without a plan); sets :attr:`changed`.

        ``detection`` = c0 + ε of the automaton: feasibility counts only the obstacles it
        detects from x with the carrot as target (:func:`relevant`); inf counts all.
        ``obstacles``: every obstacle perceived, not the
        automaton's view, which keeps one member of a group of overlapping obstacles (a row
        of disks 2 cm apart whose fits touch): a sight line through the others passed, and
        the carrot's feasibility changed whenever the nearest member did.
        """
        self.changed = False
        if self.points is None:
            return None
        self._detection, self._hide_depth = detection, delta
        self.s_projection = self._project(x, obstacles)
        if self.carrot is None or self._reached_or_passed(x) or self._sight_lost(x, obstacles):
            return self._choose(x, obstacles, delta)
        if self.at_goal or self._feasible(self.carrot, x, obstacles, delta,
                                          self._detection)[1] > -KEEP_MARGIN:
            self.feasible = True
            return self.carrot
        s, ok, seen = self._search(x, obstacles, delta)
        self.feasible = ok
        if ok:                        # a feasible alternative exists (else keep: no chatter)
            self._in_sight = seen
            self._move_to(s)
        return self.carrot

    def advance(self, x: Sequence[float], obstacles: Obstacles, delta: float) -> Vec | None:
        """Move the carrot one look-ahead beyond the current one (a recovery's request)."""
        if self.points is None:
            return None
        self.s_projection = max(self.s_projection, self.s_carrot)
        return self._choose(x, obstacles, delta)

    def _reached_or_passed(self, x: Sequence[float]) -> bool:
        if self.at_goal:
            return False
        return (math.dist(x, self.carrot) <= self.params.reach_radius_m
                or self.s_projection >= self.s_carrot)

    def _sight_lost(self, x: Sequence[float], obstacles: Obstacles) -> bool:
        """The carrot was chosen in sight and an obstacle seen since hides it: choose again
        (a far carrot picked before the lidar saw a U's arm would lead into the U)."""
        if not self._in_sight or self.at_goal:
            return False
        self._in_sight = in_sight(x, self.carrot, obstacles, -self._hide_depth)
        return not self._in_sight

    def _feasible(self, point: Vec, x: Sequence[float], obstacles: Obstacles,
                  delta: float, reach: float) -> tuple[bool, float]:
        """:func:`feasible` for the obstacles within ``reach`` of x (a kept carrot: c0 + ε;
        a new one: CHOICE_REACH_FACTOR times that)."""
        return feasible(point, obstacles, delta, self.params.min_target_clearance_m, x, reach)

    def _choose(self, x: Sequence[float], obstacles: Obstacles, delta: float) -> Vec:
        """Move the carrot to the best candidate (:meth:`_search`); counts a change."""
        s, self.feasible, self._in_sight = self._search(x, obstacles, delta)
        return self._move_to(s)

    def _search(self, x: Sequence[float], obstacles: Obstacles, delta: float
                ) -> tuple[float, bool, bool]:
        """The best candidate, whether it is feasible and whether it is in sight (a search
        whose result is not taken changes nothing): the farthest feasible candidate of
        the stretch in sight of x (every candidate from the nearest up to it in sight), else
        the nearest feasible one beyond that stretch, else the candidate in sight (then any)
        of largest margin, one beyond the reach radius if there is any (a nearer one would
        be reached at once: the nearest candidate lies one reach radius along the plan).

        Farthest: a far target subtends small angles at every wall, so it is feasible more
        often, and it moves less often (each move resets the hybrid state). Beyond the
        stretch: in a door every point subtends more than 90° at a jamb, so the first
        feasible point lies past the door, hidden behind a jamb from most approaches; the
        hybrid law takes the robot round that jamb to it, which a carrot kept in the door
        (infeasible) never does.
        """
        candidates = self._candidates()
        points = [self.point_at(s) for s in candidates]
        seen = [in_sight(x, p, obstacles) for p in points]
        stretch = next((k for k, ok in enumerate(seen) if not ok), len(seen))
        ahead = [*range(stretch - 1, -1, -1), *range(stretch, len(points))]
        margins: dict[int, float] = {}
        for k in ahead:
            ok, margins[k] = self._feasible(points[k], x, obstacles, delta,
                                            CHOICE_REACH_FACTOR * self._detection)
            if ok:
                return candidates[k], True, seen[k]
        reach = self.params.reach_radius_m
        best = max(margins, key=lambda k: (seen[k], math.dist(x, points[k]) > reach,
                                           margins[k]))
        return candidates[best], False, seen[best]

    def _move_to(self, s: float) -> Vec:
        carrot = self.point_at(s)
        if carrot != self.carrot:
            self.changes += 1
            self.changed = True
        self.carrot, self.s_carrot = carrot, s
        return carrot

    def _candidates(self) -> list[float]:
        """Arc lengths to try, nearest first: from reach_radius_m beyond the projection in
        search_step_m up to lookahead_m beyond it, or to the final goal when that is nearer.
        Never past the goal."""
        prm, end = self.params, self.length
        nearest = self.s_projection + prm.reach_radius_m
        farthest = min(end, self.s_projection + prm.lookahead_m)
        if nearest >= farthest:
            return [farthest]
        return [float(s) for s in np.arange(nearest, farthest, prm.search_step_m)] + [farthest]

    def point_at(self, s: float) -> Vec:
        """The plan point at arc length s (clamped to the plan)."""
        s = min(max(s, 0.0), self.length)
        k = int(np.searchsorted(self._s, s, side='right')) - 1
        k = min(max(k, 0), len(self.points) - 2) if len(self.points) > 1 else 0
        if len(self.points) == 1:
            return _vec(self.points[0])
        seg = self._s[k + 1] - self._s[k]
        f = 0.0 if seg <= 0.0 else (s - self._s[k]) / seg
        return _vec(self.points[k] + f * (self.points[k + 1] - self.points[k]))

    def _project(self, x: Sequence[float], obstacles: Obstacles) -> float:
        """Arc length of the nearest plan point within the window ahead that x sees
        (never decreases; unchanged when x sees none).

        The first projection on a new plan searches the whole plan. In sight: the nearest
        point of the plan beyond a U's arm lies 0.6 m from a robot inside the U, across the
        arm; projected there, every carrot was behind the arm.
        """
        pts, s = self.points, self._s
        if len(pts) == 1:
            return 0.0
        lo = self.s_projection
        hi = lo + self.params.projection_window_m if self.carrot is not None else self.length
        a, b = pts[:-1], pts[1:]
        ab = b - a
        length2 = np.einsum('ij,ij->i', ab, ab)
        p = np.asarray(x, dtype=float)
        f = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.where(length2 > 0, length2, 1.0),
                    0.0, 1.0)
        # Each segment's nearest point, clamped into the window, then the nearest of them.
        s_on = np.clip(s[:-1] + f * np.sqrt(length2), lo, hi)
        seg_lo, seg_hi = s[:-1], s[1:]
        valid = (seg_hi >= lo) & (seg_lo <= hi)
        s_on = np.clip(s_on, seg_lo, seg_hi)
        span = np.where(seg_hi > seg_lo, seg_hi - seg_lo, 1.0)
        near = a + ((s_on - seg_lo) / span)[:, None] * ab
        dist = np.where(valid, np.hypot(*(near - p).T), np.inf)
        for k in np.argsort(dist, kind='stable'):
            if not np.isfinite(dist[k]):
                break
            if in_sight(x, near[k], obstacles):
                return max(self.s_projection, float(s_on[k]))
        return self.s_projection


def _vec(p: np.ndarray) -> Vec:
    return (float(p[0]), float(p[1]))
