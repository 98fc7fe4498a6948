"""Splitting clusters of returns into tiles that are one circle or one flat run (R3), compiled.

:func:`split_tiles` runs the split rounds of perception.scan (``_fit_shapes``): every tile (at
first: every cluster) is fitted (:func:`.tile_fit.fit_tiles`, with the seen-through test
:func:`.tile_fit.refute_seen_through`) and classified by :func:`classify_tile`; a tile that
is neither a circle nor flat is cut in two at :func:`cut_index`, for at most ``rounds``
rounds. The merges and the shape builders that follow work on a handful of tiles and stay
in Python (perception.scan).

Tile kinds: CIRCLE, SEGMENT, SPLIT and SMALL (a circle whose arc leaves r open).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel
from .tile_fit import (CIRCLE_MISFIT, CIRCLE_RMS, GOOD, LINE_MISFIT, LINE_RMS, fit_tiles,
                       refute_seen_through)

CIRCLE, SEGMENT, SPLIT, SMALL = 0, 1, 2, 3
#: A flat tile is still a circle when its line fit's RMS residual exceeds the circle fit's by
#: this factor: the arc's curvature is resolved above the noise (an F-test in spirit; for a
#: straight wall both are the noise σ, ratio ≈ 1; an arc of sagitta s gives about
#: sqrt(σ² + s²/12)/σ).
RESOLVED_RATIO = 1.5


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
    with the fits of :func:`.tile_fit.fit_tiles`. A round cuts every SPLIT tile in two at
    :func:`cut_index`; a tile's fit and kind depend on its own returns only, so every round
    refits its tiles (kinds other than SPLIT do not depend on ``splittable``, which is
    false in the last round). The seen-through test looks at the beams ``ranges`` (``beam``,
    ``edge`` and the rest: see :func:`.tile_fit.refute_seen_through`).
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
