"""Exact shortest collision-free path for a point among pairwise disjoint disks.

The benchmark's path-length ratio (docs/benchmarks.md) divides a run's path length by this length.

Among disjoint disks a shortest path consists of straight segments tangent to the disks
at both ends, joined by arcs of the disk boundaries (the classical tangent-visibility graph).
The graph here has
  * nodes: start, goal, and every tangent point (point-to-disk and disk-to-disk);
  * segment edges: start-goal, start/goal to the two tangent points of each disk, and the
    four bitangents (two outer, two inner) of each pair of disks, kept only when the
    segment does not enter any disk;
  * arc edges: consecutive tangent points on one circle, in both directions. Disks are
    disjoint, so a boundary arc never enters another disk.
Dijkstra on this graph is exact (up to floating point) for disjoint disks.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import HybridNavError
from ..control.geometry import Obstacles, Vec

#: Slack on "does not enter a disk": tangent segments touch their own disks exactly.
_TOUCH_TOL = 1e-9


@dataclass(frozen=True)
class ShortestPath:
    """Length of the shortest path and a polyline along it (arcs sampled) for plots."""

    length: float
    points: np.ndarray


#: Graph edge: (to-node, length, arc) with arc = (disk, signed sweep [rad]) or None.
_Edge = tuple[int, float, 'tuple[int, float] | None']


@dataclass(frozen=True)
class _Node:
    """A graph node: a point, and the disk it lies on (None for start and goal)."""

    point: Vec
    disk: int | None


def shortest_path(start: Sequence[float], goal: Sequence[float], obstacles: Obstacles,
                  arc_step: float = 0.02) -> ShortestPath:
    """Shortest path from start to goal that avoids the open disks of ``obstacles``.

    Raises :class:`HybridNavError` if start or goal lies inside a disk or the disks are not
    pairwise disjoint (the construction is exact only for disjoint disks).
    """
    a, b = _point(start), _point(goal)
    centres, radii = obstacles.centres, obstacles.radii
    _check_inputs(a, b, centres, radii)
    nodes = [_Node(a, None), _Node(b, None)]
    edges: dict[int, list[_Edge]] = {0: [], 1: []}

    def add_node(point: Vec, disk: int | None) -> int:
        nodes.append(_Node(point, disk))
        edges[len(nodes) - 1] = []
        return len(nodes) - 1

    def add_segment(p: Vec, dp: int | None, q: Vec, dq: int | None,
                    ip: int | None = None, iq: int | None = None) -> None:
        if not _segment_free(p, q, centres, radii):
            return
        ip = add_node(p, dp) if ip is None else ip
        iq = add_node(q, dq) if iq is None else iq
        length = math.dist(p, q)
        edges[ip].append((iq, length, None))
        edges[iq].append((ip, length, None))

    add_segment(a, None, b, None, 0, 1)
    for k in range(len(radii)):
        for index, p in ((0, a), (1, b)):
            for t in _point_tangents(p, centres[k], radii[k]):
                add_segment(p, None, t, k, ip=index)
        for j in range(k):
            for pk, pj in _bitangents(centres[k], radii[k], centres[j], radii[j]):
                add_segment(pk, k, pj, j)
    _add_arcs(nodes, edges, centres, radii)
    return _dijkstra(nodes, edges, centres, radii, arc_step)


def shortest_path_length(start: Sequence[float], goal: Sequence[float],
                         obstacles: Obstacles) -> float:
    """Length of :func:`shortest_path` (the denominator of the path-length ratio)."""
    return shortest_path(start, goal, obstacles).length


def _point(p: Sequence[float]) -> Vec:
    a, b = float(p[0]), float(p[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise HybridNavError(f'shortest path: point must be finite, got {p!r}')
    return (a, b)


def _check_inputs(a: Vec, b: Vec, centres: np.ndarray, radii: np.ndarray) -> None:
    for k, (c, r) in enumerate(zip(centres, radii)):
        for name, p in (('start', a), ('goal', b)):
            if math.dist(p, c) < r - _TOUCH_TOL:
                raise HybridNavError(f'shortest path: {name} lies inside disk {k}')
        for j in range(k):
            if math.dist(c, centres[j]) <= r + radii[j]:
                raise HybridNavError(f'shortest path: disks {j} and {k} are not disjoint')


def _segment_free(p: Vec, q: Vec, centres: np.ndarray, radii: np.ndarray) -> bool:
    """True if the segment [p, q] enters no open disk (touching is allowed)."""
    if not len(radii):
        return True
    pa = np.asarray(p)
    d = np.asarray(q) - pa
    dd = float(d @ d)
    rel = centres - pa
    s = np.clip(rel @ d / dd, 0.0, 1.0) if dd > 0.0 else np.zeros(len(radii))
    gap = np.hypot(*(rel - s[:, None] * d).T) - radii
    return bool(gap.min() >= -_TOUCH_TOL * (1.0 + radii.max()))


def _point_tangents(p: Vec, c: np.ndarray, r: float) -> list[Vec]:
    """The two tangent points on circle (c, r) seen from p (p on the circle: p itself)."""
    dx, dy = p[0] - c[0], p[1] - c[1]
    dist = math.hypot(dx, dy)
    if dist <= r:
        return [p]
    base = math.atan2(dy, dx)
    half = math.acos(r / dist)         # angle at c between c→p and c→tangent point
    return [_on_circle(c, r, base + half), _on_circle(c, r, base - half)]


def _bitangents(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> list[tuple[Vec, Vec]]:
    """Endpoints of the 4 common tangents of two disjoint circles (outer pair, inner pair).

    A line {X : n·X = k} with unit normal n touches circle 1 at c1 + r1·n when
    k = n·c1 + r1, and circle 2 at c2 + s·r2·n when k = n·c2 + s·r2 (s = +1: same side,
    outer tangent; s = −1: inner tangent). Subtracting: n·(c2 − c1) = r1 − s·r2, so n lies
    at ± acos((r1 − s·r2)/|c2 − c1|) from the centre line.
    """
    dx, dy = c2[0] - c1[0], c2[1] - c1[1]
    dist = math.hypot(dx, dy)
    base = math.atan2(dy, dx)
    out = []
    for s in (1.0, -1.0):
        half = math.acos((r1 - s * r2) / dist)
        for ang in (base + half, base - half):
            n = (math.cos(ang), math.sin(ang))
            out.append(((c1[0] + r1 * n[0], c1[1] + r1 * n[1]),
                        (c2[0] + s * r2 * n[0], c2[1] + s * r2 * n[1])))
    return out


def _on_circle(c: np.ndarray, r: float, angle: float) -> Vec:
    return (float(c[0] + r * math.cos(angle)), float(c[1] + r * math.sin(angle)))


def _add_arcs(nodes: list[_Node], edges: dict[int, list[_Edge]],
              centres: np.ndarray, radii: np.ndarray) -> None:
    """Join angularly consecutive nodes of each circle by the arc between them."""
    by_disk: dict[int, list[tuple[float, int]]] = {}
    for i, node in enumerate(nodes):
        if node.disk is not None:
            c = centres[node.disk]
            angle = math.atan2(node.point[1] - c[1], node.point[0] - c[0]) % (2.0 * math.pi)
            by_disk.setdefault(node.disk, []).append((angle, i))
    for disk, items in by_disk.items():
        items.sort()
        if len(items) < 2:
            continue
        for (a1, i1), (a2, i2) in zip(items, items[1:] + items[:1]):
            sweep = (a2 - a1) % (2.0 * math.pi)
            length = radii[disk] * sweep
            edges[i1].append((i2, length, (disk, sweep)))
            edges[i2].append((i1, length, (disk, -sweep)))


def _dijkstra(nodes: list[_Node], edges: dict[int, list[_Edge]],
              centres: np.ndarray, radii: np.ndarray, arc_step: float) -> ShortestPath:
    dist = {0: 0.0}
    prev: dict[int, tuple[int, tuple[int, float] | None]] = {}
    heap = [(0.0, 0)]
    done = set()
    while heap:
        d, i = heapq.heappop(heap)
        if i in done:
            continue
        done.add(i)
        if i == 1:
            break
        for j, w, arc in edges[i]:
            nd = d + w
            if nd < dist.get(j, math.inf) - 1e-15:
                dist[j] = nd
                prev[j] = (i, arc)
                heapq.heappush(heap, (nd, j))
    if 1 not in dist:
        raise HybridNavError('shortest path: goal not reachable (enclosed by disks)')
    return ShortestPath(dist[1], _polyline(nodes, prev, centres, radii, arc_step))


def _polyline(nodes: list[_Node], prev: dict[int, tuple[int, tuple[int, float] | None]],
              centres: np.ndarray, radii: np.ndarray, arc_step: float) -> np.ndarray:
    """Points along the optimal path, with arcs sampled every ``arc_step`` metres."""
    chain = [1]
    arcs: list[tuple[int, float] | None] = []
    while chain[-1] != 0:
        i, arc = prev[chain[-1]]
        chain.append(i)
        arcs.append(arc)
    chain.reverse()
    arcs.reverse()
    pts = [nodes[0].point]
    for i, j, arc in zip(chain, chain[1:], arcs):
        if arc is not None:
            disk, sweep = arc
            pts.extend(_arc_points(nodes[i].point, sweep, centres[disk], radii[disk],
                                   arc_step))
        pts.append(nodes[j].point)
    return np.asarray(pts, dtype=float)


def _arc_points(p: Vec, sweep: float, c: np.ndarray, r: float, step: float) -> list[Vec]:
    """Interior points of the arc that starts at p and turns by ``sweep`` radians about c."""
    a1 = math.atan2(p[1] - c[1], p[0] - c[0])
    n = max(1, int(abs(sweep) * r / step))
    return [_on_circle(c, r, a1 + sweep * k / n) for k in range(1, n)]
