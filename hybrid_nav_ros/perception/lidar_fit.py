"""The lidar fit: scan beams → circles and wall segments of the physical surface (R3), compiled.

Compiled kernels (numba, hybrid_nav_ros/compiled.py). One call of
:func:`perceive` does the per-scan work of perception.scan's ``extract_obstacles``: a Python
call of a kernel costs about 1 µs, and each array it returns about as much again, so the
scan crosses that boundary once. Points are complex numbers (x + iy) in the laser frame.

1. **Beams** (:func:`scan_returns`): each beam's kind per REP-117 (controller.md §8.4): a
   *return* iff ``range_min <= r <= range_max``; ``-inf`` ("too close to measure") a return
   at ``range_min``; ``+inf`` and finite ranges beyond ``range_max`` *no return* (free
   space); NaN and finite ranges below ``range_min`` *invalid* (no information). Every
   return becomes the point ``r·e^{iθ}``, θ = angle_min + i·angle_increment (the ray count
   is the truth, angle_max is never read: :func:`beam_directions`).
2. **Clusters** (:func:`_clusters`): consecutive returns ``steps`` beams apart stay linked iff
   at most ``max_dropout_beams`` of the beams between them are no-returns (invalid beams
   never break a link: NaN says nothing about its direction) and their points are at most
   ``cluster_gap_m·steps`` apart. A short no-return run is a dropout when the returns on
   either side are that close: were it a real opening, it would be at most
   ``cluster_gap_m·steps`` wide, and joining across it only adds obstacle. On a full circle
   the last return is followed by the first. Clusters of fewer than ``min_cluster_points``
   returns are dropped; −inf returns are left out of a cluster's fit when it has enough
   others (:func:`_fitted_returns`).
3. **Tiles** (:func:`tile_shapes`): every cluster is fitted (:func:`fit_tiles`), classified
   (:func:`classify_tile`), split where neither a circle nor flat (:func:`split_tiles`),
   merged back where one circle explains adjacent pieces, and its flat pieces become
   segments joined at corners and merged when collinear.
4. **Odom** (:func:`perceive`): laser frame → odom by the laser's pose there, the radii grown
   by the inflation ρ.

A *tile* is a contiguous run of returns (a cluster, or a piece of one after a split). For
each tile :func:`fit_tiles` gives what the classification reads:

* **Line**: the total-least-squares line through the mean m, direction ½·arg Σw²
  (w = p − m), its RMS residual √((Σ|w|² − |Σw²|)/2n) (the smaller eigenvalue of the scatter
  matrix) and its largest residual max |Im((p − m)·conj(direction))|.
* **Circle**: Kåsa's algebraic fit in centred coordinates (solve Σ w wᵀ z = ½ Σ w|w|², centre
  m + z), refined by ``iterations`` Gauss–Newton steps on the geometric error
  Σ(|p − c| − r)², then the residuals evaluated exactly at the final centre: r = mean |p − c|,
  the largest | |p − c| − r | and their RMS. Good when the centre is finite, r ≤ r_max, the
  centre lies behind the returns, Re((c − m)·conj(m)) > 0 (the surface bulges toward the
  sensor at the origin), and the beams beside the tile do not see through the circle
  (:func:`refute_seen_through`).

Gauss–Newton with r eliminated: with u_i = (p_i − c)/|p_i − c| and ū their mean, the
residual f_i = |p_i − c| − r̄ has the Jacobian ū − u_i in c, so the step solves
(Σ u uᵀ − n ū ūᵀ) δ = Σ u_i f_i = Σ p_i − n c − r̄ Σ u_i. In complex numbers the matrix acts as
δ ↦ ½(a δ + B δ̄), a = n(1 − |ū|²), B = Σ u_i² − n ū², whence δ = 2(a g − B ḡ)/(a² − |B|²),
Levenberg-damped by ``damping``·n². A tile without an algebraic circle (collinear returns:
NaN centre) starts from 2m, a point behind its mean. Each tile's figures depend on its own
returns only (the splits and merges refit just the tiles they make).
"""

from __future__ import annotations

import cmath
import functools
import math
from typing import NamedTuple

import numpy as np

from ..compiled import kernel
from ..control.merging import union_root

#: Entries of the counts array of :func:`scan_returns`.
NAN_BEAMS, TOO_CLOSE_BEAMS, INVALID_BEAMS, INVALID_AROUND = range(4)
#: Entries of the statistics tuple of :func:`perceive`.
STAT_NAN_BEAMS, STAT_FITTED_RETURNS, STAT_CLUSTERS, STAT_CIRCLES, STAT_SEGMENTS = range(5)
#: Tile kinds (:func:`classify_tile`); SMALL: a circle whose arc leaves r open.
CIRCLE, SEGMENT, SPLIT, SMALL = 0, 1, 2, 3
#: Columns of the complex output of :func:`fit_tiles`.
MEAN, DIRECTION, CENTRE = range(3)
#: Columns of the real output of :func:`fit_tiles` (GOOD: 1.0 or 0.0).
LINE_MISFIT, LINE_RMS, RADIUS, CIRCLE_MISFIT, CIRCLE_RMS, GOOD = range(6)
#: Flags of :func:`refute_seen_through`'s ``edge`` array: the return starts / ends its cluster.
FIRST_OF_CLUSTER, LAST_OF_CLUSTER = 1, 2
#: A flat tile is still a circle when its line fit's RMS residual exceeds the circle fit's by
#: this factor: the arc's curvature is resolved above the noise (an F-test in spirit; for a
#: straight wall both are the noise σ, ratio ≈ 1; an arc of sagitta s gives about
#: sqrt(σ² + s²/12)/σ).
RESOLVED_RATIO = 1.5
#: Fewest returns whose circle residual can confirm a fitted radius: a circle has three
#: parameters, so it passes through any three returns exactly (RMS 0). Three nearly
#: collinear returns (a box side seen edge-on) gave exact circles of 0.8–1.1 m, closing the gap
#: beside the box; a CIRCLE of fewer returns is therefore kept only up to the radius a SMALL
#: circle of the same returns would get (:func:`circle_of_tile`), else it is that small circle.
RESOLVING_RETURNS = 4
#: Largest sin of half the angular width used for the silhouette radius (keeps it finite).
MAX_SILHOUETTE_SIN = 0.95
#: Least sin of the angle at which two pieces meet to count as a box's corner (45°): pieces
#: of one disk seen from afar (a flat piece beside three returns) meet at a shallower angle.
CORNER_SIN = math.sin(math.pi / 4)


class Sight(NamedTuple):
    """What the beams beside each tile saw (:func:`refute_seen_through`): every beam's range
    (+inf: no return, NaN: no information), the beam number of each fitted return, whether
    each return starts / ends its cluster (FIRST_OF_CLUSTER, LAST_OF_CLUSTER flags), the
    angle of beam 0 and the increment [rad], whether the beams go all the way round, and
    range_min (where a −inf beam's surface is placed)."""

    ranges: np.ndarray
    beam: np.ndarray
    edge: np.ndarray
    angle_min: float
    increment: float
    wraps: bool
    range_min: float


class FitSettings(NamedTuple):
    """The perception parameters the kernels read (perception.scan ``ScanParams``, in
    metres and radians), the fit's constants, and the inflation ρ of the capsules."""

    r_min: float
    r_max: float
    circle_tolerance: float
    line_tolerance: float
    min_segment_length: float
    least: int
    merge_angle: float
    rounds: int
    iterations: int
    damping: float
    inflation: float
    cluster_gap: float
    dropouts: int


# -- beams ----------------------------------------------------------------------------------
@kernel
def scan_returns(ranges: np.ndarray, directions: np.ndarray, range_min: float,
                 range_max: float, gap: float, dropouts: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The returns of a scan and their cluster breaks (module docstring); ``directions``
    are the beams' unit vectors e^{iθ_i} (:func:`beam_directions`).

    Returns the points (complex, laser frame, beam order), their beam numbers, which of them
    were −inf beams (uint8), the breaks (indices into the returns, ascending) and the counts
    (int64: NAN_BEAMS, TOO_CLOSE_BEAMS, INVALID_BEAMS and INVALID_AROUND, the invalid beams
    before the first return plus those after the last: the seam of a full circle).
    """
    beams = ranges.shape[0]
    points = np.empty(beams, dtype=np.complex128)
    beam = np.empty(beams, dtype=np.int64)
    too_close = np.zeros(beams, dtype=np.uint8)
    breaks = np.empty(beams, dtype=np.int64)
    counts = np.zeros(4, dtype=np.int64)
    found = broken = invalid_since = 0
    for i in range(beams):
        r = ranges[i]
        close = r == -math.inf
        if close:
            r = range_min
            counts[TOO_CLOSE_BEAMS] += 1
        if not r >= range_min:                  # NaN, or finite below range_min
            counts[NAN_BEAMS] += 1 if math.isnan(r) else 0
            counts[INVALID_BEAMS] += 1
            invalid_since += 1
            continue
        if r > range_max:                       # no return: free space along the beam
            continue
        point = r * directions[i]
        if found == 0:
            counts[INVALID_AROUND] = invalid_since
        else:
            steps = i - beam[found - 1]
            if (steps > invalid_since + dropouts + 1
                    or _norm(point - points[found - 1]) > gap * steps):
                breaks[broken] = found
                broken += 1
        points[found], beam[found], too_close[found] = point, i, close
        found += 1
        invalid_since = 0
    counts[INVALID_AROUND] += invalid_since
    return (points[:found], beam[:found], too_close[:found], breaks[:broken], counts)


@kernel
def beam_counts(ranges: np.ndarray, range_min: float, range_max: float) -> tuple[int, int, bool]:
    """(valid beams, −inf beams, whether some range is finite and ≤ 0) of a scan, REP-117.

    Valid: a return (finite, 0 < r, ``range_min <= r <= range_max``), no return (+inf) or too
    close (−inf). Everything else is invalid: NaN, 0.0 and negative ranges (many drivers'
    "no reading"), finite values outside the limits.
    """
    valid = too_close = 0
    nonpositive = False
    for r in ranges:
        if r == math.inf:
            valid += 1
        elif r == -math.inf:
            valid += 1
            too_close += 1
        elif r > 0.0:
            valid += range_min <= r <= range_max
        elif r <= 0.0:
            nonpositive = True
    return valid, too_close, nonpositive


@functools.lru_cache(maxsize=8)
def beam_directions(angle_min: float, angle_increment: float, beams: int) -> np.ndarray:
    """Unit vectors e^{iθ_i} of the beams, θ_i = angle_min + i·angle_increment (cached: a
    lidar sends the same header every scan)."""
    directions = np.exp(1j * (angle_min + angle_increment * np.arange(beams)))
    directions.setflags(write=False)
    return directions


# -- one scan ---------------------------------------------------------------------------------
@kernel
def perceive(ranges: np.ndarray, directions: np.ndarray, range_min: float, range_max: float,
             angle_min: float, increment: float, wraps: bool, position: complex,
             heading: complex, packed: np.ndarray):
    """The shapes of one scan in odom (module docstring, steps 1–4).

    ``directions``: the beams' unit vectors (:func:`beam_directions`); ``wraps``: the beams go
    all the way round; ``position``, ``heading``: the laser's position and e^{i·yaw} in odom;
    ``packed``: :func:`packed_settings`. Returns every return in odom (n, 2), the shapes'
    centres (k, 2), half axes (k, 2: zero for a circle) and radii (k: r + ρ for a circle, ρ
    for a segment) in scan order, and the statistics, a tuple (STAT_NAN_BEAMS, STAT_FITTED_RETURNS:
    the returns the shapes were fitted to, STAT_CLUSTERS: the kept clusters before
    splitting, STAT_CIRCLES, STAT_SEGMENTS). Non-finite shapes (none are expected) are
    dropped.
    """
    settings = unpacked_settings(packed)
    points, beam, too_close, breaks, counts = scan_returns(
        ranges, directions, range_min, range_max, settings.cluster_gap, settings.dropouts)
    returns = np.empty((points.shape[0], 2))
    for i in range(points.shape[0]):
        p = position + heading * points[i]
        returns[i, 0], returns[i, 1] = p.real, p.imag
    stats = np.zeros(5, dtype=np.int64)
    stats[STAT_NAN_BEAMS], stats[STAT_FITTED_RETURNS] = counts[NAN_BEAMS], points.shape[0]
    starts, sizes, rotation = _clusters(points, beam, breaks, counts[INVALID_AROUND],
                                        ranges.shape[0], wraps, settings)
    clusters = 0
    for size in sizes:
        clusters += size >= settings.least
    stats[STAT_CLUSTERS] = clusters
    if clusters == 0:
        return returns, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), _counts(stats)
    if rotation:
        points, beam = np.roll(points, -rotation), np.roll(beam, -rotation)
        too_close = np.roll(too_close, -rotation)
    keep = _fitted_returns(too_close, sizes, settings.least, counts[TOO_CLOSE_BEAMS] > 0)
    points, beam, starts, sizes = _kept(points, beam, starts, sizes, keep)
    stats[STAT_FITTED_RETURNS] = points.shape[0]
    edge = np.zeros(points.shape[0], dtype=np.uint8)
    for k in range(starts.shape[0]):
        edge[starts[k]] |= FIRST_OF_CLUSTER
        edge[starts[k] + sizes[k] - 1] |= LAST_OF_CLUSTER
    _, centre, half, radius, circles = tile_shapes(
        points, starts, sizes, Sight(ranges, beam, edge, angle_min, increment, wraps,
                                     range_min), settings)
    stats[STAT_CIRCLES], stats[STAT_SEGMENTS] = circles, centre.shape[0] - circles
    centres, halves, radii = _in_odom(centre, half, radius + settings.inflation, position,
                                      heading)
    return returns, centres, halves, radii, _counts(stats)


@kernel
def _counts(stats: np.ndarray) -> tuple[int, int, int, int, int]:
    """The statistics as a tuple of ints, indexed by the STAT_ constants (ints are handed
    to Python at no cost; an array is an object to build)."""
    return stats[0], stats[1], stats[2], stats[3], stats[4]


@kernel
def _clusters(points: np.ndarray, beam: np.ndarray, breaks: np.ndarray, invalid_around: int,
              beams: int, wraps: bool,
              settings: FitSettings) -> tuple[np.ndarray, np.ndarray, int]:
    """Every cluster (kept or not) of the returns: starts, sizes and the rotation of the
    returns that puts them cluster after cluster (0 unless the first cluster continues the
    last one round a full circle: the returns from ``rotation`` on come first)."""
    count = points.shape[0]
    if count < settings.least:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), 0
    rotation = 0
    if breaks.shape[0] and wraps:
        step = beam[0] + beams - beam[count - 1]
        # on a full circle the last and the first return are linked like any other pair
        if (step - 1 - invalid_around <= settings.dropouts
                and abs(points[count - 1] - points[0]) <= settings.cluster_gap * step):
            rotation = breaks[0]
    if rotation:
        starts = breaks - rotation
    else:
        starts = np.empty(breaks.shape[0] + 1, dtype=np.int64)
        starts[0] = 0
        starts[1:] = breaks
    sizes = np.empty(starts.shape[0], dtype=np.int64)
    sizes[:-1] = starts[1:] - starts[:-1]
    sizes[-1] = count - starts[-1]
    return starts, sizes, rotation


@kernel
def _fitted_returns(too_close: np.ndarray, sizes: np.ndarray, least: int,
                    any_too_close: bool) -> np.ndarray:
    """Which returns the shapes are fitted to: those of clusters of at least ``least``
    returns, and of those, when some are −inf (too close to measure), not the −inf ones.

    A −inf return only says that the surface is nearer than range_min; placed at range_min,
    a run of them is an arc around the sensor that no physical shape has (measured on
    paper_3 at close range: 90 of them turned two disks into circles of 1–1.3 m and flat
    segments). So a cluster's −inf returns are left out of its fit when it has at least
    ``least`` other returns (the fit of the real surface extends into that direction); a
    cluster of nothing but −inf returns keeps them.
    """
    keep = np.empty(too_close.shape[0], dtype=np.bool_)
    start = 0
    for size in sizes:
        real = 0
        for i in range(start, start + size):
            real += too_close[i] == 0
        for i in range(start, start + size):
            keep[i] = size >= least and (not any_too_close or too_close[i] == 0
                                         or real < least)
        start += size
    return keep


@kernel
def _kept(points: np.ndarray, beam: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
          keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kept returns, their beams and the tiling of the clusters that keep any (in order,
    contiguous)."""
    points, beam = points[keep], beam[keep]
    kept = np.zeros(sizes.shape[0], dtype=np.int64)
    for k in range(sizes.shape[0]):
        for i in range(starts[k], starts[k] + sizes[k]):
            kept[k] += keep[i]
    sizes = kept[kept > 0]
    starts = np.zeros(sizes.shape[0], dtype=np.int64)
    for k in range(1, sizes.shape[0]):
        starts[k] = starts[k - 1] + sizes[k - 1]
    return points, beam, starts, sizes


@kernel
def _in_odom(centre: np.ndarray, half: np.ndarray, radius: np.ndarray, position: complex,
             heading: complex) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shapes (laser frame) placed in odom, the non-finite ones dropped."""
    count = centre.shape[0]
    centres, halves, radii = np.empty((count, 2)), np.empty((count, 2)), np.empty(count)
    kept = 0
    for k in range(count):
        c, h = position + heading * centre[k], heading * half[k]
        if not (cmath.isfinite(c) and cmath.isfinite(h) and math.isfinite(radius[k])):
            continue
        centres[kept, 0], centres[kept, 1] = c.real, c.imag
        halves[kept, 0], halves[kept, 1] = h.real, h.imag
        radii[kept] = radius[k]
        kept += 1
    return centres[:kept], halves[:kept], radii[:kept]


# -- tiles ----------------------------------------------------------------------------------
@kernel
def fit_tiles(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, r_max: float,
              iterations: int, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Line and circle fits of the tiles ``points[starts[k]:starts[k] + sizes[k]]``.

    Returns a complex (tiles, 3) array (columns MEAN, DIRECTION, CENTRE) and a real
    (tiles, 6) array (LINE_MISFIT, LINE_RMS, RADIUS, CIRCLE_MISFIT, CIRCLE_RMS, GOOD).
    """
    tiles = starts.shape[0]
    shapes = np.empty((tiles, 3), dtype=np.complex128)
    figures = np.empty((tiles, 6))
    for k in range(tiles):
        run = points[starts[k]:starts[k] + sizes[k]]
        mean, direction, centre, line_rms = _algebraic(run)
        for _ in range(iterations):
            centre = _gauss_newton_step(run, centre, damping)
        radius, misfit, rms = _circle_residuals(run, centre)
        good = (cmath.isfinite(centre) and radius <= r_max
                and ((centre - mean) * mean.conjugate()).real > 0.0)
        shapes[k, MEAN], shapes[k, DIRECTION], shapes[k, CENTRE] = mean, direction, centre
        figures[k, LINE_MISFIT] = _line_misfit(run, mean, direction)
        figures[k, LINE_RMS], figures[k, RADIUS] = line_rms, radius
        figures[k, CIRCLE_MISFIT], figures[k, CIRCLE_RMS] = misfit, rms
        figures[k, GOOD] = 1.0 if good else 0.0
    return shapes, figures


@kernel
def _algebraic(run: np.ndarray) -> tuple[complex, complex, complex, float]:
    """Mean, line direction, Kåsa centre (2·mean when the returns are collinear) and line
    RMS residual of one tile, from its centred moments Σw², Σ|w|², Σ w|w|²."""
    n = run.shape[0]
    mean = run.sum() / n
    s2, m2, t = 0j, 0.0, 0j
    for i in range(n):
        w = run[i] - mean
        ww = w.real * w.real + w.imag * w.imag
        s2 += w * w
        m2 += ww
        t += w * ww
    size2 = abs(s2)
    line_rms = math.sqrt(max(m2 - size2, 0.0) / (2.0 * n))
    direction = cmath.sqrt(s2 / size2) if size2 > 0.0 else 1.0 + 0j
    det = m2 * m2 - size2 * size2          # 4·det Σ w wᵀ: 0 for collinear points
    if det > 1e-12 * m2 * m2:
        return mean, direction, mean + (m2 * t - s2 * t.conjugate()) / det, line_rms
    return mean, direction, 2.0 * mean, line_rms


@kernel
def _gauss_newton_step(run: np.ndarray, centre: complex, damping: float) -> complex:
    """One damped Gauss–Newton step on Σ(|p − c| − r̄)² (module docstring)."""
    n = run.shape[0]
    total, unit_sum, unit_square, dist_sum = 0j, 0j, 0j, 0.0
    for i in range(n):
        offset = run[i] - centre
        dist = _norm(offset)
        unit = complex(offset.real / dist, offset.imag / dist)
        total += run[i]
        unit_sum += unit
        unit_square += unit * unit
        dist_sum += dist
    r = dist_sum / n
    g = total - n * centre - r * unit_sum
    a = n - (unit_sum.real * unit_sum.real + unit_sum.imag * unit_sum.imag) / n
    b = unit_square - unit_sum * unit_sum / n
    den = a * a - (b.real * b.real + b.imag * b.imag) + damping * n * n
    return centre + 2.0 * (a * g - b * g.conjugate()) / den


@kernel
def _circle_residuals(run: np.ndarray, centre: complex) -> tuple[float, float, float]:
    """r̄ = mean |p − c|, the largest | |p − c| − r̄ | and the RMS of |p − c| − r̄."""
    n = run.shape[0]
    dist_sum, square_sum, highest, lowest = 0.0, 0.0, -math.inf, math.inf
    for i in range(n):
        dist = _norm(run[i] - centre)
        dist_sum += dist
        square_sum += dist * dist
        highest = max(highest, dist)
        lowest = min(lowest, dist)
    r = dist_sum / n
    return r, max(highest - r, r - lowest), math.sqrt(max(square_sum / n - r * r, 0.0))


@kernel
def _norm(z: complex) -> float:
    """|z| as √(x² + y²): lidar coordinates neither overflow nor underflow, so the slower
    scaled hypot of abs() buys nothing here."""
    return math.sqrt(z.real * z.real + z.imag * z.imag)


@kernel
def _line_misfit(run: np.ndarray, mean: complex, direction: complex) -> float:
    """Largest distance of a return from the line through ``mean`` along ``direction``."""
    worst, across = 0.0, direction.conjugate()
    for i in range(run.shape[0]):
        worst = max(worst, abs(((run[i] - mean) * across).imag))
    return worst


@kernel
def refute_seen_through(shapes: np.ndarray, figures: np.ndarray, starts: np.ndarray,
                        sizes: np.ndarray, sight: Sight, tolerance: float) -> None:
    """Mark a good circle not good (``figures[k, GOOD]`` = 0, in place) when a beam beside
    its tile passes through it, deeper than ``tolerance``, and sees farther than where it
    would enter the disk: free space where the disk would be, so no disk is there.

    A flat face with one return of the next surface (a box's far corner, the wall behind a
    box) fits a circle of 1 m within the tolerance, yet the beams beside it see through that
    circle by 0.3–0.6 m; the beams beside a real disk graze it at most (its silhouette lies
    between the last return and the next beam), and a beam stopped nearer (an occluder)
    refutes nothing. The beam beside a tile's end return is looked at only when that return
    ends its cluster on that side (:class:`Sight`): inside a cluster it is a return of the
    same surface. A NaN beam says nothing; past the end of a scan that is not a full circle
    there is none; −inf is a return at range_min.
    """
    ranges, beam, edge = sight.ranges, sight.beam, sight.edge
    count = ranges.shape[0]
    for k in range(starts.shape[0]):
        if figures[k, GOOD] == 0.0:
            continue
        centre, radius = shapes[k, CENTRE], figures[k, RADIUS]
        for end in range(2):
            i = starts[k] if end == 0 else starts[k] + sizes[k] - 1
            if not edge[i] & (FIRST_OF_CLUSTER if end == 0 else LAST_OF_CLUSTER):
                continue
            b = beam[i] + (-1 if end == 0 else 1)
            if b < 0 or b >= count:
                if not sight.wraps:
                    continue
                b %= count
            seen = ranges[b]
            if math.isnan(seen):
                continue
            if seen == -math.inf:
                seen = sight.range_min
            angle = sight.angle_min + b * sight.increment
            local = centre * complex(math.cos(angle), -math.sin(angle))   # the ray's frame
            depth = radius - abs(local.imag)
            if depth > tolerance and local.real > 0.0 and seen > local.real - math.sqrt(
                    depth * (2.0 * radius - depth)) + tolerance:
                figures[k, GOOD] = 0.0
                break


@kernel
def classify_tile(good: bool, circle_misfit: float, line_misfit: float, line_rms: float,
                  circle_rms: float, size: int, chord: float, splittable: bool,
                  circle_tolerance: float, line_tolerance: float, min_segment_length: float,
                  min_cluster_points: int) -> int:
    """CIRCLE, SMALL, SEGMENT or SPLIT for a tile: the split test of R3.

    A circle fit is *good* when every return is within ``circle_tolerance`` of it, its radius
    is at most r_max, its centre lies behind the returns (the surface bulges toward the
    sensor: a concave surface is no disk) and the beams beside it do not see through it
    (``good`` holds all but the first); the tile is *flat* when every return is within
    ``line_tolerance`` of its least-squares line (``line_misfit``). ``chord`` is the distance
    between its first and last return.

    1. Good circle, and not flat or its curvature resolved (line RMS above
       :data:`RESOLVED_RATIO` times the circle RMS): a CIRCLE of the fitted radius.
    2. Flat: a SEGMENT if at least ``min_segment_length`` long, else SMALL, a circle whose
       arc does not determine its radius.
    3. Else SPLIT (two touching disks, a corner, a curved wall), or, when the tile is too
       short to split (fewer than 2·``min_cluster_points`` returns) or not ``splittable``
       (the rounds are used up), the better explanation of the two (a circle if its RMS
       residual is the smaller, else a segment).
    """
    flat = line_misfit <= line_tolerance
    if good and circle_misfit <= circle_tolerance and (
            not flat or line_rms > RESOLVED_RATIO * circle_rms + 1e-9):
        return CIRCLE
    if flat:
        return SEGMENT if chord >= min_segment_length else SMALL
    if splittable and size >= 2 * min_cluster_points:
        return SPLIT
    return CIRCLE if good and circle_rms < line_rms else SEGMENT


@kernel
def cut_index(run: np.ndarray, line_tolerance: float, least: int) -> int:
    """Where to cut a run of returns (index of the first return of the second part).

    Seen from the sensor, where two disks meet, or in a room's corner, the surface turns away
    from it: the most concave return, measured beyond the chord between the returns a quarter
    of the run before and after it, is the place to cut, when it lies more than
    ``line_tolerance`` beyond that chord. Otherwise (a box's corner bulges toward the sensor)
    the cut is at the return farthest from the chord of the whole run (iterative end-point
    fit). Both keep ``least`` returns on either side.
    """
    size = run.shape[0]
    reach = max(least, size // 4)
    if size > 2 * reach:
        best, best_concavity = 0, -math.inf
        for i in range(size - 2 * reach):
            before = run[i]
            chord = run[i + 2 * reach] - before
            flipped = chord.conjugate()
            beyond = (flipped * (run[i + reach] - before)).imag
            sensor = (flipped * -before).imag
            side = 1.0 if sensor > 0.0 else (-1.0 if sensor < 0.0 else 0.0)
            concavity = -beyond * side / max(_norm(chord), 1e-12)
            if concavity > best_concavity:
                best, best_concavity = i, concavity
        if best_concavity > line_tolerance:
            return min(max(reach + best, least), size - least)
    chord = (run[size - 1] - run[0]).conjugate()
    farthest, away = 0, -1.0
    for i in range(size):
        distance = abs((chord * (run[i] - run[0])).imag)
        if distance > away:
            farthest, away = i, distance
    return min(max(farthest, least), size - least)


@kernel
def _kinds(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, figures: np.ndarray,
           splittable: bool, settings: FitSettings) -> np.ndarray:
    """:func:`classify_tile` of every tile."""
    kinds = np.empty(starts.shape[0], dtype=np.int64)
    for k in range(starts.shape[0]):
        chord = abs(points[starts[k] + sizes[k] - 1] - points[starts[k]])
        kinds[k] = classify_tile(
            figures[k, GOOD] > 0.0, figures[k, CIRCLE_MISFIT], figures[k, LINE_MISFIT],
            figures[k, LINE_RMS], figures[k, CIRCLE_RMS], sizes[k], chord, splittable,
            settings.circle_tolerance, settings.line_tolerance, settings.min_segment_length,
            settings.least)
    return kinds


@kernel
def _fits(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, sight: Sight,
          settings: FitSettings) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fit_tiles` of the tiles with the seen-through test (:func:`refute_seen_through`)."""
    shapes, figures = fit_tiles(points, starts, sizes, settings.r_max, settings.iterations,
                                settings.damping)
    refute_seen_through(shapes, figures, starts, sizes, sight, settings.circle_tolerance)
    return shapes, figures


@kernel
def split_tiles(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, sight: Sight,
                settings: FitSettings):
    """The tiles of the clusters ``points[starts[k]:starts[k] + sizes[k]]`` after at most
    ``rounds`` split rounds: (starts, sizes, cluster of each tile, kinds, shapes, figures)
    with the fits of :func:`fit_tiles` and the seen-through test of
    :func:`refute_seen_through`. A round cuts every SPLIT tile in two at :func:`cut_index`
    and fits and classifies the two pieces; a tile's fit and kind depend on its own returns
    only, so the other tiles keep theirs (a kind other than SPLIT does not depend on
    ``splittable``, which is false in the last round).
    """
    cluster = np.arange(starts.shape[0])
    shapes, figures = _fits(points, starts, sizes, sight, settings)
    kinds = _kinds(points, starts, sizes, figures, settings.rounds > 0, settings)
    for round_ in range(1, settings.rounds + 1):
        cuts = 0
        for kind in kinds:
            cuts += kind == SPLIT
        if cuts == 0:
            break
        piece_starts = np.empty(2 * cuts, dtype=np.int64)
        piece_sizes = np.empty(2 * cuts, dtype=np.int64)
        j = 0
        for k in range(kinds.shape[0]):
            if kinds[k] == SPLIT:
                start, size = starts[k], sizes[k]
                cut = cut_index(points[start:start + size], settings.line_tolerance,
                                settings.least)
                piece_starts[j], piece_sizes[j] = start, cut
                piece_starts[j + 1], piece_sizes[j + 1] = start + cut, size - cut
                j += 2
        piece_shapes, piece_figures = _fits(points, piece_starts, piece_sizes, sight, settings)
        piece_kinds = _kinds(points, piece_starts, piece_sizes, piece_figures,
                             round_ < settings.rounds, settings)
        count = kinds.shape[0] + cuts
        new_starts, new_sizes = np.empty(count, dtype=np.int64), np.empty(count, dtype=np.int64)
        new_cluster, new_kinds = np.empty(count, dtype=np.int64), np.empty(count, dtype=np.int64)
        new_shapes = np.empty((count, 3), dtype=np.complex128)
        new_figures = np.empty((count, 6))
        j = piece = 0
        for k in range(kinds.shape[0]):
            if kinds[k] != SPLIT:
                new_starts[j], new_sizes[j], new_kinds[j] = starts[k], sizes[k], kinds[k]
                new_shapes[j], new_figures[j], new_cluster[j] = shapes[k], figures[k], cluster[k]
                j += 1
                continue
            for _ in range(2):
                new_starts[j], new_sizes[j] = piece_starts[piece], piece_sizes[piece]
                new_kinds[j], new_cluster[j] = piece_kinds[piece], cluster[k]
                new_shapes[j], new_figures[j] = piece_shapes[piece], piece_figures[piece]
                j += 1
                piece += 1
        starts, sizes, cluster, kinds = new_starts, new_sizes, new_cluster, new_kinds
        shapes, figures = new_shapes, new_figures
    return starts, sizes, cluster, kinds, shapes, figures


# -- from tiles to shapes: merges, corners, circles, segments -------------------------------
def packed_settings(settings: FitSettings) -> np.ndarray:
    """``settings`` as the float array :func:`perceive` takes (numba types a tuple argument
    field by field on every call, 1.5 µs; an array in one step)."""
    packed = np.array(settings, dtype=float)
    packed.setflags(write=False)
    return packed


@kernel
def unpacked_settings(packed: np.ndarray) -> FitSettings:
    """The :class:`FitSettings` of :func:`packed_settings` (fields in their order)."""
    return FitSettings(packed[0], packed[1], packed[2], packed[3], packed[4], int(packed[5]),
                       packed[6], int(packed[7]), int(packed[8]), packed[9], packed[10],
                       packed[11], int(packed[12]))


@kernel
def tile_shapes(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, sight: Sight,
                settings: FitSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                np.ndarray, int]:
    """Circles and segments (laser frame) of the clusters ``starts``/``sizes``: split,
    classify, merge (R3).

    The split rounds are :func:`split_tiles`'. Then adjacent pieces of one cluster that one
    circle explains are merged back (:func:`_merge_circles`), flat round pieces at a box's
    corner become segments (:func:`_corner_fragments`), adjacent segment pieces meet at
    their corner (:func:`_join_corners`) and collinear segments whose capsules overlap are
    merged (:func:`_merge_segments`), so a straight wall is one capsule. Returns, in scan
    order (by first return), each shape's first return, centre, half axis (0 for a circle)
    and radius (the fitted one for a circle, 0 for a segment), and the number of circles.
    """
    clusters = starts.shape[0]
    starts, sizes, cluster, kinds, shapes, figures = split_tiles(points, starts, sizes, sight,
                                                                 settings)
    if starts.shape[0] > clusters and _any_round(kinds):
        starts, sizes, cluster, kinds, shapes, figures = _merge_circles(
            points, starts, sizes, cluster, kinds, shapes, figures, sight, settings)
    kinds = _corner_fragments(points, starts, sizes, cluster, kinds, shapes, figures, settings)
    count = kinds.shape[0]
    first = np.empty(count, dtype=np.int64)
    centre = np.empty(count, dtype=np.complex128)
    half = np.zeros(count, dtype=np.complex128)
    radius = np.zeros(count)
    circles = 0
    for k in range(count):
        if kinds[k] == CIRCLE or kinds[k] == SMALL:
            first[circles] = starts[k]
            centre[circles], radius[circles] = circle_of_tile(
                points, starts[k], sizes[k], kinds[k], shapes[k], figures[k],
                abs(sight.increment), settings)
            circles += 1
    total = circles
    if total < count:
        ends_a, ends_b, tiles = _join_corners(points, starts, sizes, cluster, kinds, shapes,
                                              settings)
        for start, a, b in _merge_segments(starts, ends_a, ends_b, tiles, settings):
            first[total], centre[total], half[total] = start, 0.5 * (a + b), 0.5 * (b - a)
            total += 1
    order = np.argsort(first[:total])
    return first[order], centre[order], half[order], radius[order], circles


@kernel
def _any_round(kinds: np.ndarray) -> bool:
    """True when some tile is CIRCLE or SMALL."""
    for kind in kinds:
        if kind == CIRCLE or kind == SMALL:
            return True
    return False


@kernel
def _merge_circles(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
                   cluster: np.ndarray, kinds: np.ndarray, shapes: np.ndarray,
                   figures: np.ndarray, sight: Sight, settings: FitSettings):
    """Merge adjacent pieces of one cluster that a single circle explains.

    The splits cut a disk wherever its returns are farthest from a chord, so one disk may end
    up in several pieces, and a piece near its silhouette edge may be nearly flat (a SEGMENT).
    Adjacent pairs of pieces of which at least one is round are fitted as one tile and stay
    joined iff that fit is round by :func:`classify_tile` (splittable: a join is kept only
    when one circle explains it; SPLIT is not round): pairs (0, 1), (2, 3), … and, when none
    of those joins, pairs (1, 2), (3, 4), …; repeated while some join is accepted (each
    accepted join removes a piece, so it ends). Both sets of pairs are fitted in one call.
    Returns the tiles as :func:`split_tiles` does, every kind final (not splittable).
    """
    while True:
        count = kinds.shape[0]
        pairs = np.empty(count, dtype=np.int64)
        found = evens = 0
        for offset in range(2):
            for k in range(offset, count - 1, 2):
                if ((kinds[k] == CIRCLE or kinds[k] == SMALL
                     or kinds[k + 1] == CIRCLE or kinds[k + 1] == SMALL)
                        and cluster[k] == cluster[k + 1]):
                    pairs[found] = k
                    found += 1
            if offset == 0:
                evens = found
        if found == 0:
            break
        pairs = pairs[:found]
        joined_starts = starts[pairs]
        joined_sizes = sizes[pairs] + sizes[pairs + 1]
        joined_shapes, joined_figures = _fits(points, joined_starts, joined_sizes, sight,
                                              settings)
        joined_kinds = _kinds(points, joined_starts, joined_sizes, joined_figures, True,
                              settings)
        accepted = np.full(count, -1)           # tile k → row of its accepted join with k + 1
        any_accepted = False
        for j in range(found):
            if j == evens and any_accepted:
                break                                   # pairs (1, 2), … only when none joined
            if joined_kinds[j] == CIRCLE or joined_kinds[j] == SMALL:
                accepted[pairs[j]] = j
                any_accepted = True
        if not any_accepted:
            break
        keep = 0
        k = 0
        while k < count:
            j = accepted[k]
            if j >= 0:
                starts[keep], sizes[keep] = joined_starts[j], joined_sizes[j]
                shapes[keep], figures[keep] = joined_shapes[j], joined_figures[j]
                k += 2
            else:
                starts[keep], sizes[keep] = starts[k], sizes[k]
                shapes[keep], figures[keep] = shapes[k], figures[k]
                k += 1
            cluster[keep] = cluster[k - 1]
            keep += 1
        starts, sizes, cluster = starts[:keep], sizes[:keep], cluster[:keep]
        shapes, figures = shapes[:keep], figures[:keep]
        kinds = _kinds(points, starts, sizes, figures, False, settings)
    return starts, sizes, cluster, kinds, shapes, figures


@kernel
def _corner_fragments(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
                      cluster: np.ndarray, kinds: np.ndarray, shapes: np.ndarray,
                      figures: np.ndarray, settings: FitSettings) -> np.ndarray:
    """``kinds`` with every flat round tile that meets a neighbouring SEGMENT of its cluster
    at a corner turned into a SEGMENT: the face of a box (or a wall) seen at a grazing angle.

    Seen edge-on, a face shows a few returns beside the corner: a flat run shorter than
    ``min_segment_length_m`` (SMALL), or one whose few returns a circle fits a little better
    than the line (CIRCLE of 4–8 returns, r ≈ 0.1–0.25 m; a CIRCLE of three returns stays:
    the silhouette edge of a disk seen from 2.5 m beside a flat piece of its arc looks the
    same). As a circle its disk bulges sideways past the chord's ends into the free space
    beside the box (measured at the 0.9 m gap between two boxes: up to 15 cm past the side,
    and more once merged with that side), where the robot is meant to pass. The corner test
    is :func:`_join_corners`' (the lines cross within 3·line_residual_m of the return where
    the tiles were cut), the corner must be convex (:func:`_convex`: two disks side by side
    meet at a concave junction) and the tile flat (every return within ``line_residual_m``
    of its line), so round objects stay circles. The segment lies on its returns: the
    capsule still contains the seen surface grown by ρ.
    """
    out = kinds.copy()
    for k in range(kinds.shape[0] - 1):
        j = k + 1
        if cluster[j] != cluster[k] or (kinds[k] != SEGMENT and kinds[j] != SEGMENT):
            continue
        fragment = j if kinds[k] == SEGMENT else k
        kind = kinds[fragment]
        edge_on = kind == SMALL or (kind == CIRCLE and sizes[fragment] >= RESOLVING_RETURNS)
        if not (edge_on and figures[fragment, LINE_MISFIT] <= settings.line_tolerance):
            continue
        left_a, left_b = _segment_ends(points, starts[k], sizes[k], shapes[k])
        right_a, right_b = _segment_ends(points, starts[j], sizes[j], shapes[j])
        met, corner = _crossing(left_a, left_b, right_a, right_b)
        if met and abs(corner - points[starts[j]]) <= 3.0 * settings.line_tolerance \
                and _convex(left_a, left_b, right_a, right_b):
            out[fragment] = SEGMENT
    return out


@kernel
def _convex(left_a: complex, left_b: complex, right_a: complex, right_b: complex) -> bool:
    """Do two consecutive pieces (laser frame, the sensor at 0) meet at a convex corner, the
    corner of a box seen from outside? Their lines cross at :data:`CORNER_SIN` or more (two
    pieces of one arc meet at a shallow angle), and each piece's far end lies beyond the
    other's line from the sensor (at a concave junction, two disks side by side or a room's
    inner corner, it lies on the sensor's side)."""
    u, v = left_b - left_a, right_b - right_a
    if abs((u.conjugate() * v).imag) < CORNER_SIN * abs(u) * abs(v):
        return False
    return (_beyond(left_a, left_b, right_b) and _beyond(right_a, right_b, left_a))


@kernel
def _beyond(a: complex, b: complex, point: complex) -> bool:
    """Does ``point`` lie on the other side of the line ab than the sensor (the origin)?"""
    side = ((b - a).conjugate() * (point - a)).imag
    sensor = ((b - a).conjugate() * -a).imag
    return side * sensor < 0.0


@kernel
def _segment_ends(points: np.ndarray, start: int, size: int,
                  shape: np.ndarray) -> tuple[complex, complex]:
    """End points of a tile's segment: its first and last return projected on its line."""
    mean, d = shape[MEAN], shape[DIRECTION]
    first, last = points[start], points[start + size - 1]
    return (mean + ((first - mean) * d.conjugate()).real * d,
            mean + ((last - mean) * d.conjugate()).real * d)


@kernel
def circle_of_tile(points: np.ndarray, start: int, size: int, kind: int, shape: np.ndarray,
                   figure: np.ndarray, increment: float,
                   settings: FitSettings) -> tuple[complex, float]:
    """Centre and radius of the circle of a CIRCLE or SMALL tile, clamped to [r_min, r_max].

    A CIRCLE keeps its fit; a radius below r_min is grown to it keeping the nearest point of
    the circle (the surface the sensor sees) in place, so the centre moves back. A CIRCLE of
    fewer than :data:`RESOLVING_RETURNS` returns keeps its fit only up to the SMALL radius
    below, else it is built as a SMALL tile (its exact fit is not confirmed by any residual).
    A SMALL tile (a short flat arc, :func:`classify_tile`) does not determine r: any radius
    whose sagitta over the chord L stays within the line tolerance ε fits, i.e.
    r ≥ L²/(8ε) + ε/2. We take the side that keeps more clearance, the LARGER of that bound
    and of the silhouette radius r = d·s/(1 − s), s = sin(α/2), of a disk seen at distance d
    across the tile's angular width α (``increment``: the beam spacing [rad]) widened by one
    beam on each side (its true edges lie between the last return and the next beam), capped
    at r_max; the circle passes through the chord's end points and its centre lies behind
    them, so the seen surface stays where it was seen.
    """
    centre, fitted = shape[CENTRE], figure[RADIUS]
    if kind == CIRCLE and size >= RESOLVING_RETURNS:
        return _grown(centre, fitted, settings.r_min)
    first, last, mean = points[start], points[start + size - 1], shape[MEAN]
    a, b = _segment_ends(points, start, size, shape)        # chord ends on the line
    d = shape[DIRECTION]
    half = 0.5 * abs(b - a)
    tol = settings.line_tolerance
    width = abs(cmath.phase(last * first.conjugate())) + 2.0 * increment
    s = min(math.sin(0.5 * width), MAX_SILHOUETTE_SIN)
    near = min(abs(first), abs(last), abs(mean))
    radius = max(half * half / (2.0 * tol) + 0.5 * tol, near * s / (1.0 - s), half)
    radius = min(max(radius, settings.r_min), settings.r_max)
    if kind == CIRCLE and fitted <= radius:
        return _grown(centre, fitted, settings.r_min)
    mid = 0.5 * (a + b)
    normal = 1j * d if (1j * d * mid.conjugate()).real > 0.0 else -1j * d
    return mid + math.sqrt(max(radius * radius - half * half, 0.0)) * normal, radius


@kernel
def _grown(centre: complex, radius: float, r_min: float) -> tuple[complex, float]:
    """A fitted circle, its radius grown to at least ``r_min`` keeping its point nearest the
    sensor (the seen surface) in place: the centre moves back along its bearing."""
    if radius >= r_min:
        return centre, radius
    return centre + (r_min - radius) * (centre / abs(centre)), r_min


@kernel
def _join_corners(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
                  cluster: np.ndarray, kinds: np.ndarray, shapes: np.ndarray,
                  settings: FitSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The segment pieces (end a, end b, tile) of the SEGMENT tiles; consecutive pieces of
    one cluster meet at the crossing of their lines when it lies within 3·line_residual_m of
    the return where they were cut (a corner of a box or a room), else keep their own end
    points."""
    count = 0
    for kind in kinds:
        count += kind == SEGMENT
    ends_a = np.empty(count, dtype=np.complex128)
    ends_b = np.empty(count, dtype=np.complex128)
    tiles = np.empty(count, dtype=np.int64)
    m = 0
    for k in range(kinds.shape[0]):
        if kinds[k] == SEGMENT:
            ends_a[m], ends_b[m] = _segment_ends(points, starts[k], sizes[k], shapes[k])
            tiles[m] = k
            m += 1
    for m in range(count - 1):
        k, j = tiles[m], tiles[m + 1]
        if j != k + 1 or cluster[j] != cluster[k]:
            continue
        met, corner = _crossing(ends_a[m], ends_b[m], ends_a[m + 1], ends_b[m + 1])
        if met and abs(corner - points[starts[j]]) <= 3.0 * settings.line_tolerance:
            ends_b[m] = corner
            ends_a[m + 1] = corner
    return ends_a, ends_b, tiles


@kernel
def _crossing(a: complex, b: complex, c: complex, d: complex) -> tuple[bool, complex]:
    """(True, intersection) of the lines ab and cd; (False, 0) when they are parallel."""
    u, v = b - a, d - c
    den = (u.conjugate() * v).imag
    if abs(den) <= 1e-12 * _norm(u) * _norm(v):
        return False, 0j
    return True, a + u * ((c - a).conjugate() * v).imag / den


@kernel
def _merge_segments(starts: np.ndarray, ends_a: np.ndarray, ends_b: np.ndarray,
                    tiles: np.ndarray, settings: FitSettings):
    """Merge collinear segments whose capsules overlap (R2: a straight wall is ONE capsule).

    Segments i, j merge when their directions differ by at most ``merge_angle_rad``, both end
    points of each lie within ``line_residual_m`` of the other's line, and the distance between
    the segments is at most 2ρ (their capsules S ⊕ ρ·B̄ overlap). Merging is transitive
    (union-find over the pairs). A merged segment lies on the line through the end points of
    its members fitted by least squares, between the extreme projections of those end points
    (:func:`_span`). Returns (first return, a, b) per merged segment.
    """
    count = tiles.shape[0]
    parent = np.arange(count)
    for i in range(count):
        for j in range(i + 1, count):
            if _collinear(ends_a[i], ends_b[i], ends_a[j], ends_b[j], settings):
                parent[union_root(parent, j)] = union_root(parent, i)
    out = []
    for i in range(count):
        if union_root(parent, i) != i:
            continue                       # i is not its group's first member
        members = np.array([m for m in range(count) if union_root(parent, m) == i])
        start = starts[tiles[members[0]]]
        if members.shape[0] == 1:
            out.append((start, ends_a[i], ends_b[i]))
        else:
            a, b = _span(ends_a[members], ends_b[members])
            out.append((start, a, b))
    return out


@kernel
def _collinear(a: complex, b: complex, c: complex, d: complex,
               settings: FitSettings) -> bool:
    """The merge test of :func:`_merge_segments` for segments s = (a, b) and t = (c, d)."""
    u, v = b - a, d - c
    if not (abs(u) > 0.0 and abs(v) > 0.0):
        return False
    sine = max(-1.0, min(1.0, (u.conjugate() * v).imag / (abs(u) * abs(v))))
    if abs(math.asin(sine)) > settings.merge_angle:
        return False
    tol = settings.line_tolerance
    if max(abs(((c - a) * u.conjugate()).imag), abs(((d - a) * u.conjugate()).imag)) \
            / abs(u) > tol:
        return False
    if max(abs(((a - c) * v.conjugate()).imag), abs(((b - c) * v.conjugate()).imag)) \
            / abs(v) > tol:
        return False
    return segment_gap(a, b, c, d) <= 2.0 * settings.inflation + 1e-9


@kernel
def segment_gap(a: complex, b: complex, c: complex, d: complex) -> float:
    """Distance between the segments [a, b] and [c, d] (0 when they cross); points allowed."""
    met, _ = _crossing(a, b, c, d)
    if met and _straddles(a, b, c, d) and _straddles(c, d, a, b):
        return 0.0
    return min(min(_point_segment(a, c, d), _point_segment(b, c, d)),
               min(_point_segment(c, a, b), _point_segment(d, a, b)))


@kernel
def _straddles(a: complex, b: complex, c: complex, d: complex) -> bool:
    """True when c and d lie on different sides of (or on) the line ab."""
    u = b - a
    return ((c - a) * u.conjugate()).imag * ((d - a) * u.conjugate()).imag <= 0.0


@kernel
def _point_segment(p: complex, a: complex, b: complex) -> float:
    """Distance from p to the segment [a, b]."""
    u = b - a
    length2 = (u * u.conjugate()).real
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((p - a) * u.conjugate()).real / length2))
    return _norm(p - (a + t * u))


@kernel
def _span(ends_a: np.ndarray, ends_b: np.ndarray) -> tuple[complex, complex]:
    """The segment covering collinear members (a, b): least-squares line through their end
    points (weighted by length), from the smallest to the largest projection of those
    points."""
    count = ends_a.shape[0]
    ends = np.empty(2 * count, dtype=np.complex128)
    weights = np.empty(2 * count)
    for m in range(count):
        ends[2 * m], ends[2 * m + 1] = ends_a[m], ends_b[m]
        weights[2 * m] = weights[2 * m + 1] = abs(ends_b[m] - ends_a[m]) + 1e-9
    total = 0.0
    for w in weights:
        total += w
    mean = 0j
    for i in range(2 * count):
        mean += weights[i] * ends[i]
    mean /= total
    s2 = 0j
    for i in range(2 * count):
        s2 += weights[i] * (ends[i] - mean) ** 2
    d = cmath.exp(0.5j * cmath.phase(s2)) if s2 != 0j else 1.0 + 0j
    low, high = math.inf, -math.inf
    for i in range(2 * count):
        along = ((ends[i] - mean) * d.conjugate()).real
        low, high = min(low, along), max(high, along)
    return mean + low * d, mean + high * d
