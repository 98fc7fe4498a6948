"""Fake range sensor: exact ray/disk distances, REP-117 encoding, noise, dropouts, round trip."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.params import describe
from hybrid_nav_ros.errors import HybridNavError, ParameterError
from hybrid_nav_ros.perception.scan import ScanParams, extract_obstacles
from hybrid_nav_ros.perception.tracker import ObstacleTracker
from hybrid_nav_ros.sim.raycast import RangeSensorParams, cast_scan, visible_centres
from hybrid_nav_ros.sim.worlds import load_world

ORIGIN = (0.0, 0.0, 0.0)
AHEAD = Obstacles.from_points([(2.0, 0.0)], 0.5)


def cast(obstacles=AHEAD, pose=ORIGIN, seed=0, **params):
    return cast_scan(pose, obstacles, RangeSensorParams(**params), np.random.default_rng(seed))


def beam_at(scan, angle):
    return int(round((angle - scan.angle_min) / scan.angle_increment))


# -- parameters and beam layout -------------------------------------------------------------------
def test_params_reject_bad_values():
    with pytest.raises(ParameterError, match='dropout_value'):
        RangeSensorParams(dropout_value='zero')
    with pytest.raises(ParameterError, match='range_min_m'):
        RangeSensorParams(range_min_m=4.0)
    with pytest.raises(ParameterError, match='beams'):
        RangeSensorParams(beams=1)
    with pytest.raises(ParameterError, match='fov_rad'):
        RangeSensorParams(fov_rad=7.0)


def test_hardware_fields_are_read_only_and_noise_is_live():
    dynamic = {i.name: i.dynamic for i in describe(RangeSensorParams)}
    assert not any(dynamic[k] for k in ('beams', 'fov_rad', 'range_min_m', 'range_max_m',
                                        'laser_x_m', 'laser_y_m', 'laser_yaw_rad'))
    assert all(dynamic[k] for k in ('range_noise_sigma_m', 'dropout_probability',
                                    'dropout_value', 'obstacle_noise_sigma_m'))
    assert {'laser_x_m', 'laser_y_m', 'laser_yaw_rad'} <= {i.name for i in describe(ScanParams)}


def test_full_circle_layout_has_no_duplicated_beam():
    scan = cast(beams=360)
    assert len(scan.ranges) == 360 and scan.ranges.dtype == np.float32
    assert scan.angle_min == -math.pi
    assert scan.angle_increment == pytest.approx(2.0 * math.pi / 360)
    assert scan.angle_max == pytest.approx(math.pi - 2.0 * math.pi / 360)


def test_partial_fov_layout_covers_both_edges():
    scan = cast(beams=181, fov_rad=math.pi)
    assert len(scan.ranges) == 181
    assert scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.angle_increment == pytest.approx(math.pi / 180)
    assert scan.angle_max == pytest.approx(math.pi / 2)


# -- exact distances and REP-117 values -----------------------------------------------------------
def test_disk_straight_ahead_at_hand_computed_ranges():
    scan = cast()
    assert scan.ranges[beam_at(scan, 0.0)] == pytest.approx(1.5, abs=1e-6)
    theta = math.radians(10.0)
    expected = 2.0 * math.cos(theta) - math.sqrt(0.25 - (2.0 * math.sin(theta)) ** 2)
    assert scan.ranges[beam_at(scan, theta)] == pytest.approx(expected, abs=1e-6)
    # the disk subtends asin(0.5/2) = 14.48°: 29 beams of 1° centred on 0 hit, none else
    hits = np.flatnonzero(np.isfinite(scan.ranges))
    assert len(hits) == 29 and hits.min() == beam_at(scan, math.radians(-14.0))


def test_robot_yaw_and_laser_mount_move_the_rays():
    turned = cast(Obstacles.from_points([(0.0, 2.0)], 0.5), pose=(0.0, 0.0, math.pi / 2))
    assert turned.ranges[beam_at(turned, 0.0)] == pytest.approx(1.5, abs=1e-6)
    mounted = cast(laser_x_m=0.3, laser_yaw_rad=math.pi)
    assert mounted.ranges[beam_at(mounted, -math.pi)] == pytest.approx(1.2, abs=1e-6)


def test_nothing_in_range_reads_plus_inf():
    assert np.all(cast(Obstacles()).ranges == np.inf)
    far = cast(Obstacles.from_points([(4.5, 0.0)], 0.5), range_max_m=3.5)   # surface at 4 m
    assert np.all(far.ranges == np.inf)
    near = cast(Obstacles.from_points([(3.9, 0.0)], 0.5), range_max_m=3.5)  # surface at 3.4 m
    assert np.isfinite(near.ranges).sum() > 0


def test_too_close_reads_minus_inf_and_inside_a_disk_everything_does():
    close = cast(Obstacles.from_points([(0.55, 0.0)], 0.5), range_min_m=0.12)
    assert close.ranges[beam_at(close, 0.0)] == -np.inf
    assert np.all(cast(Obstacles.from_points([(0.1, 0.0)], 0.5)).ranges == -np.inf)


def test_nearest_of_overlapping_disks_wins():
    two = Obstacles.from_points([(2.0, 0.0), (3.0, 0.0)], 0.5)
    scan = cast(two)
    assert scan.ranges[beam_at(scan, 0.0)] == pytest.approx(1.5, abs=1e-6)


def test_non_finite_input_raises():
    with pytest.raises(HybridNavError, match='pose'):
        cast(pose=(0.0, math.nan, 0.0))
    with pytest.raises(HybridNavError, match='finite'):
        cast(Obstacles.from_points([(math.inf, 0.0)], 0.5))


# -- noise and dropouts ---------------------------------------------------------------------------
def test_range_noise_has_the_requested_sigma():
    clean = cast().ranges
    hit = np.isfinite(clean)
    residuals = np.concatenate([cast(seed=s, range_noise_sigma_m=0.02).ranges[hit] - clean[hit]
                                for s in range(40)])
    assert abs(residuals.mean()) < 0.002
    assert residuals.std() == pytest.approx(0.02, rel=0.1)


@pytest.mark.parametrize('value', ['nan', 'inf'])
def test_dropout_rate_and_value(value):
    world = Obstacles.from_points([(0.0, 0.0)], 2.0)  # sensor inside: every beam reads -inf
    p, scans, beams = 0.2, 30, 360
    lost = sum(int(np.count_nonzero(~np.isneginf(
        cast(world, seed=s, dropout_probability=p, dropout_value=value).ranges)))
        for s in range(scans))
    n = scans * beams
    assert abs(lost - p * n) < 4.0 * math.sqrt(n * p * (1.0 - p))      # binomial 4-sigma
    dropped = cast(world, seed=1, dropout_probability=1.0, dropout_value=value).ranges
    assert np.all(np.isnan(dropped)) if value == 'nan' else np.all(dropped == np.inf)


def test_same_seed_same_scan():
    noisy = dict(range_noise_sigma_m=0.02, dropout_probability=0.1)
    assert np.array_equal(cast(seed=4, **noisy).ranges, cast(seed=4, **noisy).ranges,
                          equal_nan=True)


# -- ground-truth centres -------------------------------------------------------------------------
def test_visible_centres_keep_ids_and_filter_by_range():
    world = Obstacles.from_points([(1.0, 0.0), (3.9, 0.0), (4.1, 0.0)], 0.5, ids=[7, 8, 9])
    params = RangeSensorParams(range_max_m=3.5)
    seen = visible_centres(ORIGIN, world, params, np.random.default_rng(0))
    assert seen.ids == (7, 8) and np.array_equal(seen.centres, world.centres[:2])
    noisy = visible_centres(ORIGIN, world, RangeSensorParams(obstacle_noise_sigma_m=0.05),
                            np.random.default_rng(0))
    offsets = np.hypot(*(noisy.centres - world.centres[:2]).T)
    assert np.all(offsets > 0.0) and np.all(offsets < 0.3)


# -- round trip through the controller's perception -----------------------------------------------
def visible_disks(pose, world, params, min_beams):
    """Indices of the disks that own at least ``min_beams`` beams of the clean scan."""
    rng = np.random.default_rng(0)
    full = cast_scan(pose, world, params, rng).ranges
    owners = []
    for j in range(len(world)):
        alone = Obstacles(world.centres[j:j + 1], world.radii[j:j + 1])
        own = np.isfinite(full) & (cast_scan(pose, alone, params, rng).ranges == full)
        if own.sum() >= min_beams:
            owners.append(j)
    return owners


@pytest.mark.parametrize('pose', [(0.0, 0.0, 0.0), (2.4, 1.0, -1.0), (2.4, -1.2, 2.5),
                                  (4.6, 0.4, math.pi)])
def test_cast_then_extract_recovers_the_world(pose):
    world = load_world('robot_2_two')
    sensor = RangeSensorParams(range_noise_sigma_m=0.01, dropout_probability=0.05)
    scan_params = ScanParams()
    expected = visible_disks(pose, world.obstacles, RangeSensorParams(), 8)
    assert expected, 'pose sees no disk: a useless test case'
    scan = cast_scan(pose, world.obstacles, sensor, np.random.default_rng(11))
    res = extract_obstacles(scan.ranges, scan.angle_min, scan.angle_increment,
                            sensor.range_min_m, sensor.range_max_m, pose, scan_params,
                            inflation=0.0)
    assert res.ok and len(res.centres) == len(expected)
    for j in expected:
        error = np.hypot(*(res.centres - world.obstacles.centres[j]).T).min()
        assert error < 0.03


def test_tracker_ids_survive_a_drive_past_the_world():
    world = load_world('robot_2_two')
    bo = world.params.obstacle_radius
    sensor = RangeSensorParams(range_noise_sigma_m=0.02, dropout_probability=0.1)
    # σ = 2 cm: residual tolerances 5σ; the sensor casts disks already grown (inflation 0)
    scan_params = ScanParams(circle_residual_m=0.1, line_residual_m=0.1)
    tracker = ObstacleTracker(scan_params)
    rng = np.random.default_rng(2)
    first_id = {}
    for x in np.linspace(0.0, 5.8, 30):
        pose = (float(x), -1.0, 0.0)
        scan = cast_scan(pose, world.obstacles, sensor, rng)
        res = extract_obstacles(scan.ranges, scan.angle_min, scan.angle_increment,
                                sensor.range_min_m, sensor.range_max_m, pose, scan_params,
                                inflation=0.0)
        out = tracker.update(res.obstacles, bo, 0.1 * x)
        for i, a, b in zip(out.ids, out.segment_starts, out.segment_ends):
            # a disk (σ = 2 cm and a fitted radius: centre within 8 cm), or (partly hidden, its
            # visible arc flat) a segment on its surface
            j = int(np.argmin(np.hypot(*(world.obstacles.centres - (a + b) / 2).T)))
            ends = np.hypot(*(np.array([a, b]) - world.obstacles.centres[j]).T)
            assert np.all(ends < 0.08) or np.all(np.abs(ends - bo) < 0.1)
            assert first_id.setdefault(j, i) == i
    assert sorted(first_id) == [0, 1]
