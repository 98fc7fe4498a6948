"""Exact shortest path among disjoint disks against hand-computed lengths."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.errors import HybridNavError
from hybrid_nav_ros.planning.shortest_path import shortest_path, shortest_path_length
from hybrid_nav_ros.sim.closed_loop import segment_clearance


def disks(*specs):
    """Obstacles from (cx, cy, r) triples."""
    return Obstacles(np.array([s[:2] for s in specs], float).reshape(-1, 2),
                     np.array([s[2] for s in specs], float))


FINE = 1e-3      # arc sampling step [m]; chords then cut at most ~(2e-3)²/(8r) into a disk


def polyline_clearance(points, obstacles):
    return min(segment_clearance(a, b, obstacles) for a, b in zip(points, points[1:]))


def test_no_obstacle_is_the_straight_line():
    assert shortest_path_length((0.0, 0.0), (3.0, 4.0), Obstacles()) == pytest.approx(5.0)


def test_disk_off_the_segment_does_not_lengthen_it():
    assert shortest_path_length((0, 0), (4, 0), disks((2, 1.5, 1.0))) == pytest.approx(4.0)


@pytest.mark.parametrize('a, r', [(2.0, 1.0), (1.5, 0.3), (5.0, 4.9)])
def test_one_disk_centred_on_the_segment(a, r):
    # Start (−a, 0), goal (a, 0), disk at 0: two tangents of length √(a² − r²); the tangent
    # points sit at angle acos(r/a) from the axis, so the arc between them spans π − 2acos(r/a).
    expected = 2.0 * math.sqrt(a * a - r * r) + r * (math.pi - 2.0 * math.acos(r / a))
    path = shortest_path((-a, 0.0), (a, 0.0), disks((0.0, 0.0, r)), arc_step=FINE)
    assert path.length == pytest.approx(expected, rel=1e-12)
    assert polyline_clearance(path.points, disks((0.0, 0.0, r))) >= -1e-5


def test_two_disks_in_line_use_the_outer_bitangent():
    # Disks (±b, 0) of radius r on the axis between (−a, 0) and (a, 0), d = a − b: tangent
    # √(d² − r²), arc from the tangent point (angle π − acos(r/d) about the centre) to the
    # top (π/2), the outer bitangent y = r of length 2b, then the mirror image.
    a, b, r = 4.0, 1.0, 0.5
    d = a - b
    expected = 2.0 * math.sqrt(d * d - r * r) + 2.0 * r * (math.pi / 2 - math.acos(r / d)) \
        + 2.0 * b
    obs = disks((-b, 0.0, r), (b, 0.0, r))
    path = shortest_path((-a, 0.0), (a, 0.0), obs, arc_step=FINE)
    assert path.length == pytest.approx(expected, rel=1e-12)
    assert polyline_clearance(path.points, obs) >= -1e-5


def test_symmetric_gap_wide_enough_is_straight_and_blocked_gap_goes_around():
    wide = disks((0.0, 0.6, 0.5), (0.0, -0.6, 0.5))
    assert shortest_path_length((-2, 0), (2, 0), wide) == pytest.approx(4.0)
    # Disks touching the axis from both sides at 1e-3 apart would block it; disjoint disks
    # that overlap the axis force a detour around one of them (same length either way).
    shut = disks((0.0, 0.45, 0.5), (0.0, -0.56, 0.5))
    length = shortest_path_length((-2, 0), (2, 0), shut)
    assert length > 4.0
    mirrored = disks((0.0, -0.45, 0.5), (0.0, 0.56, 0.5))
    assert shortest_path_length((-2, 0), (2, 0), mirrored) == pytest.approx(length, rel=1e-12)


def test_inner_bitangent_when_disks_sit_on_opposite_sides():
    # (−1, 0.4) and (1, −0.4), r = 0.5, both cut the axis from (−3, 0) to (3, 0). Weaving
    # (below the first, above the second, along their inner bitangent) is shorter than
    # passing both on one side, which costs at least the one-side detour around each.
    obs = disks((-1.0, 0.4, 0.5), (1.0, -0.4, 0.5))
    path = shortest_path((-3.0, 0.0), (3.0, 0.0), obs, arc_step=FINE)
    pts = path.points
    assert np.interp(-1.0, pts[:, 0], pts[:, 1]) <= 0.4 - 0.5 + 1e-6
    assert np.interp(1.0, pts[:, 0], pts[:, 1]) >= -0.4 + 0.5 - 1e-6
    assert 6.0 < path.length
    assert polyline_clearance(pts, obs) >= -1e-5
    # The polyline is the path: its length equals the graph length up to arc sampling.
    poly = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    assert poly == pytest.approx(path.length, rel=1e-5)


def test_random_layouts_are_never_shorter_than_the_line_and_stay_outside():
    rng = np.random.default_rng(3)
    for _ in range(20):
        centres = rng.uniform(-2, 2, (6, 2))
        obs = disks(*[(c[0], c[1], 0.25) for c in centres
                      if np.min(np.hypot(*(centres - c).T)[np.hypot(*(centres - c).T) > 0],
                                initial=9) > 0.6 and math.dist(c, (-3, 0)) > 0.3
                      and math.dist(c, (3, 0)) > 0.3])
        path = shortest_path((-3.0, 0.0), (3.0, 0.0), obs, arc_step=FINE)
        assert path.length >= 6.0 - 1e-12
        assert polyline_clearance(path.points, obs) >= -1e-5


def test_bad_input_is_rejected():
    with pytest.raises(HybridNavError, match='inside'):
        shortest_path((0, 0), (3, 0), disks((0, 0, 0.5)))
    with pytest.raises(HybridNavError, match='disjoint'):
        shortest_path((-3, 0), (3, 0), disks((0, 0, 0.5), (0.8, 0, 0.5)))
