"""Obstacles that overlap once inflated are one obstacle (REAL_WORLD R2, "Separation").

The hybrid law needs its obstacles pairwise separated (paper eq. 3–4): two detected at once
are told apart by shrinking the detection margin c (jump D1b), which can never separate two
inflated obstacles that *overlap* — the automaton stops BLOCKED for good. A real scene has such
pairs: two table legs 0.6 m apart become overlapping disks once grown by the robot radius, the
margin and a unicycle's look-ahead, and a box beside a wall overlaps the wall. They are one
obstacle for the robot (it cannot pass between them anyway), so every connected group of
overlapping capsules is replaced by one capsule that covers the group:

* the segment lies on the group's principal axis (the direction between its two farthest end
  points) and spans the projections of every member's end points;
* its radius is the largest ``dist(end point, axis) + ρ_i`` over the members: a member capsule
  [a, b] ⊕ ρ·B̄ lies within max(dist(a, S), dist(b, S)) + ρ of S (distance to a segment is
  convex along [a, b]), and a, b project inside S, so the cover holds exactly.

A group is merged only when its cover is *tight*: radius at most :data:`TIGHT_RADIUS_RATIO`
times the largest member's (legs side by side, a leg beside a pillar, a capsule beside a disk
on its axis). A loose cover — the walls of a corridor joined through a box, an L-corner, the
walls of a room — would swallow the free space between them (and the goal with it); such
groups stay as they are, for the global plan and the recovery to handle (R4).

The group takes its smallest member id, so ℓ keeps its identity while the group's membership
is stable. Obstacles that do not overlap anything are passed through unchanged (the same
object when nothing overlaps: disk worlds that satisfy the paper's separation are untouched).
"""

from __future__ import annotations

import numpy as np

from .geometry import Obstacles, segment_segment_distances

#: Two capsules are merged only if they overlap by more than this [m]: disjoint obstacles with
#: a narrow gap (the paper's reduction scenario: 1 cm) seen through a noisy fit touch now and
#: then, and merging them would toggle ids and shapes from scan to scan.
MERGE_DEPTH_M = 0.05
#: A group is merged only if its covering capsule's radius is at most this many times the
#: largest member radius (1.25: two disks side by side across the axis still merge).
TIGHT_RADIUS_RATIO = 1.25


def merge_overlapping(obstacles: Obstacles) -> Obstacles:
    """``obstacles`` with every connected group of overlapping capsules covered by one."""
    n = len(obstacles)
    if n < 2:
        return obstacles
    pairs = _overlapping_pairs(obstacles)
    if not pairs:
        return obstacles
    tight = [(i, j) for i, j in pairs if _tight(obstacles, [i, j], _cover(obstacles, [i, j]))]
    if not tight:
        return obstacles
    centres, radii, ids, half_axes = [], [], [], []
    for members in _groups(n, tight):
        cover = _cover(obstacles, members) if len(members) > 1 else None
        if cover is None or not _tight(obstacles, members, cover):
            for k in members:
                centres.append(obstacles.centres[k])
                radii.append(obstacles.radii[k])
                half_axes.append(obstacles.half_axes[k])
                ids.append(obstacles.ids[k])
            continue
        centres.append(cover[0])
        radii.append(cover[1])
        half_axes.append(cover[2])
        ids.append(min(obstacles.ids[k] for k in members))
    return Obstacles(np.array(centres), np.array(radii), tuple(ids), np.array(half_axes))


def _tight(obstacles: Obstacles, members: list[int], cover: tuple) -> bool:
    """True when the cover's radius is within TIGHT_RADIUS_RATIO of the largest member's."""
    return cover[1] <= TIGHT_RADIUS_RATIO * float(obstacles.radii[members].max())


def _overlapping_pairs(obstacles: Obstacles) -> list[tuple[int, int]]:
    """(i, j), i < j, whose capsules overlap: dist(S_i, S_j) < ρ_i + ρ_j − MERGE_DEPTH_M."""
    c, h, r = obstacles.centres, obstacles.half_axes, obstacles.radii
    reach = np.hypot(h[:, 0], h[:, 1]) + r
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    i, j = np.nonzero(np.triu(d < reach[:, None] + reach[None, :], k=1))   # bounding disks
    a, b = obstacles.segment_starts, obstacles.segment_ends
    return [(int(p), int(q)) for p, q in zip(i, j)
            if segment_segment_distances(a[p], b[p], a[q:q + 1], b[q:q + 1])[0]
            < r[p] + r[q] - MERGE_DEPTH_M]


def _groups(n: int, pairs: list[tuple[int, int]]) -> list[list[int]]:
    """Connected components of the overlap graph (union–find), in order of first member."""
    parent = list(range(n))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for i, j in pairs:
        parent[root(i)] = root(j)
    groups: dict[int, list[int]] = {}
    for k in range(n):
        groups.setdefault(root(k), []).append(k)
    return list(groups.values())


def _cover(obstacles: Obstacles, members: list[int]) -> tuple[np.ndarray, float, np.ndarray]:
    """Centre, radius and half axis of the capsule covering ``members`` (module docstring)."""
    ends = np.vstack([obstacles.segment_starts[members], obstacles.segment_ends[members]])
    radii = np.concatenate([obstacles.radii[members], obstacles.radii[members]])
    gaps = ends[:, None, :] - ends[None, :, :]
    far = np.einsum('ijk,ijk->ij', gaps, gaps)
    i, j = np.unravel_index(int(far.argmax()), far.shape)
    axis = ends[i] - ends[j]
    norm = float(np.hypot(*axis))
    u = axis / norm if norm > 0.0 else np.array([1.0, 0.0])
    origin = ends.mean(axis=0)
    along = (ends - origin) @ u
    across = np.abs((ends - origin) @ np.array([-u[1], u[0]]))
    lo, hi = float(along.min()), float(along.max())
    centre = origin + 0.5 * (lo + hi) * u
    return centre, float((across + radii).max()), 0.5 * (hi - lo) * u
