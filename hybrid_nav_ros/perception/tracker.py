"""Obstacle tracking across scans: stable ids for detections (controller.md §5.2 "Obstacle
identity").

The automaton keys its frozen frame ℓ on an obstacle id, so a detection must keep its id
from one scan to the next while the obstacle stays in view.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .scan import ScanParams
from ..control.geometry import Obstacles
from ..errors import HybridNavError

#: The tracker pairs tracks and detections in Python scalars up to this many pairs, in numpy
#: beyond (where numpy's per-call overhead is paid back; measured crossover about 15 × 15).
PYTHON_PAIRS = 150


@dataclass(slots=True)
class _Track:
    """One tracked obstacle: fixed id, filtered centre, consecutive updates without a match."""

    id: int
    centre: complex
    missed: int = 0


class ObstacleTracker:
    """Stable integer ids for obstacle detections across scans (controller.md §5.2 "Obstacle
    identity").

    Each :meth:`update` associates detections with tracks by greedy global nearest neighbour
    (closest pair first) within ``params.association_radius(b_o)``; a matched track moves its
    centre toward the detection by ``track_gain``; an unmatched detection opens a track with a
    new id (ids are never reused); a track unmatched for more than ``max_missed_scans`` updates
    is dropped, and until then it is still reported at its last centre (an obstacle hidden for a
    few scans, or lost to dropouts, keeps its id and is not forgotten). Works the same for
    centres from :func:`extract_obstacles` and for externally supplied ones (``PoseArray``).

    Call :meth:`update` only with usable detections: after a failed scan skip the update (the
    controller stops anyway), so tracks are not aged by a broken sensor.
    """

    def __init__(self, params: ScanParams | None = None) -> None:
        self.params = params if params is not None else ScanParams()
        self._tracks: list[_Track] = []
        self._next_id = 0

    def set_params(self, params: ScanParams) -> None:
        """Use new parameters from the next update on; tracks are kept."""
        self.params = params

    def reset(self) -> None:
        """Forget every track; ids keep increasing, so old ids are never handed out again."""
        self._tracks = []

    def update(self, detections: Sequence[Sequence[float]] | np.ndarray,
               radius: float) -> Obstacles:
        """Associate ``detections`` ((k, 2) odom centres) and return the live tracks.

        The result holds every live track sorted by id, with radii = ``radius`` (the
        controller's b_o). Raises :class:`HybridNavError` for non-finite detections or radius,
        leaving the tracks untouched.
        """
        found = np.asarray(detections, dtype=float).reshape(-1, 2)
        if not (math.isfinite(radius) and radius > 0.0):
            raise HybridNavError(f'tracker: radius must be finite and > 0, got {radius!r}')
        points = [complex(x, y) for x, y in found.tolist()]
        if not all(map(cmath.isfinite, points)):
            raise HybridNavError('tracker: detections must be finite')
        params = self.params
        matched = self._associate(points, params.association_radius(radius))
        gain, live = params.track_gain, []
        for row, track in enumerate(self._tracks):
            detection = matched.get(row)
            if detection is not None:
                track.centre += gain * (points[detection] - track.centre)
                track.missed = 0
            elif track.missed < params.max_missed_scans:
                track.missed += 1
            else:
                continue                                   # missed too often: dropped
            live.append(track)
        if len(matched) < len(points):
            used = set(matched.values())
            for j, point in enumerate(points):
                if j not in used:
                    live.append(_Track(self._next_id, point))
                    self._next_id += 1
        self._tracks = live
        return self.obstacles(radius)

    def obstacles(self, radius: float) -> Obstacles:
        """The live tracks as :class:`Obstacles` of safety radius ``radius``, sorted by id."""
        tracks = self._tracks
        centres = np.array([t.centre for t in tracks], dtype=complex).view(float).reshape(-1, 2)
        return Obstacles.trusted(centres, np.array([float(radius)] * len(tracks)),
                                 tuple([t.id for t in tracks]))

    def _associate(self, points: list[complex], gate: float) -> dict[int, int]:
        """Track row → detection index, closest pairs first, each side used at most once."""
        matched: dict[int, int] = {}
        taken: set[int] = set()
        for _, row, det in self._gated_pairs(points, gate):
            if row not in matched and det not in taken:
                matched[row] = det
                taken.add(det)
        return matched

    def _gated_pairs(self, points: list[complex],
                     gate: float) -> list[tuple[float, int, int]]:
        """(distance, track row, detection index) of the pairs within ``gate``, closest first,
        ties in (track, detection) order.

        A scan has a handful of tracks and detections: Python scalars then cost about 0.1 µs
        a pair (3 µs for 4 × 4); numpy's fixed per-call overhead pays back beyond
        :data:`PYTHON_PAIRS` pairs (a whole update at 40 × 40: 47 µs, 165 µs with Python pairs).
        """
        if len(self._tracks) * len(points) <= PYTHON_PAIRS:
            return sorted((distance, row, col)
                          for row, track in enumerate(self._tracks)
                          for col, point in enumerate(points)
                          if (distance := abs(track.centre - point)) <= gate)
        centres = np.array([t.centre for t in self._tracks], dtype=complex)
        dist = np.abs(centres[:, None] - np.array(points, dtype=complex)[None, :])
        rows, cols = np.nonzero(dist <= gate)
        order = np.argsort(dist[rows, cols], kind='stable')
        return list(zip(dist[rows, cols][order].tolist(), rows[order].tolist(),
                        cols[order].tolist()))
