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
times the largest member's and at most :data:`TIGHT_RADIUS_SLACK_M` above it (legs side by
side, a leg beside a pillar, a capsule beside a disk on its axis). A loose cover — the walls of
a corridor joined through a box, an L-corner (the two sides of a box), the walls of a room —
would swallow the free space between them (and the goal with it); such
groups stay as they are, for the global plan and the recovery to handle (R4).

The group takes its smallest member id, so ℓ keeps its identity while the group's membership
is stable. Obstacles that do not overlap anything are passed through unchanged (the same
object when nothing overlaps: disk worlds that satisfy the paper's separation are untouched).
"""

from __future__ import annotations

import numpy as np

from .geometry import Obstacles, segment_distances, segment_segment_distances

#: Two capsules are merged only if they overlap by more than this [m]: disjoint obstacles with
#: a narrow gap (the paper's reduction scenario: 1 cm) seen through a noisy fit touch now and
#: then, and merging them would toggle ids and shapes from scan to scan.
MERGE_DEPTH_M = 0.05
#: A group is merged only if its covering capsule's radius is at most this many times the
#: largest member radius (1.25: two disks side by side across the axis still merge) ...
TIGHT_RADIUS_RATIO = 1.25
#: ... and exceeds it by at most this [m]: the cover reaches up to its radius minus a
#: member's beyond that member on the far side of the axis, into free space. The two sides of
#: a box meeting at a corner (0.38 m capsules for a unicycle) passed the ratio with a cover
#: 0.08 m wider, tilted along the L's diagonal: at the box's far end it reached 0.16 m past
#: the side into the 0.9 m gap between two boxes, closed it, and the robot stopped BLOCKED.
TIGHT_RADIUS_SLACK_M = 0.05


def merge_overlapping(obstacles: Obstacles) -> Obstacles:
    """``obstacles`` with every connected group of overlapping capsules covered by one."""
    n = len(obstacles)
    if n < 2:
        return obstacles
    pairs = _overlapping_pairs(obstacles)
    if not len(pairs):
        return obstacles
    rho = obstacles.radii
    pair_radii = _covers(*_member_ends(obstacles, pairs))[1]
    tight = pairs[_tight(pair_radii, np.maximum(rho[pairs[:, 0]], rho[pairs[:, 1]]))]
    if not len(tight):
        return obstacles
    centres, radii, ids, half_axes = [], [], [], []
    for members in _groups(n, tight.tolist()):
        cover = _cover(obstacles, members) if len(members) > 1 else None
        if cover is None or not _tight(cover[1], float(rho[members].max())):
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


def _tight(radius: float | np.ndarray, largest: float | np.ndarray) -> bool | np.ndarray:
    """True when a cover's radius is within TIGHT_RADIUS_RATIO and TIGHT_RADIUS_SLACK_M of
    its largest member's radius ``largest`` (element-wise for arrays)."""
    return (radius <= TIGHT_RADIUS_RATIO * largest) & (radius <= largest + TIGHT_RADIUS_SLACK_M)


def _overlapping_pairs(obstacles: Obstacles, depth: float = MERGE_DEPTH_M) -> np.ndarray:
    """(i, j) rows, i < j, whose capsules overlap by more than ``depth``:
    dist(S_i, S_j) < ρ_i + ρ_j − depth.

    The bounding disks pick the candidates; their segment distances are one vector call."""
    c, h, r = obstacles.centres, obstacles.half_axes, obstacles.radii
    reach = np.hypot(h[:, 0], h[:, 1]) + r
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    i, j = np.nonzero(np.triu(d < reach[:, None] + reach[None, :], k=1))   # bounding disks
    if not len(i):
        return np.zeros((0, 2), dtype=int)
    a, b = obstacles.segment_starts, obstacles.segment_ends
    overlap = segment_segment_distances(a[i], b[i], a[j], b[j]) < r[i] + r[j] - depth
    return np.column_stack((i[overlap], j[overlap]))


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
    ends, radii = _member_ends(obstacles, np.array([members]))
    centres, cover_radii, half_axes = _covers(ends, radii)
    return centres[0], float(cover_radii[0]), half_axes[0]


def _member_ends(obstacles: Obstacles, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row of member indices (k, m): the end points of its members, all start points
    first (k, 2m, 2), and the radius of the capsule each end point belongs to (k, 2m)."""
    ends = np.concatenate([obstacles.segment_starts[groups], obstacles.segment_ends[groups]],
                          axis=1)
    radii = np.concatenate([obstacles.radii[groups], obstacles.radii[groups]], axis=1)
    return ends, radii


def _covers(ends: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (k, 2), radii (k,) and half axes (k, 2) of the covering capsules of k groups
    given as their end points (k, n, 2) and those points' capsule radii (k, n)."""
    gaps = ends[:, :, None, :] - ends[:, None, :, :]
    far = np.einsum('gijk,gijk->gij', gaps, gaps).reshape(len(ends), -1)
    i, j = np.unravel_index(far.argmax(axis=1), gaps.shape[1:3])   # two farthest end points
    rows = np.arange(len(ends))
    axis = ends[rows, i] - ends[rows, j]
    norm = np.hypot(axis[:, 0], axis[:, 1])[:, None]
    u = np.where(norm > 0.0, axis / np.where(norm > 0.0, norm, 1.0), [1.0, 0.0])
    origin = ends.mean(axis=1)
    rel = ends - origin[:, None, :]
    along = np.matmul(rel, u[:, :, None])[:, :, 0]
    normal = np.column_stack((-u[:, 1], u[:, 0]))
    across = np.abs(np.matmul(rel, normal[:, :, None])[:, :, 0])
    lo, hi = along.min(axis=1), along.max(axis=1)
    centres = origin + (0.5 * (lo + hi))[:, None] * u
    return centres, (across + radii).max(axis=1), (0.5 * (hi - lo))[:, None] * u


def nearest_of_overlapping(obstacles: Obstacles, x: tuple[float, float],
                           reach: float) -> Obstacles:
    """``obstacles`` with every group of capsules that still overlap (a loose group that
    :func:`merge_overlapping` left as it was) represented by its member nearest to x.

    Two overlapping capsules are detected together at every c, so the jump D1b can never
    separate them and the automaton would stop BLOCKED wherever both are within c_min —
    for a box standing against a wall, all along the box. Within such a group only the
    nearest member, dist(x, Ō_k) = dist(x, S_k) − ρ_k least, is given to the automaton; the
    others are no nearer than it, and the step guard (|u|Δt ≤ β·d̃_q ≤ β·dist(x, Ō_k)) keeps
    one step from entering them, so the next tick's nearest takes over (D1a) before x could
    reach any member. The nearest keeps its own id. Only capsules within ``reach`` of x
    (dist(x, Ō_k) ≤ c0 + ε, the reset band of a capsule without extra margin) are grouped:
    counting the extra margins c0_k − c0 = L_k·max(0, cos 2φ_k) too dropped the walls of a
    room's doorway while the robot was still far from them (measured: tb_rooms_door_12_on
    went from 10/10 reached to 0/10, stuck). The others, and capsules that overlap nothing,
    pass unchanged (the same object when nothing is to drop: disk worlds that meet the
    paper's separation, eq. 3–4, are untouched).
    """
    if len(obstacles) < 2:
        return obstacles
    a, b, r = obstacles.segment_starts, obstacles.segment_ends, obstacles.radii
    clearance = segment_distances(x, a, b) - r
    h = obstacles.half_axes
    near = np.flatnonzero(clearance <= reach)
    if len(near) < 2:
        return obstacles
    pairs = _overlapping_pairs(Obstacles(obstacles.centres[near], r[near],
                                         tuple(obstacles.ids[k] for k in near), h[near]), 0.0)
    if not len(pairs):
        return obstacles
    drop = set()
    for members in _groups(len(near), pairs.tolist()):
        if len(members) > 1:
            best = min(members, key=lambda k: clearance[near[k]])
            drop.update(int(near[k]) for k in members if k != best)
    keep = [k for k in range(len(obstacles)) if k not in drop]
    return Obstacles(obstacles.centres[keep], r[keep], tuple(obstacles.ids[k] for k in keep),
                     obstacles.half_axes[keep])
