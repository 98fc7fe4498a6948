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

import functools

import numpy as np

from .geometry import Obstacles, point_gap, segment_gap, segment_segment_distances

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
#: The index pairs i < j of up to this many obstacles are kept per count (:func:`_upper_pairs`).
KEPT_PAIR_COUNT = 128
_X_AXIS = np.array([1.0, 0.0])              # the axis of a cover of coincident end points
_QUARTER_TURN = np.array([-1.0, 1.0])       # (x, y) → (−x, y): with a swap, a +90° turn
#: Up to this many obstacles the overlap candidates are found in Python floats (at most 120
#: pairs): below it numpy's per-call cost exceeds the arithmetic.
SCALAR_PAIR_COUNT = 16


def merge_overlapping(obstacles: Obstacles) -> Obstacles:
    """``obstacles`` with every connected group of overlapping capsules covered by one."""
    n = len(obstacles)
    if n < 2:
        return obstacles
    pairs = _overlapping_pairs(obstacles)
    if not len(pairs):
        return obstacles
    rho = obstacles.radii
    pair_covers = _covers(*_member_ends(obstacles, pairs))
    is_tight = _tight(pair_covers[1], np.maximum(rho[pairs[:, 0]], rho[pairs[:, 1]]))
    tight = pairs[is_tight]
    if not len(tight):
        return obstacles
    # a group of two members is one tight pair: its cover is that pair's
    kept = {(i, j): (pair_covers[0][k], float(pair_covers[1][k]), pair_covers[2][k])
            for k, (i, j) in zip(np.flatnonzero(is_tight).tolist(), tight.tolist())}
    rows, covers = [], []               # output rows: an input row, or n + a cover's index
    for members in _groups(n, tight.tolist()):
        cover = (kept[tuple(members)] if len(members) == 2
                 else _cover(obstacles, members) if len(members) > 1 else None)
        if cover is None or not _tight(cover[1], float(rho[members].max())):
            rows.extend(members)
            continue
        rows.append(n + len(covers))
        covers.append((*cover, min(obstacles.ids[k] for k in members)))
    centres, radii, half_axes = obstacles.centres, rho, obstacles.half_axes
    ids = obstacles.ids + tuple(cover[3] for cover in covers)
    if covers:
        centres = np.vstack((centres, [cover[0] for cover in covers]))
        radii = np.concatenate((radii, [cover[1] for cover in covers]))
        half_axes = np.vstack((half_axes, [cover[2] for cover in covers]))
    return _derived(obstacles, centres[rows], radii[rows], tuple(ids[k] for k in rows),
                    half_axes[rows])


def _tight(radius: float | np.ndarray, largest: float | np.ndarray) -> bool | np.ndarray:
    """True when a cover's radius is within TIGHT_RADIUS_RATIO and TIGHT_RADIUS_SLACK_M of
    its largest member's radius ``largest`` (element-wise for arrays)."""
    return (radius <= TIGHT_RADIUS_RATIO * largest) & (radius <= largest + TIGHT_RADIUS_SLACK_M)


def _overlapping_pairs(obstacles: Obstacles, depth: float = MERGE_DEPTH_M) -> np.ndarray:
    """(i, j) rows, i < j (row-major), whose capsules overlap by more than ``depth``:
    dist(S_i, S_j) < ρ_i + ρ_j − depth.

    The bounding disks pick the candidates among the n(n − 1)/2 pairs i < j and their segment
    distances are computed once per obstacles object (:func:`_candidate_gaps`), so the merge
    (depth MERGE_DEPTH_M) and the nearest rule (depth 0) share them."""
    i, j, gap = obstacles.memo('candidate_gaps', _candidate_gaps)
    if isinstance(gap, list):
        radii = obstacles.radii.tolist()
        pairs = [(a, b) for a, b, g in zip(i, j, gap) if g < radii[a] + radii[b] - depth]
        return np.array(pairs, dtype=int).reshape(-1, 2)
    r = obstacles.radii
    overlap = gap < r[i] + r[j] - depth
    return np.stack((i[overlap], j[overlap]), axis=1)


def _candidate_gaps(obstacles: Obstacles) -> tuple:
    """The pairs i < j whose bounding disks (radius |h| + ρ) overlap, as rows i, columns j,
    and their segment distances dist(S_i, S_j): lists in Python floats up to
    SCALAR_PAIR_COUNT obstacles (numpy's per-call cost exceeds the arithmetic there; the same
    arithmetic, so the same values), numpy arrays beyond."""
    if len(obstacles) <= SCALAR_PAIR_COUNT:
        return _scalar_candidate_gaps(obstacles)
    c, h, r = obstacles.centres, obstacles.half_axes, obstacles.radii
    i, j = _upper_pairs(len(r))
    reach = np.hypot(h[:, 0], h[:, 1]) + r
    d = np.hypot(c[i, 0] - c[j, 0], c[i, 1] - c[j, 1])
    candidate = d < reach[i] + reach[j]                                  # bounding disks
    i, j = i[candidate], j[candidate]
    if not len(i):
        return i, j, np.zeros(0)
    a, b = obstacles.segment_starts, obstacles.segment_ends
    return i, j, segment_segment_distances(a[i], b[i], a[j], b[j])


def _scalar_candidate_gaps(obstacles: Obstacles) -> tuple[list[int], list[int], list[float]]:
    """:func:`_candidate_gaps` in Python floats (abs of a complex is np.hypot's C hypot)."""
    centres, radii = obstacles.centres.tolist(), obstacles.radii.tolist()
    starts, ends = obstacles.segment_starts.tolist(), obstacles.segment_ends.tolist()
    halves = obstacles.half_axes.tolist()
    reach = [abs(complex(hx, hy)) + r for (hx, hy), r in zip(halves, radii)]
    rows, cols, gaps = [], [], []
    for i, (ci, ri) in enumerate(zip(centres, reach)):
        for j in range(i + 1, len(radii)):
            if abs(complex(ci[0] - centres[j][0], ci[1] - centres[j][1])) < ri + reach[j]:
                rows.append(i)
                cols.append(j)
                gaps.append(segment_gap(starts[i], ends[i], starts[j], ends[j]))
    return rows, cols, gaps


def _upper_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the pairs i < j of n items, row-major (np.triu_indices);
    kept per n up to :data:`KEPT_PAIR_COUNT` items (counts repeat from scan to scan)."""
    return _kept_upper_pairs(n) if n <= KEPT_PAIR_COUNT else np.triu_indices(n, k=1)


@functools.lru_cache(maxsize=KEPT_PAIR_COUNT)
def _kept_upper_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_upper_pairs`, read-only and memoised (at most KEPT_PAIR_COUNT entries of at
    most KEPT_PAIR_COUNT² / 2 pairs each)."""
    i, j = np.triu_indices(n, k=1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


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
    positive = norm > 0.0
    u = np.where(positive, axis / np.where(positive, norm, 1.0), _X_AXIS)
    origin = np.add.reduce(ends, axis=1) / ends.shape[1]          # the mean, as ndarray.mean
    rel = ends - origin[:, None, :]
    along = np.matmul(rel, u[:, :, None])[:, :, 0]
    normal = u[:, ::-1] * _QUARTER_TURN                          # (−u_y, u_x)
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

    Work per tick: the pairs that touch at all (depth 0) are found once per ``obstacles``
    object and kept with it (:meth:`~.geometry.Obstacles.memo`: the pipeline hands every tick
    between two scans the same object); a tick then computes one clearance per obstacle and
    filters those pairs, and returns at once when there are none.
    """
    if len(obstacles) < 2:
        return obstacles
    pairs = obstacles.memo('touching_pairs', _touching_pairs)
    if not pairs:
        return obstacles
    clearance = _clearances(obstacles, x)
    pairs = [(i, j) for i, j in pairs if clearance[i] <= reach and clearance[j] <= reach]
    if not pairs:
        return obstacles
    drop = set()
    for members in _linked(pairs):
        best = min(members, key=lambda k: clearance[k])
        drop.update(k for k in members if k != best)
    keep = [k for k in range(len(obstacles)) if k not in drop]
    return _derived(obstacles, obstacles.centres[keep], obstacles.radii[keep],
                    tuple(obstacles.ids[k] for k in keep), obstacles.half_axes[keep])


def _touching_pairs(obstacles: Obstacles) -> list[tuple[int, int]]:
    """The overlapping pairs of :func:`nearest_of_overlapping` (depth 0): computed once per
    obstacles object, so once per scan however many ticks use it."""
    return [(i, j) for i, j in _overlapping_pairs(obstacles, 0.0).tolist()]


def _clearances(obstacles: Obstacles, x: tuple[float, float]) -> list[float]:
    """dist(x, Ō_k) = dist(x, S_k) − ρ_k of every obstacle, in Python floats for a few."""
    if len(obstacles) > SCALAR_PAIR_COUNT:
        return (obstacles.surface_distances(x) - obstacles.radii).tolist()
    radii = obstacles.radii.tolist()
    if not obstacles.has_segments():           # disks: np.hypot is the C hypot, as abs()
        return [abs(complex(x[0] - cx, x[1] - cy)) - r
                for (cx, cy), r in zip(obstacles.centres.tolist(), radii)]
    starts, ends = obstacles.segment_starts.tolist(), obstacles.segment_ends.tolist()
    return [point_gap(x, a, b) - r for a, b, r in zip(starts, ends, radii)]


def _linked(pairs: list[tuple[int, int]]) -> list[list[int]]:
    """The connected groups (two or more members, each sorted) of the graph with edges
    ``pairs``, in order of first member: :func:`_groups` over the nodes the edges touch."""
    nodes = sorted({k for pair in pairs for k in pair})
    index = {k: n for n, k in enumerate(nodes)}
    groups = _groups(len(nodes), [(index[i], index[j]) for i, j in pairs])
    return [[nodes[n] for n in members] for members in groups if len(members) > 1]


def _derived(source: Obstacles, centres: np.ndarray, radii: np.ndarray, ids: tuple[int, ...],
             half_axes: np.ndarray) -> Obstacles:
    """Obstacles made of ``source``'s capsules (a subset, or covers of its groups): valid by
    construction (float arrays, unique ids), so unchecked when ``source`` is finite."""
    if source.is_finite():
        return Obstacles.trusted(centres, radii, ids, half_axes)
    return Obstacles(centres, radii, ids, half_axes)
