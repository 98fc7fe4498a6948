"""A global planner among capsule obstacles: a visibility graph on their polygonised union.

Used by the ``planner`` node for worlds whose map is known (a real robot runs Nav2's planner
instead). The obstacles are :class:`~..control.geometry.Obstacles` capsules
``Ō_i = S_i ⊕ ρ_i·B̄`` (disks have S_i a point, walls and box edges a segment), already
inflated by the robot radius and margin.

Construction (shapely 2 + networkx):

* each capsule is buffered by ``r = ρ_i + clearance`` with ``quad_segs = q``. shapely puts
  the polygon's vertices ON the circle, so its edges would cut inside the true capsule by up to
  ``r (1 − cos(π/4q))``; buffering by ``r / cos(π/(4q))`` instead gives the circumscribed
  polygon, whose edges touch the circle of radius r from outside: the polygon always contains
  the capsule ⊕ clearance. The pieces are joined with ``unary_union``;
* graph nodes: start, goal and every vertex of the union's rings at which the obstacle is
  convex (a left turn with the obstacle on the left: exterior rings counter-clockwise,
  holes clockwise). Shortest paths among polygons bend only there;
* edges: every pair of nodes whose segment does not meet the union shrunk by a tiny
  ``epsilon`` (so segments along the boundary and touching a vertex are allowed), tested for
  all pairs at once with shapely's vectorised ``intersects`` on a prepared geometry;
* A* with the Euclidean heuristic (admissible and consistent for Euclidean edge weights).

``clearance_m`` keeps the path (and so the controller's carrot) off the inflated boundary;
if no path exists with it, the planner retries with half of it, a quarter, and 0. When a path
exists with it, the planner keeps the **widest** clearance up to ``max_clearance_m`` that still
leaves a path no longer than ``max_detour`` times the path with ``clearance_m`` (bisection to
``clearance_tolerance_m``, then that value less the tolerance): a
door or gap narrower than 2·max_clearance_m is then crossed through its middle, not round a
jamb's corner. A path that hugs a jamb puts the carrot where the jamb's wall subtends more
than 90° (the target infeasible for its wedge, docs/controller.md §9.2) and, for a unicycle
whose controlled point sees every obstacle grown by l, even inside the grown jamb
(docs/rooms.md, "Doors").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import networkx as nx
import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry.polygon import orient
from shapely.ops import unary_union

from ..control.geometry import Obstacles
from ..control.params import check_fields, param_field
from ..errors import HybridNavError, ParameterError

#: The union is shrunk by this much [m] before the edge test (boundary edges are free).
EDGE_EPSILON = 1e-7
#: Cross product below which a ring vertex counts as straight (not a bend point).
_TURN_EPS = 1e-12


class PlanningError(HybridNavError):
    """No plan: start or goal inside an obstacle, or the goal is enclosed."""


@dataclass(frozen=True)
class PlannerParams:
    """Settings of :func:`plan_path` (and of the ``planner`` node)."""

    clearance_m: float = param_field(
        0.1, 'm', 'extra distance the path keeps from the inflated obstacles (retried with '
        'half, a quarter and 0 when no path exists)', low=0.0, high=2.0)
    quad_segs: int = param_field(
        6, '1', 'polygon segments per quarter circle of each inflated capsule (the polygon '
        'is circumscribed: it contains the capsule)', low=1, high=64)
    max_clearance_m: float = param_field(
        0.35, 'm', 'the widest clearance tried: the path keeps the largest clearance in '
        '[clearance_m, max_clearance_m] that leaves a path, so narrow doors are crossed in '
        'their middle (= clearance_m: no search)', low=0.0, high=2.0)
    clearance_tolerance_m: float = param_field(
        0.01, 'm', 'resolution of the search for the widest clearance', low=0.001, high=0.5)
    max_detour: float = param_field(
        1.2, '1', 'a wider clearance is kept only if its path is at most this many times as '
        'long as the path with clearance_m (a door is not traded for a long way round)',
        low=1.0, high=10.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.max_clearance_m < self.clearance_m:
            raise ParameterError('max_clearance_m', f'must be >= clearance_m = '
                                 f'{self.clearance_m:g}', self.max_clearance_m)


@dataclass(frozen=True)
class Plan:
    """A collision-free polyline from start to goal, its length and the clearance it kept."""

    points: np.ndarray
    length: float
    clearance_m: float


def plan_path(start: Sequence[float], goal: Sequence[float], obstacles: Obstacles,
              params: PlannerParams | None = None) -> Plan:
    """Shortest polyline from start to goal that avoids the inflated capsules (see module).

    Raises :class:`PlanningError` when start or goal lies inside an obstacle Ō_i, or when no
    path exists even with zero clearance.
    """
    params = params if params is not None else PlannerParams()
    a, b = _finite_point(start, 'start'), _finite_point(goal, 'goal')
    for name, p in (('start', a), ('goal', b)):
        if len(obstacles):
            d = obstacles.distances(p)
            k = int(np.argmin(d))
            if d[k] < 0.0:
                raise PlanningError(f'planner: {name} {p} lies inside obstacle id '
                                    f'{obstacles.ids[k]} ({-d[k]:.3f} m deep)')
    tried = []
    for clearance in _clearances(params.clearance_m):
        points, why = _path_with(a, b, obstacles, clearance, params.quad_segs)
        if points is None:
            tried.append(f'{clearance:g} m: {why}')
            continue
        if clearance == params.clearance_m:
            clearance, points = _widest(a, b, obstacles, params, points)
        return Plan(points, _length(points), clearance)
    raise PlanningError('planner: no path from start to goal (' + '; '.join(tried) + ')')


def _path_with(a: tuple[float, float], b: tuple[float, float], obstacles: Obstacles,
               clearance: float, quad_segs: int) -> tuple[np.ndarray | None, str]:
    """The shortest path keeping ``clearance`` from the inflated capsules, or None and why."""
    union = inflated_union(obstacles, clearance, quad_segs)
    if union.contains(Point(a)) or union.contains(Point(b)):
        return None, 'start or goal within the clearance'
    points = _visibility_path(a, b, union)
    return (points, '') if points is not None else (None, 'goal not reachable')


def _widest(a: tuple[float, float], b: tuple[float, float], obstacles: Obstacles,
            params: 'PlannerParams', points: np.ndarray) -> tuple[float, np.ndarray]:
    """The widest clearance in [clearance_m, max_clearance_m] whose path is at most
    ``max_detour`` times as long as ``points`` (the path with clearance_m), and that path.

    Bisection on the clearance (the inflated union only grows with it, so paths exist up to
    some clearance and their length does not decrease), to ``clearance_tolerance_m``; the
    result is the largest clearance found less one tolerance, so a gap that sets it keeps a
    free width of about twice the tolerance for the path.
    """
    lo, hi, tol = params.clearance_m, params.max_clearance_m, params.clearance_tolerance_m
    longest = params.max_detour * _length(points)

    def acceptable(clearance: float) -> np.ndarray | None:
        found, _ = _path_with(a, b, obstacles, clearance, params.quad_segs)
        return found if found is not None and _length(found) <= longest else None

    if hi - lo < tol:
        return lo, points
    top = acceptable(hi)
    if top is not None:
        return hi, top
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if acceptable(mid) is not None else (lo, mid)
    margin = lo - tol
    found = acceptable(margin) if margin > params.clearance_m else None
    return (margin, found) if found is not None else (params.clearance_m, points)


def _length(points: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def inflated_union(obstacles: Obstacles, clearance: float, quad_segs: int):
    """Union of the circumscribed polygons of every capsule grown by ``clearance``."""
    if not len(obstacles):
        return shapely.Polygon()
    grow = 1.0 / math.cos(math.pi / (4.0 * quad_segs))
    pieces = []
    for a, b, rho in zip(obstacles.segment_starts, obstacles.segment_ends, obstacles.radii):
        core = Point(a) if np.allclose(a, b) else LineString([a, b])
        pieces.append(core.buffer((rho + clearance) * grow, quad_segs=quad_segs))
    return unary_union(pieces)


def _clearances(clearance: float) -> list[float]:
    """The clearances tried in order: the given one, half, a quarter, then 0."""
    if clearance <= 0.0:
        return [0.0]
    return [clearance, 0.5 * clearance, 0.25 * clearance, 0.0]


def convex_vertices(union) -> np.ndarray:
    """Ring vertices of ``union`` where the obstacle is convex (possible bends of a path)."""
    out = []
    for poly in getattr(union, 'geoms', [union]):
        if poly.is_empty:
            continue
        poly = orient(poly, sign=1.0)       # exterior CCW, holes CW: obstacle on the left
        for ring in [poly.exterior, *poly.interiors]:
            pts = np.asarray(ring.coords)[:-1]
            prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
            u, v = pts - prev, nxt - pts
            cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
            out.append(pts[cross > _TURN_EPS])
    return np.vstack(out) if out else np.zeros((0, 2))


def _visibility_path(a: tuple[float, float], b: tuple[float, float], union
                     ) -> np.ndarray | None:
    """A* on the visibility graph of start, goal and the convex vertices; None if cut off."""
    nodes = np.vstack([np.array([a, b]), convex_vertices(union)])
    shrunk = union.buffer(-EDGE_EPSILON) if not union.is_empty else union
    i, j = np.triu_indices(len(nodes), k=1)
    if shrunk.is_empty:
        free = np.ones(len(i), dtype=bool)
    else:
        shapely.prepare(shrunk)
        lines = shapely.linestrings(np.stack([nodes[i], nodes[j]], axis=1))
        free = ~shapely.intersects(shrunk, lines)
    graph = nx.Graph()
    graph.add_nodes_from(range(len(nodes)))
    lengths = np.hypot(*(nodes[i] - nodes[j]).T)
    graph.add_weighted_edges_from(zip(i[free].tolist(), j[free].tolist(),
                                      lengths[free].tolist()))

    def heuristic(u: int, v: int) -> float:
        return float(math.dist(nodes[u], nodes[v]))

    try:
        route = nx.astar_path(graph, 0, 1, heuristic=heuristic, weight='weight')
    except nx.NetworkXNoPath:
        return None
    return nodes[route]


def _finite_point(p: Sequence[float], name: str) -> tuple[float, float]:
    try:
        x, y = float(p[0]), float(p[1])
    except (TypeError, ValueError, IndexError):
        raise PlanningError(f'planner: {name} must be two numbers, got {p!r}') from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise PlanningError(f'planner: {name} must be finite, got {p!r}')
    return (x, y)
