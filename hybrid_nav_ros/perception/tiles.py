"""Tiles of lidar returns: their line and circle fits, their kind, their splitting (R3).

Compiled kernels (numba, hybrid_nav_ros/compiled.py), all in this module because they call
one another (numba's cache checks a kernel's own file only).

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
NaN centre) starts from 2m, a point behind its mean.

:func:`split_tiles` runs the split rounds of perception.scan (``_fit_shapes``): every tile (at
first: every cluster) is fitted and classified by :func:`classify_tile` (CIRCLE, SEGMENT,
SPLIT or SMALL, a circle whose arc leaves r open); a tile that is neither a circle nor flat
is cut in two at :func:`cut_index`, for at most ``rounds`` rounds. The merges and the shape
builders that follow work on a handful of tiles and stay in Python (perception.scan).

Points are complex numbers (x + iy) in the laser frame. Each tile's figures depend on its
own returns only (the splits and merges refit just the tiles they make).
"""

from __future__ import annotations

import cmath
import math

import numpy as np

from ..compiled import kernel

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
                        sizes: np.ndarray, ranges: np.ndarray, beam: np.ndarray,
                        edge: np.ndarray, angle_min: float, increment: float, wraps: bool,
                        range_min: float, tolerance: float) -> None:
    """Mark a good circle not good (``figures[k, GOOD]`` = 0, in place) when a beam beside
    its tile passes through it, deeper than ``tolerance``, and sees farther than where it
    would enter the disk: free space where the disk would be, so no disk is there.

    A flat face with one return of the next surface (a box's far corner, the wall behind a
    box) fits a circle of 1 m within the tolerance, yet the beams beside it see through that
    circle by 0.3–0.6 m; the beams beside a real disk graze it at most (its silhouette lies
    between the last return and the next beam), and a beam stopped nearer (an occluder)
    refutes nothing. The beam beside a tile's end return is looked at only when that return
    ends its cluster on that side (``edge`` flags per return, ``beam`` its beam number in
    ``ranges``): inside a cluster it is a return of the same surface. A NaN beam says
    nothing; past the end of a scan that is not a full circle (``wraps``) there is none;
    −inf is a return at ``range_min``.
    """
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
                if not wraps:
                    continue
                b %= count
            seen = ranges[b]
            if math.isnan(seen):
                continue
            if seen == -math.inf:
                seen = range_min
            angle = angle_min + b * increment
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
            concavity = -beyond * side / max(abs(chord), 1e-12)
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
           splittable: bool, circle_tolerance: float, line_tolerance: float,
           min_segment_length: float, least: int) -> np.ndarray:
    """:func:`classify_tile` of every tile."""
    kinds = np.empty(starts.shape[0], dtype=np.int64)
    for k in range(starts.shape[0]):
        chord = abs(points[starts[k] + sizes[k] - 1] - points[starts[k]])
        kinds[k] = classify_tile(
            figures[k, GOOD] > 0.0, figures[k, CIRCLE_MISFIT], figures[k, LINE_MISFIT],
            figures[k, LINE_RMS], figures[k, CIRCLE_RMS], sizes[k], chord, splittable,
            circle_tolerance, line_tolerance, min_segment_length, least)
    return kinds


@kernel
def split_tiles(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
                ranges: np.ndarray, beam: np.ndarray, edge: np.ndarray, angle_min: float,
                increment: float, wraps: bool, range_min: float, r_max: float,
                circle_tolerance: float, line_tolerance: float, min_segment_length: float,
                least: int, rounds: int, iterations: int, damping: float):
    """The tiles of the clusters ``points[starts[k]:starts[k] + sizes[k]]`` after at most
    ``rounds`` split rounds: (starts, sizes, cluster of each tile, kinds, shapes, figures)
    with the fits of :func:`fit_tiles`. A round cuts every SPLIT tile in two at
    :func:`cut_index`; a tile's fit and kind depend on its own returns only, so every round
    refits its tiles (kinds other than SPLIT do not depend on ``splittable``, which is
    false in the last round). The seen-through test looks at the beams ``ranges`` (``beam``,
    ``edge`` and the rest: see :func:`refute_seen_through`).
    """
    cluster = np.arange(starts.shape[0])
    round_ = 0
    while True:
        shapes, figures = fit_tiles(points, starts, sizes, r_max, iterations, damping)
        refute_seen_through(shapes, figures, starts, sizes, ranges, beam, edge, angle_min,
                            increment, wraps, range_min, circle_tolerance)
        kinds = _kinds(points, starts, sizes, figures, round_ < rounds, circle_tolerance,
                       line_tolerance, min_segment_length, least)
        cuts = 0
        for k in range(kinds.shape[0]):
            cuts += kinds[k] == SPLIT
        if cuts == 0:
            return starts, sizes, cluster, kinds, shapes, figures
        round_ += 1
        count = starts.shape[0] + cuts
        new_starts = np.empty(count, dtype=np.int64)
        new_sizes = np.empty(count, dtype=np.int64)
        new_cluster = np.empty(count, dtype=np.int64)
        j = 0
        for k in range(kinds.shape[0]):
            start, size = starts[k], sizes[k]
            if kinds[k] == SPLIT:
                cut = cut_index(points[start:start + size], line_tolerance, least)
                new_starts[j], new_sizes[j], new_cluster[j] = start, cut, cluster[k]
                j += 1
                start, size = start + cut, size - cut
            new_starts[j], new_sizes[j], new_cluster[j] = start, size, cluster[k]
            j += 1
        starts, sizes, cluster = new_starts, new_sizes, new_cluster
