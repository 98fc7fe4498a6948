"""Physical world shapes: what a lidar sees and what the robot body may not touch (REAL_WORLD R1).

A world obstacle is a *physical* shape: a :class:`Circle` (a leg, a bin, a pillar, a person), a
:class:`Segment` (a wall of thickness 0), a convex :class:`Polygon` (a box), or a
:class:`MovingCircle` (constant velocity, or along waypoints at a speed). The robot has a body
radius and the controller keeps a margin; their sum ρ = robot_radius + safety_margin is the
*inflation*. The configuration-space obstacle is ``Ō = O ⊕ ρ·B̄``:

* circle (c, r)   → the disk of radius b_o = r + ρ (a capsule of zero length);
* segment [a, b]  → the capsule [a, b] ⊕ ρ·B̄;
* polygon P       → one capsule of radius ρ per edge (their union is the boundary band of
  P ⊕ ρ·B̄; the interior of P is not covered, which a controller that starts outside never
  needs: it cannot enter P without crossing an edge capsule).

Two views, kept apart in the names:

* ``physical_*``: distances, ray casts and sweeps against the shapes themselves, for the fake
  range sensor (:mod:`.raycast`) and the body-contact check of the unicycle;
* ``inflated_*``: the :class:`~..control.geometry.Obstacles` capsules a ground-truth controller
  sees, and the point-mass contact check (point vs Ō, i.e. physical distance − ρ).

:class:`ShapeSet` holds static shapes as arrays so that every query is a handful of numpy calls
over all shapes and beams; :class:`Scene` adds the moving circles and freezes them at a time t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from ..control.geometry import (Obstacles, Vec, point_segment_distances, segment_distances,
                                segment_segment_distances)
from ..errors import HybridNavError


# -- the shapes ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Circle:
    """A solid disk of physical radius ``radius`` [m] (a leg, a bin, a pillar)."""

    centre: Vec
    radius: float

    def __post_init__(self) -> None:
        _check_point(self.centre, 'circle centre')
        if not (math.isfinite(self.radius) and self.radius > 0.0):
            raise HybridNavError(f'circle: radius must be a finite number > 0, got '
                                 f'{self.radius!r}')

    def inflated_capsules(self, rho: float) -> list[tuple[Vec, Vec, float]]:
        """One zero-length capsule: the disk of radius b_o = r + ρ."""
        return [(self.centre, self.centre, self.radius + rho)]


@dataclass(frozen=True)
class Segment:
    """A wall of thickness 0 from ``a`` to ``b`` (a ≠ b)."""

    a: Vec
    b: Vec

    def __post_init__(self) -> None:
        _check_point(self.a, 'segment a')
        _check_point(self.b, 'segment b')
        if self.a == self.b:
            raise HybridNavError(f'segment: end points must differ, both are {self.a}')

    @property
    def length(self) -> float:
        return math.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1])

    def inflated_capsules(self, rho: float) -> list[tuple[Vec, Vec, float]]:
        """One capsule [a, b] ⊕ ρ·B̄."""
        return [(self.a, self.b, rho)]


@dataclass(frozen=True)
class Polygon:
    """A solid convex polygon (a box); ``vertices`` are stored counter-clockwise.

    Construction accepts either orientation and rejects fewer than 3 vertices, repeated
    vertices and non-convex or collinear outlines.
    """

    vertices: tuple[Vec, ...]

    def __post_init__(self) -> None:
        pts = tuple((float(p[0]), float(p[1])) for p in self.vertices)
        if len(pts) < 3:
            raise HybridNavError(f'polygon: needs at least 3 vertices, got {len(pts)}')
        for p in pts:
            _check_point(p, 'polygon vertex')
        v = np.array(pts)
        e = np.roll(v, -1, axis=0) - v
        turn = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        if not (np.all(turn > 0.0) or np.all(turn < 0.0)):
            raise HybridNavError('polygon: vertices must outline a strictly convex polygon '
                                 '(no repeated, collinear or reflex vertices)')
        if turn[0] < 0.0:
            pts = pts[::-1]
        object.__setattr__(self, 'vertices', pts)

    @property
    def edges(self) -> list[tuple[Vec, Vec]]:
        """(v_i, v_{i+1}) for every edge, counter-clockwise."""
        n = len(self.vertices)
        return [(self.vertices[i], self.vertices[(i + 1) % n]) for i in range(n)]

    def inflated_capsules(self, rho: float) -> list[tuple[Vec, Vec, float]]:
        """One capsule of radius ρ per edge."""
        return [(a, b, rho) for a, b in self.edges]


@dataclass(frozen=True)
class MovingCircle:
    """A disk moving at constant ``velocity``, or along ``waypoints`` at ``speed``.

    * ``velocity`` given: centre(t) = waypoints[0] + t·velocity (one waypoint).
    * otherwise: the centre runs along the polyline of ``waypoints`` (≥ 2) at ``speed``
      [m/s], starting at waypoints[0] at t = 0; with ``loop`` it goes around the closed
      polygon, without it back and forth along the polyline (a person pacing a crossing).
    """

    radius: float
    waypoints: tuple[Vec, ...]
    speed: float = 0.0
    loop: bool = False
    velocity: Vec | None = None

    def __post_init__(self) -> None:
        Circle(self.waypoints[0] if self.waypoints else (math.nan, math.nan), self.radius)
        pts = tuple((float(p[0]), float(p[1])) for p in self.waypoints)
        for p in pts:
            _check_point(p, 'moving circle waypoint')
        object.__setattr__(self, 'waypoints', pts)
        if self.velocity is not None:
            _check_point(self.velocity, 'moving circle velocity')
            if len(pts) != 1:
                raise HybridNavError('moving circle: a constant velocity takes one start '
                                     f'point, got {len(pts)} waypoints')
            return
        if len(pts) < 2:
            raise HybridNavError('moving circle: needs a velocity or at least 2 waypoints')
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise HybridNavError(f'moving circle: speed must be a finite number > 0, got '
                                 f'{self.speed!r}')
        if self._path_length() <= 0.0:
            raise HybridNavError('moving circle: waypoints must not all coincide')

    def _path(self) -> np.ndarray:
        pts = np.array(self.waypoints)
        return np.vstack([pts, pts[:1]]) if self.loop else pts

    def _path_length(self) -> float:
        return float(np.hypot(*np.diff(self._path(), axis=0).T).sum())

    def centre_at(self, t: float) -> Vec:
        """The centre at time t [s] (any real t; the motion is periodic for waypoints)."""
        if self.velocity is not None:
            x0, y0 = self.waypoints[0]
            return (x0 + t * self.velocity[0], y0 + t * self.velocity[1])
        path = self._path()
        lengths = np.hypot(*np.diff(path, axis=0).T)
        total = float(lengths.sum())
        s = (self.speed * t) % (total if self.loop else 2.0 * total)
        if s > total:                               # back and forth: the way back
            s = 2.0 * total - s
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        k = int(min(np.searchsorted(cum, s, side='right') - 1, len(lengths) - 1))
        while lengths[k] == 0.0 and k > 0:           # repeated waypoint: use the previous leg
            k -= 1
        f = 0.0 if lengths[k] == 0.0 else (s - cum[k]) / lengths[k]
        a, b = path[k], path[k + 1]
        return (float(a[0] + f * (b[0] - a[0])), float(a[1] + f * (b[1] - a[1])))

    def at(self, t: float) -> Circle:
        """The physical disk at time t."""
        return Circle(self.centre_at(t), self.radius)


StaticShape = Union[Circle, Segment, Polygon]
Shape = Union[Circle, Segment, Polygon, MovingCircle]


# -- static shapes as arrays ------------------------------------------------------------------
class ShapeSet:
    """Static physical shapes in arrays: distances, ray casts and step sweeps, vectorised.

    ``shapes`` keeps the given order (it fixes the ids of :meth:`inflated_obstacles`);
    circles, segments and polygon edges are also stacked by kind for the numpy queries.
    """

    def __init__(self, shapes: Sequence[StaticShape] = ()) -> None:
        self.shapes: tuple[StaticShape, ...] = tuple(shapes)
        circles = [s for s in self.shapes if isinstance(s, Circle)]
        segments = [s for s in self.shapes if isinstance(s, Segment)]
        self.polygons = [s for s in self.shapes if isinstance(s, Polygon)]
        unknown = [s for s in self.shapes if not isinstance(s, (Circle, Segment, Polygon))]
        if unknown:
            raise HybridNavError(f'shape set: not a static shape: {unknown[0]!r}')
        self.circle_centres = np.array([c.centre for c in circles], dtype=float).reshape(-1, 2)
        self.circle_radii = np.array([c.radius for c in circles], dtype=float)
        self.segment_a = np.array([s.a for s in segments], dtype=float).reshape(-1, 2)
        self.segment_b = np.array([s.b for s in segments], dtype=float).reshape(-1, 2)
        self._polygon_arrays = [_polygon_arrays(p) for p in self.polygons]
        # Every polygon edge stacked, for one ray/sweep call over all of them.
        arrays = self._polygon_arrays or [(np.zeros((0, 2)),) * 3 + (np.zeros(0),)]
        self._edge_a, self._edge_b, self._edge_n = (np.vstack([a[i] for a in arrays])
                                                    for i in range(3))
        self._edge_h = np.concatenate([a[3] for a in arrays])
        self._edge_first = np.cumsum([0] + [len(a[0]) for a in self._polygon_arrays])[:-1]

    def __len__(self) -> int:
        return len(self.shapes)

    # -- physical queries -----------------------------------------------------------------
    def physical_distances(self, x: Sequence[float]) -> np.ndarray:
        """Signed distance from point x to each shape, in :attr:`shapes` order (< 0 inside)."""
        return np.array([_physical_distance(s, x) for s in self.shapes], dtype=float)

    def physical_clearance(self, x: Sequence[float]) -> float:
        """Distance from x to the nearest physical surface, negative inside (inf if none)."""
        return self.sweep_clearance(x, x)

    def inflated_clearance(self, x: Sequence[float], rho: float) -> float:
        """Distance from x to the nearest inflated shape O ⊕ ρ·B̄ (negative inside)."""
        return self.sweep_clearance(x, x, rho)

    def ray_ranges(self, origin: Sequence[float], directions: np.ndarray) -> np.ndarray:
        """Distance along each unit direction (k, 2) to the first physical surface (inf if none).

        Exact first intersections; a ray starting inside a solid shape (circle, polygon) reads
        0 (the sensor is in contact). A wall is hit from either side.
        """
        o = np.asarray(origin, dtype=float)[:2]
        d = np.asarray(directions, dtype=float).reshape(-1, 2)
        best = np.full(len(d), math.inf)
        if len(self.circle_radii):
            best = np.minimum(best, _ray_circles(o, d, self.circle_centres,
                                                 self.circle_radii).min(axis=1))
        if len(self.segment_a):
            best = np.minimum(best, _ray_segments(o, d, self.segment_a,
                                                  self.segment_b).min(axis=1))
        if self.polygons:
            if np.any(self._polygon_values(o) <= 0.0):          # inside a solid polygon
                return np.zeros(len(d))
            best = np.minimum(best, _ray_segments(o, d, self._edge_a, self._edge_b).min(axis=1))
        return best

    def _polygon_values(self, x: np.ndarray) -> np.ndarray:
        """max_i (n_i·x − h_i) per polygon: ≤ 0 iff x lies in it (its signed distance inside)."""
        return np.maximum.reduceat(self._edge_n @ x - self._edge_h, self._edge_first)

    def sweep_clearance(self, p0: Sequence[float], p1: Sequence[float],
                        grow: float = 0.0) -> float:
        """Least signed distance from the step segment [p0, p1] to any shape grown by ``grow``.

        ``grow`` = 0 gives the physical distance; ρ gives the point's distance to the inflated
        shapes (point-mass contact); a body radius gives the body's (unicycle contact).
        Exact over the whole segment (not only its end points): for circles the distance of
        each centre to the segment minus (r + grow); for walls the segment–segment distance
        (0 when they cross); for a polygon the segment–polygon distance, and when the segment
        enters the polygon the most negative signed distance along it (:func:`_polygon_sweep`).
        """
        a = np.asarray(p0, dtype=float)[:2]
        b = np.asarray(p1, dtype=float)[:2]
        out = math.inf
        if len(self.circle_radii):
            out = min(out, float((point_segment_distances(self.circle_centres, a, b)
                                  - (self.circle_radii + grow)).min()))
        if len(self.segment_a):
            out = min(out, float(segment_segment_distances(a, b, self.segment_a,
                                                           self.segment_b).min()) - grow)
        if self.polygons:
            out = min(out, self._polygons_sweep(a, b) - grow)
        return out

    def _polygons_sweep(self, p: np.ndarray, q: np.ndarray) -> float:
        """Least signed distance from [p, q] to the polygons: the segment–edge distances,
        except for polygons the segment touches (an edge at distance 0, or p inside: a segment
        that enters a convex polygon from outside crosses an edge), where the depth of
        :func:`_polygon_sweep` is used."""
        edge = segment_segment_distances(p, q, self._edge_a, self._edge_b)
        per_polygon = np.minimum.reduceat(edge, self._edge_first)
        touched = (per_polygon <= 0.0) | (self._polygon_values(p) <= 0.0)
        out = float(per_polygon.min())
        for k in np.flatnonzero(touched):
            out = min(out, _polygon_sweep(p, q, *self._polygon_arrays[k]))
        return out

    # -- inflated view ------------------------------------------------------------------
    def inflated_obstacles(self, rho: float, first_id: int = 0) -> Obstacles:
        """The capsules Ō = O ⊕ ρ·B̄ (module docstring), ids from ``first_id`` in shape order."""
        caps = [c for s in self.shapes for c in s.inflated_capsules(rho)]
        if not caps:
            return Obstacles()
        starts = np.array([c[0] for c in caps], dtype=float)
        ends = np.array([c[1] for c in caps], dtype=float)
        radii = np.array([c[2] for c in caps], dtype=float)
        return Obstacles.from_segments(starts, ends, radii,
                                       range(first_id, first_id + len(caps)))


class Scene:
    """Every physical shape of a world, the moving ones advanced to any time t."""

    def __init__(self, shapes: Sequence[Shape] = ()) -> None:
        self.shapes: tuple[Shape, ...] = tuple(shapes)
        self.moving = tuple(s for s in self.shapes if isinstance(s, MovingCircle))
        self._static = ShapeSet([s for s in self.shapes if not isinstance(s, MovingCircle)])
        self._static_only = not self.moving

    @property
    def is_static(self) -> bool:
        """True when nothing moves (then :meth:`at` returns the same set for every t)."""
        return self._static_only

    def at(self, t: float) -> ShapeSet:
        """The shapes frozen at time t, in the world's order."""
        if self._static_only:
            return self._static
        return ShapeSet([s.at(t) if isinstance(s, MovingCircle) else s for s in self.shapes])

    def sweep_clearance(self, p0: Sequence[float], p1: Sequence[float], t0: float,
                        t1: float, grow: float = 0.0) -> float:
        """Least signed distance between a point moving p0 → p1 over [t0, t1] and the shapes
        grown by ``grow`` (see :meth:`ShapeSet.sweep_clearance`).

        A moving circle is taken to move on the straight line between its centres at t0 and
        t1 (exact at constant velocity; for a waypoint turn inside the step the error is at
        most speed·(t1 − t0)); the relative motion p − c is then a segment, and its distance
        to 0 minus (r + grow) is exact.
        """
        out = self._static.sweep_clearance(p0, p1, grow)
        for m in self.moving:
            c0, c1 = m.centre_at(t0), m.centre_at(t1)
            rel0 = np.array([[p0[0] - c0[0], p0[1] - c0[1]]])
            rel1 = np.array([[p1[0] - c1[0], p1[1] - c1[1]]])
            out = min(out, float(segment_distances((0.0, 0.0), rel0, rel1)[0])
                      - (m.radius + grow))
        return out

    def inflated_obstacles_at(self, t: float, rho: float, first_id: int = 0) -> Obstacles:
        """Capsules O ⊕ ρ·B̄ of the shapes at time t (ids stable over t)."""
        return self.at(t).inflated_obstacles(rho, first_id)


# -- geometry kernels -------------------------------------------------------------------------
def _check_point(p: Sequence[float], what: str) -> None:
    if len(p) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in p):
        raise HybridNavError(f'{what}: expected two finite numbers, got {p!r}')


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _ray_circles(o: np.ndarray, d: np.ndarray, centres: np.ndarray,
                 radii: np.ndarray) -> np.ndarray:
    """(k, n) first-hit distances of rays o + t·d to disks (inf: miss; 0: o inside).

    For w = c − o and b = d·w: t = b − √(b² − (|w|² − r²)), a hit iff the discriminant is ≥ 0
    and b > 0.
    """
    w = centres - o
    excess = np.einsum('ij,ij->i', w, w) - radii ** 2
    b = d @ w.T
    disc = b * b - excess
    hits = (disc >= 0.0) & (b > 0.0)
    t = np.where(hits, b - np.sqrt(np.where(hits, disc, 0.0)), math.inf)
    t[:, excess <= 0.0] = 0.0
    return t


def _ray_segments(o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, m) first-hit distances of rays o + t·d to segments [a_j, b_j] (inf: miss).

    o + t·d = a + s·e with e = b − a gives t = (w×e)/(d×e), s = (w×d)/(d×e), w = a − o; a hit
    iff t ≥ 0 and 0 ≤ s ≤ 1. A ray along a segment's own line hits its nearer end point
    (0 if o lies on it).
    """
    w = a - o
    e = b - a
    dx, dy = d[:, :1], d[:, 1:]
    denom = dx * e[:, 1] - dy * e[:, 0]
    w_e = _cross(w[:, 0], w[:, 1], e[:, 0], e[:, 1])
    w_d = w[:, 0] * dy - w[:, 1] * dx
    with np.errstate(divide='ignore', invalid='ignore'):
        t = w_e / denom
        s = w_d / denom
    t = np.where((denom != 0.0) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0), t, math.inf)
    along = (denom == 0.0) & (w_d == 0.0)
    if along.any():
        pa = dx * w[:, 0] + dy * w[:, 1]
        pb = dx * (b[:, 0] - o[0]) + dy * (b[:, 1] - o[1])
        lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
        t_along = np.where(lo >= 0.0, lo, np.where(hi >= 0.0, 0.0, math.inf))
        t = np.where(along, t_along, t)
    return t


def _polygon_arrays(poly: Polygon) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edge starts a, ends b, outward unit normals n and offsets h (P = {x : n·x ≤ h})."""
    a = np.array(poly.vertices, dtype=float)
    b = np.roll(a, -1, axis=0)
    e = b - a
    normals = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    offsets = np.einsum('ij,ij->i', normals, a)
    return a, b, normals, offsets


def _polygon_sweep(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray,
                   normals: np.ndarray, offsets: np.ndarray) -> float:
    """Least signed distance from segment [p, q] to the convex polygon of these edges.

    f(x) = max_i (n_i·x − h_i) equals the signed distance inside P and is below it outside,
    and f > 0 outside P. Along x(s) = p + s(q − p), f is the maximum of affine functions, so
    its minimum over s ∈ [0, 1] is at an end or where two of them cross. If that minimum is
    ≤ 0 the segment enters P and it is the exact least signed distance; otherwise the
    segment stays outside and the distance is the least segment–edge distance.
    """
    f0 = normals @ p - offsets
    slope = normals @ (q - p)
    s = [0.0, 1.0]
    di = slope[:, None] - slope[None, :]
    with np.errstate(divide='ignore', invalid='ignore'):
        cross = (f0[None, :] - f0[:, None]) / di
    s.extend(cross[np.isfinite(cross) & (cross > 0.0) & (cross < 1.0)].tolist())
    values = (f0[None, :] + np.array(s)[:, None] * slope[None, :]).max(axis=1)
    least = float(values.min())
    if least <= 0.0:
        return least
    return float(segment_segment_distances(p, q, a, b).min())


def _physical_distance(shape: StaticShape, x: Sequence[float]) -> float:
    """Signed distance from x to one static shape (negative inside a solid)."""
    p = np.asarray(x, dtype=float)[:2]
    if isinstance(shape, Circle):
        return math.hypot(p[0] - shape.centre[0], p[1] - shape.centre[1]) - shape.radius
    if isinstance(shape, Segment):
        return float(segment_distances(p, np.array([shape.a]), np.array([shape.b]))[0])
    return _polygon_sweep(p, p, *_polygon_arrays(shape))
