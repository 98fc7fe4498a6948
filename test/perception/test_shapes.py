"""Physical shapes from the scan (R3): radius per circle, walls, corners, boxes, dropouts;
capsule tracking with velocities and bounded work.

Scans come from test/perception/lidar.py (an independent numpy ray-caster of physical circles
and segments), full circle, 360 beams unless stated, σ = 1 cm where noisy.
"""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.errors import ParameterError
from hybrid_nav_ros.perception.scan import ScanError, ScanParams, extract_obstacles
from hybrid_nav_ros.perception.tracker import ObstacleTracker

from .lidar import RANGE_MAX, RANGE_MIN, box, cast, circle, increment, segment

RHO = 0.23                                   # TurtleBot scale: 0.18 m body + 5 cm margin


def extract(ranges, pose=(0.0, 0.0, 0.0), params=None, beams=360):
    return extract_obstacles(ranges, -math.pi, increment(beams), RANGE_MIN, RANGE_MAX, pose,
                             params or ScanParams(), inflation=RHO)


# -- circles: a radius per object ----------------------------------------------------------------
@pytest.mark.parametrize('radius, distance, tolerance', [
    (0.05, 0.8, 0.03), (0.1, 1.0, 0.03), (0.3, 2.0, 0.03), (0.5, 2.5, 0.04),
    (0.8, 3.0, 0.04), (1.0, 3.0, 0.05)])
def test_circle_fit_recovers_radii_from_partial_arcs(radius, distance, tolerance):
    # the lidar sees the arc facing it (a partial arc: less than half the circle), σ = 1 cm,
    # 1440 beams (0.25°) so that a 5 cm leg gives enough returns; 20 bearings each.
    # Tolerance on |r̂ − r| as stated; the surface (centre distance − r̂) within 2.5 cm
    rng = np.random.default_rng(int(radius * 100))
    for bearing in rng.uniform(-math.pi, math.pi, 20):
        centre = ((distance + radius) * math.cos(bearing), (distance + radius) * math.sin(bearing))
        ranges = cast([circle(centre, radius)], beams=1440, sigma=0.01, rng=rng)
        res = extract(ranges, beams=1440)
        assert res.circles == 1 and res.segments == 0, (radius, bearing)
        fitted = res.obstacles.radii[0] - RHO
        assert abs(fitted - radius) < tolerance, (radius, bearing, fitted)
        assert abs(np.hypot(*res.centres[0]) - fitted - distance) < 0.025


def test_radius_is_clamped_to_the_limits_keeping_the_surface():
    params = ScanParams(r_min_m=0.15)
    ranges = cast([circle((1.1, 0.0), 0.1)], beams=1440)
    res = extract(ranges, params=params, beams=1440)
    assert res.obstacles.radii[0] == pytest.approx(0.15 + RHO)
    assert res.centres[0][0] - 0.15 == pytest.approx(1.0, abs=0.005)     # surface kept


def test_a_circle_larger_than_r_max_is_covered_by_segments_on_its_surface():
    ranges = cast([circle((3.0, 0.0), 1.2)], sigma=0.01, rng=np.random.default_rng(1))
    res = extract(ranges, params=ScanParams(r_max_m=1.0))
    assert res.circles == 0 and res.segments >= 2
    for a, b in zip(res.obstacles.segment_starts, res.obstacles.segment_ends):
        for p in (a, b):
            assert abs(np.hypot(p[0] - 3.0, p[1]) - 1.2) < 0.06


def test_tolerances_not_below_rho_are_rejected_with_the_reason():
    # a return may lie a residual tolerance outside its shape: with a tolerance >= ρ it could
    # lie outside the capsule, and the controller would keep less than the margin from it
    params = ScanParams(line_residual_m=0.25)
    with pytest.raises(ParameterError, match='line_residual_m.*inflation'):
        params.check_inflation(RHO)
    with pytest.raises(ScanError, match='line_residual_m'):
        extract(cast([circle((2.0, 0.0), 0.3)]), params=params)
    params.check_inflation(0.0)                      # ρ applied elsewhere: nothing to check
    ScanParams().check_inflation(RHO)


def test_every_capsule_holds_the_seen_surface_grown_by_rho():
    # safe by construction: each return lies inside its capsule shrunk by ρ (within noise)
    rng = np.random.default_rng(5)
    shapes = [circle((1.0, 0.6), 0.05), circle((2.0, -0.5), 0.3), circle((-1.5, 1.0), 0.8),
              segment((-1.0, -2.0), (2.0, -2.0))]
    ranges = cast(shapes, sigma=0.01, rng=rng)
    res = extract(ranges)
    theta = -math.pi + increment() * np.arange(360)
    ok = np.isfinite(ranges)
    points = np.c_[ranges[ok] * np.cos(theta[ok]), ranges[ok] * np.sin(theta[ok])]
    inside = np.array([res.obstacles.distances(p).min() + RHO for p in points])
    assert inside.max() < 0.03


# -- dropouts ------------------------------------------------------------------------------------
@pytest.mark.parametrize('seed', range(10))
def test_five_percent_dropouts_do_not_split_obstacles(seed):
    rng = np.random.default_rng(seed)
    shapes = [circle((1.5, 0.8), 0.3), circle((-1.0, 1.5), 0.1), circle((0.5, -2.0), 0.8)]
    ranges = cast(shapes, sigma=0.01, dropout=0.05, rng=rng)
    res = extract(ranges)
    assert res.clusters == 3 and res.circles == 3 and res.segments == 0


# -- segments: walls, corners, boxes ------------------------------------------------------------
@pytest.mark.parametrize('seed', range(10))
def test_a_straight_wall_gives_one_capsule(seed):
    # 4 m wall 1.5 m ahead, σ = 1 cm, 5 % dropouts. Tolerances: end points within 10 cm of
    # the last visible wall points, offset of the line within 1 cm, one capsule of radius ρ
    rng = np.random.default_rng(seed)
    ranges = cast([segment((1.5, -2.0), (1.5, 2.0))], sigma=0.01, dropout=0.05, rng=rng)
    res = extract(ranges)
    assert len(res.obstacles) == 1 and res.segments == 1
    a, b = sorted([res.obstacles.segment_starts[0], res.obstacles.segment_ends[0]],
                  key=lambda p: p[1])
    assert abs(a[0] - 1.5) < 0.01 and abs(b[0] - 1.5) < 0.01
    assert abs(a[1] + 2.0) < 0.1 and abs(b[1] - 2.0) < 0.1
    assert res.obstacles.radii[0] == RHO


def test_a_wall_seen_through_a_gap_between_legs_is_still_one_capsule():
    # a leg in front hides part of the wall: two clusters of one line, merged (capsules overlap)
    ranges = cast([segment((2.0, -2.0), (2.0, 2.0)), circle((1.0, 0.0), 0.05)])
    res = extract(ranges)
    assert res.segments == 1 and res.circles == 1


def test_parallel_walls_apart_stay_two():
    ranges = cast([segment((1.5, -2.0), (1.5, -0.3)), segment((1.5, 0.3), (1.5, 2.0))])
    res = extract(ranges, params=ScanParams())
    # 0.6 m gap > 2ρ = 0.46 m: the robot fits through, the pieces must not merge
    assert res.segments == 2


@pytest.mark.parametrize('seed', range(5))
def test_an_l_corner_gives_two_segments_meeting_at_the_corner(seed):
    rng = np.random.default_rng(seed)
    ranges = cast([segment((1.5, -1.5), (1.5, 1.0)), segment((-1.0, 1.0), (1.5, 1.0))],
                  sigma=0.01, dropout=0.05, rng=rng)
    res = extract(ranges)
    assert res.segments == 2 and res.circles == 0
    ends = np.vstack((res.obstacles.segment_starts, res.obstacles.segment_ends))
    assert np.hypot(*(ends - (1.5, 1.0)).T).min() < 0.05


@pytest.mark.parametrize('yaw', [0.0, 0.3, 0.8])
def test_a_box_gives_at_most_four_sides(yaw):
    rng = np.random.default_rng(3)
    ranges = cast(box((2.0, 0.3), 0.8, 0.5, yaw), sigma=0.01, dropout=0.05, rng=rng)
    res = extract(ranges)
    assert 1 <= res.segments <= 4 and res.circles == 0
    for a, b in zip(res.obstacles.segment_starts, res.obstacles.segment_ends):
        for p in (a, b):                    # every end point on the box outline
            local = complex(*(p - (2.0, 0.3))) * complex(math.cos(yaw), -math.sin(yaw))
            edge = max(abs(local.real) - 0.4, abs(local.imag) - 0.25)
            assert abs(edge) < 0.05


CORRIDOR_BOX = [segment((-1.0, 0.75), (8.0, 0.75)), segment((-1.0, -0.75), (8.0, -0.75))] \
    + box((3.3, 0.4), 0.6, 0.6)                         # tb_corridor_box: a 0.85 m gap


def test_a_box_against_a_wall_is_rarely_a_large_circle():
    # tb_corridor_box seen on the way to its gap, σ = 1 cm, 5 % dropouts, 110 scans. The
    # box's face plus one return of the wall behind its top corner (or its bottom side seen
    # edge-on) fitted circles of 0.6–1.2 m that closed the corridor: 14 of these scans before
    # (43 of 60 from the start pose). Now the beams beside such a circle see through it and
    # three returns never make a circle larger than a small one: 2 of 110 (measured; the rest
    # is a face whose last return is the wall's, which no residual test tells from an arc)
    big = 0
    for seed in range(5):
        rng = np.random.default_rng(seed)
        for x in np.arange(0.0, 2.6, 0.25):
            for y in (0.0, -0.3):
                pose = (float(x), y, 0.0)
                res = extract(cast(CORRIDOR_BOX, pose=pose, sigma=0.01, dropout=0.05,
                                   rng=rng), pose=pose)
                disks = ~res.obstacles.half_axes.any(axis=1)
                big += bool((res.obstacles.radii[disks] > RHO + 0.3).any())
    assert big <= 4


TWO_BOXES = box((3.4, 0.85), 0.8, 0.8) + box((3.4, -0.85), 0.8, 0.8)   # tb_two_boxes_gap


def test_box_faces_seen_edge_on_do_not_bulge_into_the_gap():
    # at the entrance of the 0.9 m gap between two boxes the front faces are seen at a
    # grazing angle: a few flat returns beside the corner. As circles they bulged past the
    # boxes' sides into the gap: 20 of these 75 scans reached within ρ + 2 cm of the side,
    # 26 held a circle; as segments meeting the side at the corner, 1 and 6 (measured; the
    # rest are faces seen by three returns, which stay circles)
    edge = 0.45 - RHO - 0.02
    band = [(x, s * edge) for x in np.linspace(3.0, 3.8, 17) for s in (1, -1)]
    rng = np.random.default_rng(0)
    intruding = circles = 0
    for x in (2.9, 2.95, 3.0):
        for y in (-0.1, -0.05, 0.0, 0.05, 0.1):
            for yaw in np.linspace(-0.8, 0.8, 5):
                pose = (x, y, float(yaw))
                res = extract(cast(TWO_BOXES, pose=pose, sigma=0.01, dropout=0.05, rng=rng),
                              pose=pose)
                intruding += any(res.obstacles.distances(p).min() <= 0.0 for p in band)
                circles += res.circles > 0
    assert intruding <= 2 and circles <= 8


def test_clusters_of_circles_stay_circles():
    # legs of a table 0.3 m apart and a bin against a pillar: circles, never segments
    shapes = [circle((1.5, y), 0.03) for y in (-0.45, -0.15, 0.15, 0.45)]
    shapes += [circle((-2.0, 0.0), 0.8), circle((-1.0, 1.2), 0.3)]
    rng = np.random.default_rng(9)
    ranges = cast(shapes, beams=1440, sigma=0.01, rng=rng)
    res = extract(ranges, beams=1440)
    assert res.segments == 0 and res.circles == 6


# -- tracker -----------------------------------------------------------------------------------
def test_track_velocity_converges_on_a_moving_disk():
    velocity = np.array([0.4, -0.2])
    tracker = ObstacleTracker(ScanParams())
    rng = np.random.default_rng(2)
    for k in range(60):
        t = 0.1 * k
        centre = np.array([2.0, 1.0]) + velocity * t
        ranges = cast([circle(centre, 0.25)], sigma=0.01, rng=rng)
        out = tracker.update(extract(ranges).obstacles, 0.5, t)
    assert len(out) == 1 and out.ids == (0,)
    assert np.hypot(*(tracker.velocities()[0] - velocity)) < 0.05
    assert np.hypot(*(out.centres[0] - centre)) < 0.05


def test_static_obstacles_have_small_velocities_and_stable_ids():
    tracker = ObstacleTracker(ScanParams())
    rng = np.random.default_rng(4)
    shapes = [circle((1.5, 0.5), 0.3), segment((-1.0, -1.5), (2.0, -1.5))]
    for k in range(40):
        out = tracker.update(extract(cast(shapes, sigma=0.01, dropout=0.05, rng=rng)).obstacles,
                             0.5, 0.1 * k)
    assert out.ids == (0, 1)
    assert np.abs(tracker.velocities()).max() < 0.05


def test_a_disk_whose_fitted_radius_changes_does_not_move():
    # a fit pinned by the near arc: the radius alternates 0.30 / 0.36 m and the centre moves
    # by the difference along the line of sight, nothing moves (read as 0.6 m/s before)
    tracker = ObstacleTracker(ScanParams())
    robot, near = np.array([0.0, 0.0]), np.array([1.2, 0.9])
    sight = near / np.hypot(*near)
    for k in range(50):
        radius = 0.30 if k % 4 < 2 else 0.36
        centre = near + radius * sight
        tracker.update(Obstacles(centre[None, :], [radius]), 0.5, 0.01 * k, origin=robot)
    assert np.hypot(*tracker.velocities()[0]) < 0.01


def test_a_disk_coming_straight_at_the_robot_keeps_its_speed():
    # the line-of-sight correction removes a radius change only: a rigid disk keeps its radius
    tracker = ObstacleTracker(ScanParams())
    velocity = np.array([-0.5, 0.0])
    rng = np.random.default_rng(3)
    for k in range(40):
        t = 0.1 * k
        centre = np.array([3.0, 0.0]) + velocity * t
        ranges = cast([circle(centre, 0.25)], sigma=0.01, rng=rng)
        tracker.update(extract(ranges).obstacles, 0.5, t, origin=(0.0, 0.0))
    assert np.hypot(*(tracker.velocities()[0] - velocity)) < 0.05


def test_touching_pillars_passed_closely_are_not_moving():
    # two 0.3 m pillars 2 mm apart: the fit of the nearer takes part of the other's arc as the
    # robot drives past (radius 0.30-0.36 m), which grew it as "moving" and merged the two
    tracker = ObstacleTracker(ScanParams())
    shapes = [circle((1.0, 0.55), 0.3), circle((1.602, 0.55), 0.3)]
    fastest = 0.0
    for k, x in enumerate(np.arange(0.0, 2.0, 0.005)):
        pose = (x, 0.0, 0.0)
        found = extract(cast(shapes, pose=pose), pose=pose).obstacles
        out = tracker.update(found, 0.5, 0.01 * k, origin=pose[:2])
        still = out.half_axes[:, 0] == 0.0
        if still.any():
            fastest = max(fastest, float(np.hypot(*tracker.velocities()[still].T).max()))
    assert fastest < 0.05


def test_a_wall_keeps_its_id_while_its_visible_extent_changes():
    tracker = ObstacleTracker(ScanParams())
    wall = [segment((-3.0, 1.0), (3.0, 1.0))]
    for k, x in enumerate(np.linspace(-2.0, 2.0, 20)):
        ranges = cast(wall, pose=(x, 0.0, 0.0), range_max=2.5)
        out = tracker.update(extract(ranges, pose=(x, 0.0, 0.0)).obstacles, 0.5, 0.2 * k)
        assert out.ids == (0,)
    assert abs(tracker.velocities()[0][1]) < 0.02         # normal velocity of a static wall


def test_segment_velocity_is_normal_to_the_wall():
    tracker = ObstacleTracker(ScanParams())
    for k in range(40):
        t = 0.1 * k
        y = 1.0 + 0.3 * t                                   # the wall recedes at 0.3 m/s
        out = tracker.update(Obstacles.from_segments([(-1.0 + 0.05 * k, y)], [(1.0, y)],
                                                     [RHO]), 0.5, t)
    vx, vy = tracker.velocities()[0]
    assert out.ids == (0,) and vy == pytest.approx(0.3, abs=0.02) and abs(vx) < 1e-9


def test_box_sides_meeting_at_a_corner_do_not_swap_ids():
    tracker = ObstacleTracker(ScanParams())
    sides = Obstacles.from_segments([(0.0, 0.0), (0.0, 0.0)], [(1.0, 0.0), (0.0, 1.0)],
                                    [RHO, RHO])
    first = tracker.update(sides, 0.5, 0.0)
    flipped = Obstacles.from_segments([(0.0, 0.0), (0.0, 0.0)], [(0.0, 1.0), (1.0, 0.0)],
                                      [RHO, RHO])
    again = tracker.update(flipped, 0.5, 0.1)
    by_id = dict(zip(again.ids, again.half_axes.tolist()))
    assert by_id[first.ids[0]] == pytest.approx([0.5, 0.0])


def test_tracker_work_is_bounded_with_thousands_of_detections():
    params = ScanParams(max_detections=128)
    tracker = ObstacleTracker(params)
    rng = np.random.default_rng(0)
    points = rng.uniform(-50.0, 50.0, (5000, 2))
    for k in range(10):
        jitter = points + rng.normal(0.0, 0.01, points.shape)
        tracks = len(tracker.obstacles())
        out = tracker.update(jitter, 0.5, 0.1 * k, origin=(0.0, 0.0))
        assert tracker.ignored_detections == 5000 - 128
        # spatial gating: the pairs examined are a fraction of tracks x detections (measured
        # about 1600 of 128 x 128)
        assert tracker.pairs_evaluated <= 0.2 * tracks * 128 or k == 0
    # the nearest 128 are tracked (jitter swaps the 128th and 129th now and then)
    assert 128 <= len(out) <= 132
    assert np.hypot(*out.centres.T).max() <= np.sort(np.hypot(*points.T))[127] + 0.1


def test_small_updates_examine_only_the_pairs_near_in_x():
    # ten disks 1 m apart in x: each detection's sweep window (gate 0.25 m + radius 0.5 m) holds
    # its own track only, so 10 of the 100 pairs are examined, and every id is kept
    tracker = ObstacleTracker(ScanParams())
    first = tracker.update(np.zeros((10, 2)) + np.arange(10)[:, None], 0.5, 0.0)
    again = tracker.update(np.zeros((10, 2)) + np.arange(10)[:, None], 0.5, 0.1)
    assert tracker.pairs_evaluated == 10
    assert again.ids == first.ids
