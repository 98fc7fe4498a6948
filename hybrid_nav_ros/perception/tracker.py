"""Obstacle tracking across scans: stable ids and filtered velocities for capsules.

The automaton keys its frozen frame ℓ on an obstacle id (controller.md §5.2 "Obstacle
identity"), so a detection must keep its id from one scan to the next while the obstacle stays
in view; moving obstacles (REAL_WORLD R3, R5) also need a velocity estimate.

Association is by the distance between shapes: for capsules (S_t, ρ_t) and (S_d, ρ_d),
``dist(S_t, S_d) + 2·gate·|sin Δθ|`` (Δθ the angle between the segments' directions; only when
both have a length), so a wall seen over a growing or shrinking extent keeps its id (its
pieces overlap) while the two sides of a box, which touch at the corner, do not swap. For
disks it is the centre distance, as controller.md §5.2. Work is bounded: at most ``max_detections``
detections per update (the nearest to the robot), so at most (max_missed_scans + 2) times that
many live tracks, and candidate pairs come from a sort-and-sweep on x (spatial gating) instead
of all pairs, with Python scalars only below :data:`PYTHON_PAIRS` pairs.

Velocity: an alpha-beta filter on each track's centre (α = ``track_gain``, β =
``velocity_gain``), given the update times. A segment's centre moves along its axis whenever
its visible extent changes, so for segments only the velocity normal to the axis is estimated
(the along-axis component is not observable from one line); a segment's shape is the latest
detection (walls are long and precise; lagging their extent would shorten them).

A disk's velocity is that of its near surface, not of its fitted centre. A circle fitted to the
arc the lidar sees is pinned by that arc: its centre lies at the near surface point plus r·û (û
the unit line of sight from the robot to the centre), so a change Δr of the fitted radius alone
moves the centre by Δr·û, with nothing moving. That happens whenever the returns a fit gets
change: two touching pillars whose common tile shifts as the robot moves (the fit of the
nearer one took 2–6 cm of the other's arc, r 0.30–0.36 m tick by tick, centre jumping 4 cm
along û: read as 0.12–0.16 m/s, the disk grew as "moving", merged with its neighbour and the
stored ℓ flipped every tick between the two), a jamb end seen at a grazing angle. The
velocity innovation is therefore the centre's innovation minus Δr·û (Δr against the track's
radius): a rigid disk that moves keeps its radius, so its motion is kept whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .scan import ScanParams
from .lidar_fit import segment_gap
from ..control.geometry import Obstacles
from ..errors import HybridNavError

#: Below this many track × detection pairs the tracker pairs them in Python scalars (cheaper
#: than numpy's per-call overhead for a handful of shapes); beyond, a numpy sort-and-sweep.
PYTHON_PAIRS = 150
#: Rounding slack [m] of the lower bound that skips far capsule pairs (:meth:`_associate`).
PRUNE_SLACK_M = 1e-9


#: Time constant of the velocity estimate [s]: at most dt/VELOCITY_TIME_S of an innovation
#: goes into the velocity, so a 100 Hz scan does not read 1 cm of fit jitter as 1 m/s (which
#: grew static disks as "moving" and closed a 10 cm gap); a walker's speed still settles
#: within about a second.
VELOCITY_TIME_S = 0.5


@dataclass(slots=True)
class _Track:
    """One tracked obstacle: fixed id, filtered capsule, velocity, update time, misses."""

    id: int
    centre: complex
    half_axis: complex
    radius: float
    velocity: complex = 0j
    t: float | None = None
    missed: int = 0


class ObstacleTracker:
    """Stable integer ids and velocities for capsule detections across scans.

    Each :meth:`update` associates detections with tracks by greedy global nearest neighbour
    (closest pair of shapes first, module docstring) within ``params.association_radius(b_o)``;
    a matched track is filtered toward the detection; an unmatched detection opens a track
    with a new id (ids are never reused); a track unmatched for more than ``max_missed_scans``
    updates is dropped, and until then it is still reported at its last shape (an obstacle
    hidden for a few scans keeps its id and is not forgotten). Centres alone (a ``PoseArray``)
    are disks of the given radius.

    :meth:`velocities` gives the filtered velocity [m/s, odom] of each obstacle of the latest
    :meth:`obstacles`/:meth:`update` result, row for row (zero without update times).
    :attr:`pairs_evaluated` counts the shape distances of the latest update (the work bound).
    Call :meth:`update` only with usable detections (skip it after a failed scan).
    """

    def __init__(self, params: ScanParams | None = None) -> None:
        self.params = params if params is not None else ScanParams()
        self._tracks: list[_Track] = []
        self._next_id = 0
        self.pairs_evaluated = 0
        self.ignored_detections = 0

    def set_params(self, params: ScanParams) -> None:
        """Use new parameters from the next update on; tracks are kept."""
        self.params = params

    def reset(self) -> None:
        """Forget every track; ids keep increasing, so old ids are never handed out again."""
        self._tracks = []

    def update(self, detections: Obstacles | Sequence[Sequence[float]] | np.ndarray,
               radius: float, t: float | None = None,
               origin: Sequence[float] | None = None) -> Obstacles:
        """Associate ``detections`` and return the live tracks, sorted by id.

        ``detections``: :class:`Obstacles` (capsules with their own radii, e.g.
        :attr:`~.scan.ScanResult.obstacles`) or (k, 2) odom centres, disks of ``radius``.
        ``radius`` is also the b_o of the default gate. ``t`` [s] is the detections' time
        (velocities need it; None: no velocity update). ``origin`` is the robot position: when
        more than ``max_detections`` arrive, the nearest to it are kept (without it, the
        first). Raises :class:`HybridNavError` for non-finite input, leaving tracks untouched.
        """
        if not (math.isfinite(radius) and radius > 0.0):
            raise HybridNavError(f'tracker: radius must be finite and > 0, got {radius!r}')
        if t is not None and not math.isfinite(t):
            raise HybridNavError(f'tracker: time must be finite, got {t!r}')
        found = _as_capsules(detections, radius)
        if not found.is_finite():
            raise HybridNavError('tracker: detections must be finite')
        found = self._capped(found, origin)
        params = self.params
        centres = found.centres.view(complex).ravel().tolist()
        halves = found.half_axes.view(complex).ravel().tolist()
        radii = found.radii.tolist()
        matched = self._associate(centres, halves, radii, t,
                                  params.association_radius(radius))
        viewpoint = None if origin is None else complex(float(origin[0]), float(origin[1]))
        live = []
        for row, track in enumerate(self._tracks):
            j = matched.get(row)
            if j is not None:
                self._correct(track, centres[j], halves[j], radii[j], t, viewpoint)
            elif track.missed < params.max_missed_scans:
                track.missed += 1
            else:
                continue                                   # missed too often: dropped
            live.append(track)
        if len(matched) < len(centres):
            used = set(matched.values())
            for j, (c, h, r) in enumerate(zip(centres, halves, radii)):
                if j not in used:
                    live.append(_Track(self._next_id, c, h, r, t=t))
                    self._next_id += 1
        self._tracks = live
        return self.obstacles()

    def obstacles(self, radius: float | None = None) -> Obstacles:
        """The live tracks as :class:`Obstacles`, sorted by id (``radius`` is not used: each
        track has its own; kept for older callers)."""
        tracks = self._tracks
        centres = np.array([t.centre for t in tracks], dtype=complex).view(float).reshape(-1, 2)
        halves = [t.half_axis for t in tracks]
        return Obstacles.trusted(centres, np.array([t.radius for t in tracks], dtype=float),
                                 tuple([t.id for t in tracks]),
                                 np.array(halves, dtype=complex).view(float).reshape(-1, 2)
                                 if any(halves) else None)

    def velocities(self) -> np.ndarray:
        """Filtered velocities (n, 2) [m/s, odom], aligned with :meth:`obstacles`."""
        return np.array([t.velocity for t in self._tracks],
                        dtype=complex).view(float).reshape(-1, 2)

    # -- filtering ---------------------------------------------------------------------------
    def _correct(self, track: _Track, centre: complex, half: complex, radius: float,
                 t: float | None, viewpoint: complex | None = None) -> None:
        """Alpha-beta update of a matched track (module docstring); ``viewpoint`` is the
        robot position (None: a disk's velocity is its centre's)."""
        params = self.params
        dt = _elapsed(track.t, t)
        alpha = params.track_gain
        # β/dt would make the velocity noise grow with the scan rate (σ/dt per update): the
        # gain is capped at dt/VELOCITY_TIME_S, a fixed time constant whatever the rate
        beta = min(params.velocity_gain, dt / VELOCITY_TIME_S) if dt > 0.0 else 0.0
        predicted = track.centre + track.velocity * dt
        innovation = centre - predicted
        if half == 0 and track.half_axis == 0:                     # a disk
            if dt > 0.0:
                motion = innovation - _radius_shift(centre, radius - track.radius, viewpoint)
                track.velocity += (beta / dt) * motion
            track.centre = predicted + alpha * innovation
            track.radius += alpha * (radius - track.radius)
        else:                                                      # a segment (or a switch)
            if (half * track.half_axis.conjugate()).real < 0.0:
                half = -half                                       # keep the end order
            axis = half if half != 0 else track.half_axis
            normal = 1j * axis / abs(axis)
            speed = (track.velocity * normal.conjugate()).real
            if dt > 0.0:
                speed += (beta / dt) * (innovation * normal.conjugate()).real
            track.centre, track.half_axis, track.radius = centre, half, radius
            track.velocity = speed * normal
        track.missed = 0
        if t is not None:
            track.t = t

    # -- association -------------------------------------------------------------------------
    def _capped(self, found: Obstacles, origin: Sequence[float] | None) -> Obstacles:
        """At most ``max_detections`` detections: the nearest to ``origin`` (or the first)."""
        cap = self.params.max_detections
        self.ignored_detections = max(0, len(found) - cap)
        if not self.ignored_detections:
            return found
        if origin is None:
            keep = np.arange(cap)
        else:
            gap = found.distances((float(origin[0]), float(origin[1])))
            keep = np.sort(np.argpartition(gap, cap - 1)[:cap])
        return Obstacles(found.centres[keep], found.radii[keep], (), found.half_axes[keep])

    def _associate(self, centres: list[complex], halves: list[complex], radii: list[float],
                   t: float | None, gate: float) -> dict[int, int]:
        """Track row → detection index, closest pairs first, each side used at most once.

        Tracks are compared at their predicted centre (last centre + velocity × elapsed).
        """
        tracks = self._tracks
        predicted = [tr.centre + tr.velocity * (t - tr.t) if t is not None and tr.t is not None
                     and t > tr.t else tr.centre for tr in tracks]
        track_halves = [tr.half_axis for tr in tracks]
        if len(tracks) * len(centres) <= PYTHON_PAIRS and not any(track_halves) \
                and not any(halves):                   # disks only: centre distances
            self.pairs_evaluated = len(tracks) * len(centres)
            return _greedy([(cost, row, col) for row, p in enumerate(predicted)
                            for col, c in enumerate(centres) if (cost := abs(p - c)) <= gate])
        if len(tracks) * len(centres) <= PYTHON_PAIRS:
            candidates = [(row, col) for row in range(len(tracks))
                          for col in range(len(centres))]
            self.pairs_evaluated = len(candidates)
        else:
            reach = gate + max(max(tr.radius for tr in tracks), max(radii))
            candidates, self.pairs_evaluated = _sweep(predicted, track_halves, centres, halves,
                                                      reach)
        pairs = []
        track_lengths = [abs(h) for h in track_halves]
        lengths = [abs(h) for h in halves]
        for row, col in candidates:
            apart = abs(predicted[row] - centres[col])
            if track_halves[row] or halves[col]:
                if _cost_floor(predicted[row], track_halves[row], track_lengths[row],
                               tracks[row].radius, centres[col], halves[col], lengths[col],
                               radii[col], apart, gate) > gate + PRUNE_SLACK_M:
                    continue                               # cannot match: skip the distance
                cost = _shape_distance(predicted[row], track_halves[row], tracks[row].radius,
                                       centres[col], halves[col], radii[col], gate)
            else:                                          # two disks (the usual case)
                cost = apart
            if cost <= gate:
                pairs.append((cost, row, col))
        return _greedy(pairs)


def _radius_shift(centre: complex, growth: float, viewpoint: complex | None) -> complex:
    """Δr·û: how far a fit pinned by its near surface moves its centre when its radius grows
    by ``growth`` (û the unit line of sight from ``viewpoint`` to ``centre``; module
    docstring). Zero without a viewpoint or at it."""
    if viewpoint is None:
        return 0j
    sight = centre - viewpoint
    distance = abs(sight)
    return growth * sight / distance if distance > 0.0 else 0j


def _greedy(pairs: list[tuple[float, int, int]]) -> dict[int, int]:
    """Track row → detection index from (cost, row, col) pairs, closest first, each side
    used at most once (ties: lower row, then lower column)."""
    pairs.sort()
    matched: dict[int, int] = {}
    taken: set[int] = set()
    for _, row, col in pairs:
        if row not in matched and col not in taken:
            matched[row] = col
            taken.add(col)
    return matched


def _elapsed(before: float | None, now: float | None) -> float:
    """Seconds between two update times (0 when either is unknown or time went back)."""
    if before is None or now is None:
        return 0.0
    return max(0.0, now - before)


def _as_capsules(detections: Obstacles | Sequence[Sequence[float]] | np.ndarray,
                 radius: float) -> Obstacles:
    """Obstacles as given, or (k, 2) centres as disks of ``radius``."""
    if isinstance(detections, Obstacles):
        return detections
    centres = np.asarray(detections, dtype=float).reshape(-1, 2)
    return Obstacles(centres, np.full(len(centres), float(radius)))


def _shape_distance(c1: complex, h1: complex, r1: float, c2: complex, h2: complex, r2: float,
                    gate: float) -> float:
    """Association cost of two capsules (module docstring): centre distance for two disks;
    for two segments their distance plus 2·gate·|sin Δθ|; for a disk and a segment (a partly
    hidden disk whose visible arc is flat) the distance of the segment from the disk's
    surface, dist(S_1, S_2) − |ρ_1 − ρ_2| (0 when the segment lies on it)."""
    if h1 == 0 and h2 == 0:
        return abs(c1 - c2)
    gap = segment_gap(c1 - h1, c1 + h1, c2 - h2, c2 + h2)
    if h1 != 0 and h2 != 0:
        return gap + 2.0 * gate * abs((h1.conjugate() * h2).imag) / (abs(h1) * abs(h2))
    return abs(gap - abs(r1 - r2))


def _cost_floor(c1: complex, h1: complex, l1: float, r1: float, c2: complex, h2: complex,
                l2: float, r2: float, apart: float, gate: float) -> float:
    """A lower bound of :func:`_shape_distance` for a pair with a segment (``l = |h|``,
    ``apart = |c1 − c2|``), cheap enough to skip most far pairs without the exact distance.

    Every point of a segment lies within |h| of its centre, so dist(S_1, S_2) ≥ apart − l1 − l2;
    and S_1 lies on its line, so dist(S_1, S_2) ≥ dist(line_1, S_2) = |e| − |f| (e, f the
    offsets of c_2 and h_2 normal to line_1; ≤ 0 when S_2 crosses it), and likewise for line_2.
    Two segments add 2·gate·|sin Δθ| exactly as the cost; a disk and a segment subtract
    |ρ_1 − ρ_2| (the cost is |gap − |ρ_1 − ρ_2||).
    """
    low = apart - l1 - l2
    d = c2 - c1
    if l1:
        low = max(low, (abs((h1.conjugate() * d).imag) - abs((h1.conjugate() * h2).imag)) / l1)
    if l2:
        low = max(low, (abs((h2.conjugate() * d).imag) - abs((h2.conjugate() * h1).imag)) / l2)
    if l1 and l2:
        return low + 2.0 * gate * abs((h1.conjugate() * h2).imag) / (l1 * l2)
    return low - abs(r1 - r2)


def _sweep(centres: list[complex], halves: list[complex], others: list[complex],
           other_halves: list[complex], gate: float) -> tuple[list[tuple[int, int]], int]:
    """Candidate (track, detection) pairs whose bounding boxes come within ``gate`` (the
    association gate plus the largest radius, for disk–segment pairs), and how
    many pairs were examined: a numpy sort-and-sweep on x, so the work grows with the pairs
    that are near in x, not with all pairs; then a test on y.
    """
    x = np.array(centres, dtype=complex).real
    reach = np.abs(np.array(halves, dtype=complex).real)
    order = np.argsort(x, kind='stable')
    xs = x[order]
    widest = float(reach.max()) if len(reach) else 0.0
    ox = np.array(others, dtype=complex)
    o_reach = np.abs(np.array(other_halves, dtype=complex).real)
    margin = gate + widest + o_reach
    low = np.searchsorted(xs, ox.real - margin, side='left')
    high = np.searchsorted(xs, ox.real + margin, side='right')
    counts = high - low
    cols = np.repeat(np.arange(len(others)), counts)
    offsets = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    rows = order[np.repeat(low, counts) + offsets]
    y = np.array(centres, dtype=complex).imag
    y_reach = np.abs(np.array(halves, dtype=complex).imag)
    o_y_reach = np.abs(np.array(other_halves, dtype=complex).imag)
    near = (np.abs(y[rows] - ox.imag[cols]) <= gate + y_reach[rows] + o_y_reach[cols])
    return list(zip(rows[near].tolist(), cols[near].tolist())), len(rows)
