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
of all pairs.

One compiled pass (:func:`_update_tracks`) does the whole update: the sweep, the shape
distances, the greedy matching, the filter, the misses and the new tracks. An update of a few
shapes in Python was dominated by the fixed cost of per-track objects and of numpy calls on
arrays of three rows, not by its arithmetic. The track state lives in three arrays
(:func:`_track_arrays`); each update writes new ones, so the :class:`Obstacles` of an update
and :meth:`ObstacleTracker.velocities` are views of them that later updates never change. They
are not marked read-only: the step's kernels take them, and numba compiles a kernel again for
read-only arrays; like every :class:`Obstacles`, they are not to be written.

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
from typing import Sequence

import numpy as np

from ..compiled import kernel
from ..control.geometry import Obstacles
from ..errors import HybridNavError
from .lidar_fit import segment_gap
from .scan import ScanParams

#: Time constant of the velocity estimate [s]: at most dt/VELOCITY_TIME_S of an innovation
#: goes into the velocity, so a 100 Hz scan does not read 1 cm of fit jitter as 1 m/s (which
#: grew static disks as "moving" and closed a 10 cm gap); a walker's speed still settles
#: within about a second.
VELOCITY_TIME_S = 0.5

#: Rows of the track state's vector array (each (n, 2), x and y [m or m/s, odom]).
CENTRE, HALF_AXIS, VELOCITY = range(3)
#: Rows of the track state's real array: ρ [m] and the latest update time [s] (NaN: none).
RADIUS, TIME = range(2)
#: Rows of the track state's integer array: the id and the consecutive missed updates.
ID, MISSED = range(2)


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
    :attr:`pairs_evaluated` counts the track × detection pairs the sweep examined in the
    latest update (the work bound); :attr:`fastest_disk_speed` is the largest |v| [m/s] of
    its disk tracks (−inf when it has none), so a caller can tell that nothing moves
    without a pass over the velocities. Call :meth:`update` only with usable detections (skip it
    after a failed scan).
    """

    def __init__(self, params: ScanParams | None = None) -> None:
        self.params = params if params is not None else ScanParams()
        self._next_id = 0
        self.pairs_evaluated = 0
        self.ignored_detections = 0
        self.reset()

    def set_params(self, params: ScanParams) -> None:
        """Use new parameters from the next update on; tracks are kept."""
        self.params = params

    def reset(self) -> None:
        """Forget every track; ids keep increasing, so old ids are never handed out again."""
        self._keep(*_track_arrays(0), 0)
        self.fastest_disk_speed = -math.inf

    def update(self, detections: Obstacles | Sequence[Sequence[float]] | np.ndarray,
               radius: float, t: float | None = None,
               origin: Sequence[float] | None = None) -> Obstacles:
        """Associate ``detections`` and return the live tracks, sorted by id.

        ``detections``: :class:`Obstacles` (capsules with their own radii, e.g.
        :attr:`~.scan.ScanResult.obstacles`) or (k, 2) odom centres, disks of ``radius``.
        ``radius`` is also the b_o of the default gate. ``t`` [s] is the detections' time
        (velocities need it; None: no velocity update). ``origin`` is the robot position: when
        more than ``max_detections`` arrive, the nearest to it are kept (without it, the
        first); a disk's velocity is that of its surface seen from it (module docstring;
        without it, its centre's). Raises :class:`HybridNavError` for non-finite input,
        leaving tracks untouched.
        """
        if not (math.isfinite(radius) and radius > 0.0):
            raise HybridNavError(f'tracker: radius must be finite and > 0, got {radius!r}')
        if t is not None and not math.isfinite(t):
            raise HybridNavError(f'tracker: time must be finite, got {t!r}')
        found = detections if isinstance(detections, Obstacles) else _disks(detections, radius)
        if not found.is_finite():
            raise HybridNavError('tracker: detections must be finite')
        params = self.params
        count = len(found)
        self.ignored_detections = max(0, count - params.max_detections)
        if self.ignored_detections:
            found, count = _nearest(found, params.max_detections, origin), params.max_detections
        vectors, reals, counters = _track_arrays(self._live + count)
        view_x, view_y = (math.nan, math.nan) if origin is None else (origin[0], origin[1])
        live, next_id, self.pairs_evaluated, self.fastest_disk_speed = _update_tracks(
            *self._state, self._live, found.centres, found.half_axes, found.radii,
            math.nan if t is None else float(t), float(view_x), float(view_y),
            float(params.association_radius(radius)), float(params.track_gain),
            float(params.velocity_gain), int(params.max_missed_scans), self._next_id,
            vectors, reals, counters)
        # no track dropped and none opened: the ids are those of the latest result
        same_ids = live == self._live and next_id == self._next_id
        self._next_id = next_id
        self._keep(vectors, reals, counters, live, self._obstacles.ids if same_ids else None)
        return self._obstacles

    def obstacles(self, radius: float | None = None) -> Obstacles:
        """The live tracks as :class:`Obstacles`, sorted by id (``radius`` is not used: each
        track has its own; kept for older callers)."""
        return self._obstacles

    def velocities(self) -> np.ndarray:
        """Filtered velocities (n, 2) [m/s, odom], aligned with :meth:`obstacles` (a view of
        the tracker's state: read it, do not write it)."""
        return self._velocities

    def _keep(self, vectors: np.ndarray, reals: np.ndarray, counters: np.ndarray,
              live: int, ids: tuple[int, ...] | None = None) -> None:
        """Make the first ``live`` tracks of new state arrays the tracker's state and build
        their :class:`Obstacles` (``ids``: their ids when known, else read from
        ``counters``)."""
        self._state, self._live = (vectors, reals, counters), live
        self._velocities = vectors[VELOCITY, :live]
        self._obstacles = Obstacles.trusted(
            vectors[CENTRE, :live], reals[RADIUS, :live],
            tuple(counters[ID, :live].tolist()) if ids is None else ids,
            vectors[HALF_AXIS, :live])


def _track_arrays(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uninitialised state arrays for ``count`` tracks: vectors (3, count, 2) (rows CENTRE,
    HALF_AXIS, VELOCITY), reals (2, count) (RADIUS, TIME), counters (2, count) (ID, MISSED)."""
    return np.empty((3, count, 2)), np.empty((2, count)), np.empty((2, count), dtype=np.int64)


def _nearest(found: Obstacles, cap: int, origin: Sequence[float] | None) -> Obstacles:
    """The ``cap`` detections nearest to ``origin`` (without it, the first), in their order."""
    if origin is None:
        keep = np.arange(cap)
    else:
        gap = found.distances((float(origin[0]), float(origin[1])))
        keep = np.sort(np.argpartition(gap, cap - 1)[:cap])
    return Obstacles(found.centres[keep], found.radii[keep], (), found.half_axes[keep])


def _disks(detections: Sequence[Sequence[float]] | np.ndarray, radius: float) -> Obstacles:
    """(k, 2) centres as disks of ``radius``."""
    centres = np.asarray(detections, dtype=float).reshape(-1, 2)
    return Obstacles(centres, np.full(len(centres), float(radius)))


# -- the compiled update ---------------------------------------------------------------------
@kernel
def _update_tracks(vectors: np.ndarray, reals: np.ndarray, counters: np.ndarray, n: int,
                   centres: np.ndarray, halves: np.ndarray, radii: np.ndarray, t: float,
                   view_x: float, view_y: float, gate: float, alpha: float,
                   velocity_gain: float, max_missed: int, next_id: int, out_vectors: np.ndarray,
                   out_reals: np.ndarray, out_counters: np.ndarray
                   ) -> tuple[int, int, int, float]:
    """One update of the first ``n`` tracks of the state arrays ``vectors``, ``reals``,
    ``counters`` (:func:`_track_arrays`) by the detections (``centres``, ``halves`` (k, 2),
    ``radii``), written to the ``out_`` arrays (n + k columns): the kept tracks in their order,
    then the new ones in detection order, so ids stay sorted.

    ``t`` and the viewpoint are NaN when unknown. Returns (live tracks, next id, pairs
    examined, the largest |v| of the live disk tracks or −inf).
    """
    k = centres.shape[0]
    predicted = np.empty(n, dtype=np.complex128)
    elapsed = np.empty(n)
    for row in range(n):
        elapsed[row] = _elapsed(reals[TIME, row], t)
        predicted[row] = (_point(vectors, CENTRE, row)
                          + _point(vectors, VELOCITY, row) * elapsed[row]
                          if elapsed[row] > 0.0 else _point(vectors, CENTRE, row))
    match, examined = _associate(predicted, vectors, reals, centres, halves, radii, gate)
    viewpoint = complex(view_x, view_y)
    taken = np.zeros(k, dtype=np.bool_)
    live = 0
    for row in range(n):
        col = match[row]
        if col < 0 and counters[MISSED, row] >= max_missed:
            continue                                       # missed too often: dropped
        for m in range(3):
            for axis in range(2):
                out_vectors[m, live, axis] = vectors[m, row, axis]
        out_reals[RADIUS, live], out_reals[TIME, live] = reals[RADIUS, row], reals[TIME, row]
        out_counters[ID, live] = counters[ID, row]
        out_counters[MISSED, live] = counters[MISSED, row] + 1
        if col >= 0:
            taken[col] = True
            _correct(out_vectors, out_reals, out_counters, live, predicted[row], elapsed[row],
                     complex(centres[col, 0], centres[col, 1]),
                     complex(halves[col, 0], halves[col, 1]), radii[col], t, viewpoint,
                     alpha, velocity_gain)
        live += 1
    for col in range(k):
        if not taken[col]:
            for axis in range(2):
                out_vectors[CENTRE, live, axis] = centres[col, axis]
                out_vectors[HALF_AXIS, live, axis] = halves[col, axis]
                out_vectors[VELOCITY, live, axis] = 0.0
            out_reals[RADIUS, live], out_reals[TIME, live] = radii[col], t
            out_counters[ID, live], out_counters[MISSED, live] = next_id, 0
            next_id += 1
            live += 1
    return live, next_id, examined, _fastest_disk(out_vectors, live)


@kernel
def _fastest_disk(vectors: np.ndarray, live: int) -> float:
    """The largest |v| = sqrt(vx² + vy²) of the first ``live`` tracks with a zero half axis
    (the arithmetic of control.moving's rule), −inf when there is none; NaN never wins."""
    fastest = -math.inf
    for row in range(live):
        if vectors[HALF_AXIS, row, 0] == 0.0 and vectors[HALF_AXIS, row, 1] == 0.0:
            vx, vy = vectors[VELOCITY, row, 0], vectors[VELOCITY, row, 1]
            speed = math.sqrt(vx * vx + vy * vy)
            if speed > fastest:
                fastest = speed
    return fastest


@kernel
def _associate(predicted: np.ndarray, vectors: np.ndarray, reals: np.ndarray,
               centres: np.ndarray, halves: np.ndarray, radii: np.ndarray,
               gate: float) -> tuple[np.ndarray, int]:
    """Track row → detection column (−1: none), closest pairs first, each side used at most
    once (ties: lower row, then lower column), and the number of pairs examined.

    The n tracks (the first n of the state arrays) are compared at their ``predicted``
    centres. Candidate pairs come from a sweep on x over the tracks sorted by x, then a test
    on y: their bounding boxes come within the gate plus the largest radius (a disk–segment
    cost subtracts |ρ_1 − ρ_2|), so every pair within the gate is a candidate.
    """
    n, k = predicted.shape[0], centres.shape[0]
    match = np.empty(n, dtype=np.int64)
    rows = np.empty(n, dtype=np.int64)
    x = np.empty(n)
    largest, widest = 0.0, 0.0
    for row in range(n):
        match[row], rows[row], x[row] = -1, row, predicted[row].real
        largest = max(largest, reals[RADIUS, row])
        widest = max(widest, abs(vectors[HALF_AXIS, row, 0]))
    if n == 0 or k == 0:
        return match, 0
    for col in range(k):
        largest = max(largest, radii[col])
    reach = gate + largest
    order = _ranked(x, rows, n)
    xs = np.empty(n)
    for i in range(n):
        xs[i] = x[order[i]]
    costs = np.empty(n * k)
    keys = np.empty(n * k, dtype=np.int64)
    pairs = 0
    examined = 0
    for col in range(k):
        centre = complex(centres[col, 0], centres[col, 1])
        half = complex(halves[col, 0], halves[col, 1])
        margin = reach + widest + abs(half.real)
        low = _count_below(xs, centre.real - margin, False)
        high = _count_below(xs, centre.real + margin, True)
        examined += high - low
        for i in range(low, high):
            row = order[i]
            track_half = _point(vectors, HALF_AXIS, row)
            if abs(predicted[row].imag - centre.imag) > \
                    reach + abs(track_half.imag) + abs(half.imag):
                continue
            cost = _shape_distance(predicted[row], track_half, reals[RADIUS, row], centre,
                                   half, radii[col], gate)
            if cost <= gate:
                costs[pairs], keys[pairs] = cost, row * k + col
                pairs += 1
    taken = np.zeros(k, dtype=np.bool_)
    for p in _ranked(costs, keys, pairs):
        row, col = keys[p] // k, keys[p] % k
        if match[row] < 0 and not taken[col]:
            match[row], taken[col] = col, True
    return match, examined


@kernel
def _ranked(values: np.ndarray, keys: np.ndarray, count: int) -> np.ndarray:
    """Indices of the first ``count`` entries sorted by (value, key): a bottom-up merge sort
    (O(count log count) whatever the input)."""
    order = np.empty(count, dtype=np.int64)
    spare = np.empty(count, dtype=np.int64)
    for i in range(count):
        order[i] = i
    width = 1
    while width < count:
        for start in range(0, count, 2 * width):
            middle, stop = min(start + width, count), min(start + 2 * width, count)
            i, j = start, middle
            for out in range(start, stop):
                if j >= stop or (i < middle and (
                        values[order[i]] < values[order[j]]
                        or (values[order[i]] == values[order[j]]
                            and keys[order[i]] <= keys[order[j]]))):
                    spare[out] = order[i]
                    i += 1
                else:
                    spare[out] = order[j]
                    j += 1
        order, spare = spare, order
        width *= 2
    return order


@kernel
def _count_below(ascending: np.ndarray, value: float, inclusive: bool) -> int:
    """How many entries of ``ascending`` are below ``value`` (or at most it, ``inclusive``):
    a binary search."""
    low, high = 0, ascending.shape[0]
    while low < high:
        middle = (low + high) // 2
        if ascending[middle] < value or (inclusive and ascending[middle] == value):
            low = middle + 1
        else:
            high = middle
    return low


@kernel
def _correct(vectors: np.ndarray, reals: np.ndarray, counters: np.ndarray, row: int,
             predicted: complex, dt: float, centre: complex, half: complex, radius: float,
             t: float, viewpoint: complex, alpha: float, velocity_gain: float) -> None:
    """Alpha-beta update of track ``row`` (already copied to the output arrays) by a matched
    detection (module docstring); ``predicted`` is its centre after ``dt`` [s] at its
    velocity."""
    track_half = _point(vectors, HALF_AXIS, row)
    track_radius = reals[RADIUS, row]
    velocity = _point(vectors, VELOCITY, row)
    # β/dt would make the velocity noise grow with the scan rate (σ/dt per update): the
    # gain is capped at dt/VELOCITY_TIME_S, a fixed time constant whatever the rate
    beta = min(velocity_gain, dt / VELOCITY_TIME_S) if dt > 0.0 else 0.0
    innovation = centre - predicted
    if half == 0 and track_half == 0:                      # a disk
        if dt > 0.0:
            motion = innovation - _radius_shift(centre, radius - track_radius, viewpoint)
            velocity += (beta / dt) * motion
        centre = predicted + alpha * innovation
        radius = track_radius + alpha * (radius - track_radius)
    else:                                                  # a segment (or a switch)
        if (half * track_half.conjugate()).real < 0.0:
            half = -half                                   # keep the end order
        axis = half if half != 0 else track_half
        normal = 1j * axis / abs(axis)
        speed = (velocity * normal.conjugate()).real
        if dt > 0.0:
            speed += (beta / dt) * (innovation * normal.conjugate()).real
        velocity = speed * normal
    vectors[CENTRE, row, 0], vectors[CENTRE, row, 1] = centre.real, centre.imag
    vectors[HALF_AXIS, row, 0], vectors[HALF_AXIS, row, 1] = half.real, half.imag
    vectors[VELOCITY, row, 0], vectors[VELOCITY, row, 1] = velocity.real, velocity.imag
    reals[RADIUS, row] = radius
    counters[MISSED, row] = 0
    if not math.isnan(t):
        reals[TIME, row] = t


@kernel
def _point(vectors: np.ndarray, which: int, row: int) -> complex:
    """Row ``which`` (CENTRE, HALF_AXIS, VELOCITY) of track ``row`` as a complex number."""
    return complex(vectors[which, row, 0], vectors[which, row, 1])


@kernel
def _elapsed(before: float, now: float) -> float:
    """Seconds between two update times (0 when either is unknown (NaN) or time went back)."""
    if math.isnan(before) or math.isnan(now):
        return 0.0
    return max(0.0, now - before)


@kernel
def _radius_shift(centre: complex, growth: float, viewpoint: complex) -> complex:
    """Δr·û: how far a fit pinned by its near surface moves its centre when its radius grows
    by ``growth`` (û the unit line of sight from ``viewpoint`` to ``centre``; module
    docstring). Zero without a viewpoint (NaN) or at it."""
    if math.isnan(viewpoint.real):
        return 0j
    sight = centre - viewpoint
    distance = abs(sight)
    return growth * sight / distance if distance > 0.0 else 0j


@kernel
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
