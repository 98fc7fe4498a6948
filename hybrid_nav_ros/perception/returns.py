"""One compiled pass over a scan's beams: REP-117 validity, the returns, the cluster links.

:func:`scan_returns` walks the beams once and gives what perception.scan builds on:

* each beam's kind per REP-117 (controller.md §8.4): a *return* iff
  ``range_min <= r <= range_max``; ``-inf`` ("too close to measure") a return at
  ``range_min``; ``+inf`` and finite ranges beyond ``range_max`` *no return* (free space);
  NaN and finite ranges below ``range_min`` *invalid* (no information);
* every return as a point ``r·e^{iθ}`` of the laser frame, θ = angle_min + i·angle_increment
  (the ray count is the truth, angle_max is never read: :func:`beam_directions`), with its
  beam number;
* the *breaks* of the clustering rule (perception.scan ``_clusters``): consecutive returns
  ``steps`` beams apart stay linked iff at most ``max_dropout_beams`` of the beams between
  them are no-returns (invalid beams never break a link) and their points are at most
  ``cluster_gap_m·steps`` apart; a break is the index of the return that starts a new run.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..compiled import kernel

#: Entries of the counts array of :func:`scan_returns`.
NAN_BEAMS, TOO_CLOSE_BEAMS, INVALID_BEAMS, INVALID_AROUND = range(4)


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
                    or abs(point - points[found - 1]) > gap * steps):
                breaks[broken] = found
                broken += 1
        points[found], beam[found], too_close[found] = point, i, close
        found += 1
        invalid_since = 0
    counts[INVALID_AROUND] += invalid_since
    return (points[:found], beam[:found], too_close[:found], breaks[:broken], counts)


@functools.lru_cache(maxsize=8)
def beam_directions(angle_min: float, angle_increment: float, beams: int) -> np.ndarray:
    """Unit vectors e^{iθ_i} of the beams, θ_i = angle_min + i·angle_increment (cached: a
    lidar sends the same header every scan)."""
    directions = np.exp(1j * (angle_min + angle_increment * np.arange(beams)))
    directions.setflags(write=False)
    return directions
