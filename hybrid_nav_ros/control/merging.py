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

import math

import numpy as np

from ..compiled import kernel
from .geometry import Obstacles, overlapping_pairs, segment_gap, surface_gaps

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
    """``obstacles`` with every connected group of overlapping capsules covered by one.

    One compiled pass (:func:`_merged`) finds the pairs that touch at all (depth 0) and the
    groups among them; what it returns (``obstacles`` itself when nothing merges) keeps its
    touching pairs (:func:`touching_pairs`) for :func:`nearest_of_overlapping`.
    """
    if len(obstacles) < 2:
        return obstacles
    touching, centres, radii, half_axes, ids, merged_touching = _merged(
        obstacles.centres, obstacles.half_axes, obstacles.radii,
        np.array(obstacles.ids, dtype=np.int64))
    if centres is None:
        obstacles.memo(TOUCHING_PAIRS, lambda _: touching)
        return obstacles
    merged = _derived(obstacles, centres, radii, tuple(ids.tolist()), half_axes)
    merged.memo(TOUCHING_PAIRS, lambda _: merged_touching)
    return merged


@kernel
def _merged(centres: np.ndarray, half_axes: np.ndarray, radii: np.ndarray, ids: np.ndarray
            ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None,
                       np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """When nothing merges, the touching pairs (depth 0) of the capsules and five None (no
    array to hand back); else None and the rows of :func:`merge_overlapping`: centres, radii,
    half axes, ids and the touching pairs of those rows.

    The pairs that overlap by more than MERGE_DEPTH_M and are tight (their two-member cover
    is tight) are the edges of the groups (union–find); the groups come in order of first
    member, each as the cover of its members (sorted) when that is tight, with the smallest
    member id, else as its members' rows.
    """
    n = len(radii)
    touching = overlapping_pairs(centres, half_axes, radii, 0.0)
    pairs = _deep_pairs(centres, half_axes, radii, touching, MERGE_DEPTH_M)
    pair_radii = _covers(centres, half_axes, radii, pairs)[1]
    parent = np.arange(n)
    tight = False
    for p in range(len(pairs)):
        i, j = pairs[p, 0], pairs[p, 1]
        if _tight(pair_radii[p], max(radii[i], radii[j])):
            tight = True
            parent[union_root(parent, i)] = union_root(parent, j)
    if not tight:
        return touching, None, None, None, None, None
    roots = np.empty(n, dtype=np.int64)
    for k in range(n):
        roots[k] = union_root(parent, k)
    out_centres, out_radii, out_half_axes = np.empty((n, 2)), np.empty(n), np.empty((n, 2))
    out_ids, placed = np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.bool_)
    rows = 0
    for first in range(n):
        if placed[first]:
            continue
        size = 0
        for k in range(first, n):
            if roots[k] == roots[first]:
                size += 1
        members = np.empty((1, size), dtype=np.int64)         # sorted, from ``first``
        m, largest, smallest_id = 0, radii[first], ids[first]
        for k in range(first, n):
            if roots[k] == roots[first]:
                members[0, m] = k
                placed[k] = True
                m += 1
                largest, smallest_id = max(largest, radii[k]), min(smallest_id, ids[k])
        if size > 1:
            centre, radius, half_axis = _covers(centres, half_axes, radii, members)
            if _tight(radius[0], largest):
                out_centres[rows, 0], out_centres[rows, 1] = centre[0, 0], centre[0, 1]
                out_half_axes[rows, 0], out_half_axes[rows, 1] = half_axis[0, 0], half_axis[0, 1]
                out_radii[rows], out_ids[rows] = radius[0], smallest_id
                rows += 1
                continue
        for m in range(size):
            k = members[0, m]
            out_centres[rows, 0], out_centres[rows, 1] = centres[k, 0], centres[k, 1]
            out_half_axes[rows, 0], out_half_axes[rows, 1] = half_axes[k, 0], half_axes[k, 1]
            out_radii[rows], out_ids[rows] = radii[k], ids[k]
            rows += 1
    out_centres, out_radii, out_half_axes = out_centres[:rows], out_radii[:rows], \
        out_half_axes[:rows]
    return (None, out_centres, out_radii, out_half_axes, out_ids[:rows],
            overlapping_pairs(out_centres, out_half_axes, out_radii, 0.0))


@kernel
def _deep_pairs(centres: np.ndarray, half_axes: np.ndarray, radii: np.ndarray,
                pairs: np.ndarray, depth: float) -> np.ndarray:
    """The rows of ``pairs`` whose capsules overlap by more than ``depth``: dist(S_i, S_j)
    < ρ_i + ρ_j − depth, in the arithmetic of :func:`.geometry.overlapping_pairs` (so the
    touching pairs filtered here are the pairs it finds at ``depth``)."""
    out = np.empty_like(pairs)
    k = 0
    for p in range(len(pairs)):
        i, j = pairs[p, 0], pairs[p, 1]
        ox, oy, hx, hy = centres[i, 0], centres[i, 1], half_axes[i, 0], half_axes[i, 1]
        cx, cy, gx, gy = centres[j, 0], centres[j, 1], half_axes[j, 0], half_axes[j, 1]
        gap = segment_gap(ox - hx, oy - hy, ox + hx, oy + hy, cx - gx, cy - gy, cx + gx, cy + gy)
        if gap < radii[i] + radii[j] - depth:
            out[k, 0], out[k, 1] = i, j
            k += 1
    return out[:k]


@kernel
def union_root(parent: np.ndarray, k: int) -> int:
    """The root of k in the union–find forest ``parent`` (path halving)."""
    while parent[k] != k:
        parent[k] = parent[parent[k]]
        k = parent[k]
    return k


@kernel
def _tight(radius: float, largest: float) -> bool:
    """True when a cover's radius is within TIGHT_RADIUS_RATIO and TIGHT_RADIUS_SLACK_M of
    its largest member's radius ``largest``."""
    return radius <= TIGHT_RADIUS_RATIO * largest and radius <= largest + TIGHT_RADIUS_SLACK_M


def _overlapping_pairs(obstacles: Obstacles, depth: float = MERGE_DEPTH_M) -> np.ndarray:
    """(i, j) rows, i < j (row-major), whose capsules overlap by more than ``depth``:
    dist(S_i, S_j) < ρ_i + ρ_j − depth (:func:`.geometry.overlapping_pairs`)."""
    return overlapping_pairs(obstacles.centres, obstacles.half_axes, obstacles.radii, depth)


@kernel
def _covers(centres: np.ndarray, half_axes: np.ndarray, radii: np.ndarray,
            groups: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (k, 2), radii (k,) and half axes (k, 2) of the capsules covering k groups of
    m members each (rows of ``groups``), one compiled pass per group (module docstring).

    A group's end points are all its members' start points o − h, then their end points
    o + h; the axis
    runs between the first pair of them (row-major) at the largest distance, +x if they all
    coincide; the segment spans their projections on it about their mean, and the radius is
    the largest distance from the axis plus the radius of the capsule the point belongs to.
    """
    k, m = groups.shape
    count = 2 * m
    out_centres, out_radii, out_half_axes = np.empty((k, 2)), np.empty(k), np.empty((k, 2))
    px, py, pr = np.empty(count), np.empty(count), np.empty(count)
    for g in range(k):
        for p in range(m):
            s = groups[g, p]
            ox, oy, hx, hy = centres[s, 0], centres[s, 1], half_axes[s, 0], half_axes[s, 1]
            px[p], py[p], px[p + m], py[p + m] = ox - hx, oy - hy, ox + hx, oy + hy
            pr[p] = pr[p + m] = radii[s]
        far, fi, fj = -1.0, 0, 0                        # the two farthest end points
        for i in range(count):
            for j in range(count):
                dx, dy = px[i] - px[j], py[i] - py[j]
                if dx * dx + dy * dy > far:
                    far, fi, fj = dx * dx + dy * dy, i, j
        ax, ay = px[fi] - px[fj], py[fi] - py[fj]
        norm = math.hypot(ax, ay)
        ux, uy = (ax / norm, ay / norm) if norm > 0.0 else (1.0, 0.0)
        ox, oy = 0.0, 0.0
        for p in range(count):
            ox, oy = ox + px[p], oy + py[p]
        ox, oy = ox / count, oy / count                 # the mean
        lo, hi, radius = math.inf, -math.inf, -math.inf
        for p in range(count):
            rx, ry = px[p] - ox, py[p] - oy
            along, across = rx * ux + ry * uy, abs(rx * -uy + ry * ux)
            lo, hi, radius = min(lo, along), max(hi, along), max(radius, across + pr[p])
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        out_centres[g, 0], out_centres[g, 1] = ox + mid * ux, oy + mid * uy
        out_radii[g] = radius
        out_half_axes[g, 0], out_half_axes[g, 1] = half * ux, half * uy
    return out_centres, out_radii, out_half_axes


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

    Work per tick: the pairs that touch at all (depth 0) are found once per ``obstacles``
    object and kept with it (:meth:`~.geometry.Obstacles.memo`: the pipeline hands every tick
    between two scans the same object), so a tick returns at once when there are none; else
    one compiled pass computes one clearance per obstacle (as :func:`.geometry.surface_gaps`),
    filters those pairs and picks each group's nearest (:func:`_nearest_members`).
    """
    if len(obstacles) < 2:
        return obstacles
    pairs = touching_pairs(obstacles)
    if not len(pairs):
        return obstacles
    keep = _nearest_members(float(x[0]), float(x[1]), obstacles.centres, obstacles.half_axes,
                            obstacles.radii, pairs, reach)
    if len(keep) == len(obstacles):
        return obstacles
    return _derived(obstacles, obstacles.centres[keep], obstacles.radii[keep],
                    tuple(obstacles.ids[k] for k in keep.tolist()), obstacles.half_axes[keep])


#: The key of the touching pairs kept with an Obstacles object (:meth:`.geometry.Obstacles.memo`).
TOUCHING_PAIRS = 'touching_pairs'


def touching_pairs(obstacles: Obstacles) -> np.ndarray:
    """The pairs of capsules that overlap at all (depth 0), computed once per obstacles object
    and kept with it, so once per scan however many ticks and stages use it (a merged result
    of :func:`merge_overlapping` comes with its own)."""
    return obstacles.memo(TOUCHING_PAIRS, lambda o: _overlapping_pairs(o, 0.0))


@kernel
def _nearest_members(x: float, y: float, centres: np.ndarray, half_axes: np.ndarray,
                     radii: np.ndarray, pairs: np.ndarray, reach: float) -> np.ndarray:
    """The rows :func:`nearest_of_overlapping` keeps, ascending: the touching ``pairs`` whose
    members both have a clearance dist(x, Ō_k) = dist(x, S_k) − ρ_k ≤ ``reach`` link groups
    (union–find), and of each group only the member of least clearance stays (the first by
    row among equals); one compiled pass."""
    n = len(radii)
    clearance = surface_gaps(x, y, centres, half_axes) - radii
    parent = np.arange(n)
    for p in range(len(pairs)):
        i, j = pairs[p, 0], pairs[p, 1]
        if clearance[i] <= reach and clearance[j] <= reach:
            parent[union_root(parent, i)] = union_root(parent, j)
    best = np.empty(n, dtype=np.int64)              # per root: its member of least clearance
    for k in range(n):
        best[k] = -1
    for k in range(n):
        r = union_root(parent, k)
        if best[r] < 0 or clearance[k] < clearance[best[r]]:
            best[r] = k
    kept = np.empty(n, dtype=np.int64)
    count = 0
    for k in range(n):
        if best[union_root(parent, k)] == k:
            kept[count] = k
            count += 1
    return kept[:count]


def _derived(source: Obstacles, centres: np.ndarray, radii: np.ndarray, ids: tuple[int, ...],
             half_axes: np.ndarray) -> Obstacles:
    """Obstacles made of ``source``'s capsules (a subset, or covers of its groups): valid by
    construction (float arrays, unique ids), so unchecked when ``source`` is finite."""
    if source.is_finite():
        return Obstacles.trusted(centres, radii, ids, half_axes)
    return Obstacles(centres, radii, ids, half_axes)
