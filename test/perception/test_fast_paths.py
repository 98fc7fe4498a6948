"""The shortcuts taken for speed give the results of the work they skip.

* Tracker: one compiled pass (perception.tracker._update_tracks) sweeps for candidate pairs
  instead of costing all of them and keeps its tracks in arrays; its ids, shapes and
  velocities must equal those of a straightforward tracker (every pair costed in Python,
  sorted, matched greedily, filtered as the module docstring says) on recorded scans, on a
  crowd of capsules and on grid detections with tied costs.
"""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.perception.lidar_fit import segment_gap
from hybrid_nav_ros.perception.scan import ScanParams, extract_obstacles
from hybrid_nav_ros.perception.tracker import VELOCITY_TIME_S, ObstacleTracker

from .lidar import RANGE_MAX, RANGE_MIN, box, cast, circle, increment, segment


# -- tracker --------------------------------------------------------------------------------
class ReferenceTracker:
    """The tracker as the module docstring states it, in plain Python: every track ×
    detection pair costed, the pairs within the gate sorted as (cost, row, column) and
    matched greedily, then the alpha-beta filter."""

    def __init__(self, params: ScanParams) -> None:
        self.params = params
        self.tracks: list[dict] = []
        self.next_id = 0

    def update(self, found: Obstacles, radius: float, t: float, origin) -> None:
        gate = self.params.association_radius(radius)
        shapes = [(complex(*c), complex(*h), r) for c, h, r in
                  zip(found.centres, found.half_axes, found.radii)]
        for track in self.tracks:
            track['dt'] = max(0.0, t - track['t']) if track['t'] is not None else 0.0
            track['predicted'] = track['centre'] + track['velocity'] * track['dt']
        pairs = sorted((cost, row, col) for row, track in enumerate(self.tracks)
                       for col, shape in enumerate(shapes)
                       if (cost := self.cost(track, *shape, gate)) <= gate)
        matched: dict[int, int] = {}
        for _, row, col in pairs:
            if row not in matched and col not in matched.values():
                matched[row] = col
        live = []
        for row, track in enumerate(self.tracks):
            if row in matched:
                self.correct(track, *shapes[matched[row]], t, complex(*origin))
            elif track['missed'] < self.params.max_missed_scans:
                track['missed'] += 1
            else:
                continue
            live.append(track)
        for col, (c, h, r) in enumerate(shapes):
            if col not in matched.values():
                live.append({'id': self.next_id, 'centre': c, 'half': h, 'radius': r,
                             'velocity': 0j, 't': t, 'missed': 0})
                self.next_id += 1
        self.tracks = live

    @staticmethod
    def cost(track: dict, c: complex, h: complex, r: float, gate: float) -> float:
        p, g = track['predicted'], track['half']
        if g == 0 and h == 0:
            return abs(p - c)
        gap = segment_gap(p - g, p + g, c - h, c + h)
        if g != 0 and h != 0:
            return gap + 2.0 * gate * abs((g.conjugate() * h).imag) / (abs(g) * abs(h))
        return abs(gap - abs(track['radius'] - r))

    def correct(self, track: dict, c: complex, h: complex, r: float, t: float,
                viewpoint: complex) -> None:
        dt, predicted = track['dt'], track['predicted']
        alpha = self.params.track_gain
        beta = min(self.params.velocity_gain, dt / VELOCITY_TIME_S) if dt > 0.0 else 0.0
        innovation = c - predicted
        if h == 0 and track['half'] == 0:
            if dt > 0.0:
                sight = c - viewpoint
                shift = (r - track['radius']) * sight / abs(sight)
                track['velocity'] += (beta / dt) * (innovation - shift)
            track['centre'] = predicted + alpha * innovation
            track['radius'] += alpha * (r - track['radius'])
        else:
            if (h * track['half'].conjugate()).real < 0.0:
                h = -h
            axis = h if h != 0 else track['half']
            normal = 1j * axis / abs(axis)
            speed = (track['velocity'] * normal.conjugate()).real
            if dt > 0.0:
                speed += (beta / dt) * (innovation * normal.conjugate()).real
            track['centre'], track['half'], track['radius'] = c, h, r
            track['velocity'] = speed * normal
        track['missed'], track['t'] = 0, t


def recorded_detections() -> list[tuple[Obstacles, float, tuple[float, float]]]:
    """(detections, time, robot position) of 120 noisy scans at 10 Hz while the robot drives
    past a box, a wall and a post and two people walk across, one along the wall."""
    rng = np.random.default_rng(5)
    fixed = [*box((2.5, 1.0), 0.8, 0.5, 0.3), segment((-1.0, -1.2), (5.0, -1.2)),
             circle((1.5, 0.2), 0.1)]
    out = []
    for k in range(120):
        t = 0.1 * k
        pose = (0.03 * k, 0.0, 0.01 * k)
        people = [circle((3.5 - 0.4 * t, -0.8), 0.2), circle((1.0, 2.0 - 0.3 * t), 0.25)]
        ranges = cast(fixed + people, pose, sigma=0.01, dropout=0.05, rng=rng)
        found = extract_obstacles(ranges, -math.pi, increment(), RANGE_MIN, RANGE_MAX, pose,
                                  ScanParams(), inflation=0.23).obstacles
        out.append((found, t, pose[:2]))
    return out


def crowd_detections() -> list[tuple[Obstacles, float, tuple[float, float]]]:
    """(detections, time, robot position) of 40 updates of about 60 jittered capsules packed
    into 4 m × 4 m (many pairs near in x, within the gate of several tracks), a fifth of them
    missing each update, some flipping between disk and segment or reversing their axis."""
    rng = np.random.default_rng(9)
    centres = rng.uniform(0.0, 4.0, (60, 2))
    halves = np.where(rng.random((60, 1)) < 0.5, rng.uniform(-1.0, 1.0, (60, 2)), 0.0)
    radii = rng.uniform(0.2, 0.4, 60)
    out = []
    for k in range(40):
        seen = rng.random(60) > 0.2
        h = halves * np.where(rng.random((60, 1)) < 0.1, -1.0, 1.0)
        h = np.where(rng.random((60, 1)) < 0.05, 0.0, h)
        found = Obstacles(centres[seen] + rng.normal(0.0, 0.05, (int(seen.sum()), 2)),
                          radii[seen] + rng.normal(0.0, 0.01, int(seen.sum())), (),
                          h[seen])
        out.append((found, 0.1 * k, (-1.0, 2.0)))
    return out


def tied_detections() -> list[tuple[Obstacles, float, tuple[float, float]]]:
    """(detections, time, robot position) of 30 updates of disks on a 0.25 m grid, each
    shifted by 0 or ±0.125 m in x and y and a fifth of them missing: dyadic figures, so a
    detection halfway between two tracks is at exactly equal costs from both (ties)."""
    rng = np.random.default_rng(4)
    grid = np.array([(0.25 * i, 0.25 * j) for i in range(6) for j in range(6)])
    out = []
    for k in range(30):
        seen = rng.random(len(grid)) > 0.2
        shift = rng.choice([-0.125, 0.0, 0.125], size=(int(seen.sum()), 2))
        found = Obstacles(grid[seen] + shift, np.full(int(seen.sum()), 0.5))
        out.append((found, 0.1 * k, (-1.0, 0.0)))
    return out


@pytest.mark.parametrize('sequence, params', [
    (recorded_detections, ScanParams()), (crowd_detections, ScanParams()),
    (tied_detections, ScanParams(velocity_gain=0.0))])    # no velocity: the ties stay exact
def test_tracker_equals_the_straightforward_reference(sequence, params):
    tracker, reference = ObstacleTracker(params), ReferenceTracker(params)
    for found, t, origin in sequence():
        out = tracker.update(found, 0.5, t, origin=origin)
        reference.update(found, 0.5, t, origin)
        tracks = reference.tracks
        assert out.ids == tuple(track['id'] for track in tracks)
        for got, key in [(out.centres, 'centre'), (out.half_axes, 'half'),
                         (tracker.velocities(), 'velocity')]:
            want = np.array([[track[key].real, track[key].imag] for track in tracks])
            np.testing.assert_allclose(got, want.reshape(-1, 2), rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(out.radii, [track['radius'] for track in tracks],
                                   rtol=0.0, atol=1e-12)
        disk = ~out.half_axes.any(axis=1)
        speeds = np.hypot(*tracker.velocities()[disk].T)
        assert tracker.fastest_disk_speed == pytest.approx(
            speeds.max() if disk.any() else -math.inf, abs=1e-12)
    assert reference.next_id > len(reference.tracks)          # tracks came and went
