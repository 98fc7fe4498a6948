"""Scan → obstacles (REP-117 values, clustering, circle fit on disks, frames), tracking.

The disks here are cast at the radius the fit should recover (inflation 0); physical shapes,
walls, boxes and velocities are in test_shapes.py.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.params import coerce_values, describe
from hybrid_nav_ros.errors import HybridNavError, ParameterError
from hybrid_nav_ros.perception.scan import ScanError, ScanParams, extract_obstacles
from hybrid_nav_ros.perception.tracker import ObstacleTracker

R = 0.5
RANGE_MIN, RANGE_MAX = 0.12, 3.5
FULL_INC = 2.0 * math.pi / 360


def disk_ranges(disks, beams=360, angle_min=-math.pi, inc=FULL_INC, radius=R,
                sensor=(0.0, 0.0, 0.0), noise=0.0, rng=None):
    """Reference scan built beam by beam with scalar maths (independent of sim.raycast)."""
    sx, sy, yaw = sensor
    out = []
    for i in range(beams):
        th = yaw + angle_min + i * inc
        dx, dy = math.cos(th), math.sin(th)
        best = math.inf
        for cx, cy in disks:
            wx, wy = cx - sx, cy - sy
            b = dx * wx + dy * wy
            disc = b * b - (wx * wx + wy * wy - radius * radius)
            if disc >= 0.0 and b > 0.0:
                best = min(best, b - math.sqrt(disc))
        if math.isfinite(best) and noise > 0.0:
            best += rng.normal(0.0, noise)
        out.append(best if best <= RANGE_MAX else math.inf)
    return np.array(out, dtype=np.float32)


def extract(ranges, angle_min=-math.pi, inc=FULL_INC, pose=(0.0, 0.0, 0.0), params=None,
            inflation=0.0):
    return extract_obstacles(ranges, angle_min, inc, RANGE_MIN, RANGE_MAX, pose,
                             params or ScanParams(), inflation=inflation)


#: Residual tolerances for σ = 2 cm range noise (5σ; the defaults are for σ <= 1 cm)
NOISY = ScanParams(circle_residual_m=0.1, line_residual_m=0.1)


def nearest_error(found, truth):
    return float(np.hypot(*(np.asarray(found) - np.asarray(truth)).T).min())


# -- parameters -------------------------------------------------------------------------------
def test_scan_params_validate_ranges_and_integer_fields():
    with pytest.raises(ParameterError, match='cluster_gap_m'):
        ScanParams(cluster_gap_m=0.0)
    with pytest.raises(ParameterError, match='max_nan_fraction'):
        ScanParams(max_nan_fraction=1.5)
    with pytest.raises(ParameterError, match='min_cluster_points'):
        ScanParams(min_cluster_points=3.0)
    assert coerce_values({'min_cluster_points': '4'}, ScanParams) == {'min_cluster_points': 4}


def test_laser_mount_is_read_only_and_tuning_is_live():
    dynamic = {i.name: i.dynamic for i in describe(ScanParams)}
    assert not any(dynamic[k] for k in ('laser_x_m', 'laser_y_m', 'laser_yaw_rad'))
    assert all(dynamic[k] for k in ('cluster_gap_m', 'min_cluster_points', 'max_nan_fraction',
                                    'association_radius_m', 'r_max_m', 'circle_residual_m'))


def test_zero_association_radius_falls_back_to_half_b_o():
    assert ScanParams().association_radius(0.5) == 0.25
    assert ScanParams(association_radius_m=0.1).association_radius(0.5) == 0.1


def test_inconsistent_radius_limits_are_rejected_with_the_reason():
    with pytest.raises(ParameterError, match='r_min_m < r_max_m'):
        ScanParams(r_min_m=0.5, r_max_m=0.4)
    with pytest.raises(ParameterError, match='min_segment_length_m'):
        ScanParams(r_max_m=0.1, min_segment_length_m=0.3)
    with pytest.raises(ParameterError, match='max_dropout_beams'):
        ScanParams(max_dropout_beams=1.0)


# -- fit ----------------------------------------------------------------------------------------
def test_exact_arc_gives_exact_centre():
    res = extract(disk_ranges([(2.0, 0.5)]))
    assert res.ok and res.centres.shape == (1, 2)
    assert nearest_error(res.centres, (2.0, 0.5)) < 1e-5


def test_centre_and_surface_error_under_two_cm_noise_at_two_metres():
    # the radius is fitted too, so the centre's depth shares the radius error; the surface
    # the controller keeps clear of (centre distance minus radius) is what stays tight.
    # Measured over these 100 bearings: centre mean 1.2 cm, max 4.3 cm; surface max 1.1 cm
    rng = np.random.default_rng(7)
    errors, surface = [], []
    for bearing in rng.uniform(-math.pi, math.pi, 100):
        centre = (2.0 * math.cos(bearing), 2.0 * math.sin(bearing))
        res = extract(disk_ranges([centre], noise=0.02, rng=rng), params=NOISY)
        assert len(res.centres) == 1
        errors.append(nearest_error(res.centres, centre))
        surface.append(abs(np.hypot(*res.centres[0]) - res.obstacles.radii[0] - (2.0 - R)))
    assert max(errors) < 0.06 and np.mean(errors) < 0.02
    assert max(surface) < 0.02


@settings(max_examples=40, deadline=None)
@given(dist=st.floats(0.8, 3.3), bearing=st.floats(-math.pi, math.pi),
       radius=st.floats(0.1, 0.6))
def test_noise_free_fit_recovers_any_visible_disk(dist, bearing, radius):
    centre = (dist * math.cos(bearing), dist * math.sin(bearing))
    ranges = disk_ranges([centre], radius=radius)
    if np.isfinite(ranges).sum() < 3:
        return
    res = extract(ranges)
    assert len(res.centres) == 1
    assert nearest_error(res.centres, centre) < 1e-4
    assert res.obstacles.radii[0] == pytest.approx(radius, abs=1e-4)


def test_centre_lies_behind_tiny_noisy_clusters():
    # 3-point clusters with 3 cm noise are nearly straight: the mirror solution must not win
    rng = np.random.default_rng(3)
    params = ScanParams(min_cluster_points=3)
    for _ in range(100):
        ranges = np.full(360, np.inf, dtype=np.float32)
        ranges[100:103] = 2.0 + rng.normal(0.0, 0.03, 3)
        res = extract(ranges, params=params)
        assert len(res.centres) == 1
        # behind the returns (the circle is built with its centre away from the sensor); an
        # exact 3-return circle larger than the small circle's bound is that small circle,
        # whose centre lies behind the chord of the end returns, maybe not the middle one
        assert np.hypot(*res.centres[0]) > ranges[100:103].min()


def test_radius_is_fitted_not_configured():
    # the lidar sees a 0.2 m disk: centre and radius come from the arc, ρ is added on top
    ranges = disk_ranges([(1.5, -1.0)], radius=0.2)
    res = extract(ranges, inflation=0.23)
    assert nearest_error(res.centres, (1.5, -1.0)) < 1e-5
    assert res.obstacles.radii[0] == pytest.approx(0.2 + 0.23, abs=1e-5)


# -- nearly touching disks: split and merge ----------------------------------------------------
B_O = 0.3
GAP = 0.008                                       # paper_3_four_down: o1-o2 surfaces 8 mm apart
PAIR = [(1.0, 0.5), (1.0 + 2 * B_O + GAP, 0.5)]


def pair_poses():
    """30 poses 0.3-2.5 m from the pair that see both disks. From about 60-120° off the line of
    centres their returns form ONE cluster in about half of the poses (no range jump at the
    junction); in the others a jump already separates them."""
    mid = np.mean(PAIR, axis=0)
    for dist in (0.3, 0.5, 1.0, 1.8, 2.5):
        for deg in (60, 70, 80, 100, 110, 120):
            b = math.radians(deg)
            yield (mid[0] + (B_O + dist) * math.cos(b), mid[1] + (B_O + dist) * math.sin(b),
                   0.4)


def with_too_close(ranges):
    """Encode hits nearer than range_min as −inf, as a real lidar (and sim.raycast) does."""
    ranges = ranges.copy()
    ranges[ranges < RANGE_MIN] = -np.inf
    return ranges


@pytest.mark.parametrize('noise, tolerance, median', [(0.0, 0.03, 0.005), (0.01, 0.07, 0.015)])
def test_disks_8_mm_apart_give_two_centres_from_every_pose(noise, tolerance, median):
    # measured over these 30 poses (x 10 seeds with noise), radius fitted per disk:
    # noise-free 2 circles always, centre error median 0, max 2.5 cm; σ = 1 cm: 2 circles in
    # 298/300 (in 2, one return of the other disk at the junction stays with a cluster and
    # its piece becomes an extra small shape there), centre error median 8 mm, p95 2.6 cm
    # (a disk seen over a short arc beside the other: its radius is less determined, and the
    # centre's depth follows it while the surface stays put)
    rng = np.random.default_rng(17)
    errors, merged, extra = [], 0, 0
    for pose in pair_poses():
        for _ in range(10 if noise else 1):
            ranges = disk_ranges(PAIR, radius=B_O, sensor=pose, noise=noise, rng=rng)
            res = extract(with_too_close(ranges), pose=pose)
            assert res.circles >= 2 and len(res.centres) >= 2, pose
            extra += len(res.centres) > 2
            merged += res.clusters == 1
            errors += [nearest_error(res.centres, c) for c in PAIR]
    assert merged >= 0.4 * len(errors) / 2       # one cluster: the split has to separate them
    assert extra <= 0.01 * len(errors) / 2
    assert np.percentile(errors, 99) < tolerance
    assert np.median(errors) < median


def test_chain_of_nearly_touching_disks_gives_one_centre_each():
    # paper_3_four_down from beside its second disk: three disks 8 mm and 2 mm apart in view
    chain = [(0.7, 2.1), (1.3, 2.0), (1.9, 1.9), (2.5, 1.85)]
    pose = (2.0, 2.5, 1.0)
    rng = np.random.default_rng(4)
    for noise in (0.0, 0.01):
        ranges = disk_ranges(chain, radius=B_O, sensor=pose, noise=noise, rng=rng)
        res = extract(with_too_close(ranges), pose=pose)
        assert len(res.centres) == 4 and res.circles == 4
        # the far end disk is half hidden by its neighbour: with σ = 1 cm its short arc gives
        # r = 0.39 (measured), the centre 9 cm deeper, the seen surface kept
        for centre in chain:
            assert nearest_error(res.centres, centre) < (0.1 if noise else 0.02)


def test_single_disk_under_two_cm_noise_is_never_split():
    # 100 seeds, surface 15 cm to 3 m away, σ = 2 cm and the 5σ tolerances (surfaces nearer
    # than range_min give -inf returns all at range_min, which no disk explains; they are
    # covered by the shapes of those points, see test_minus_inf_is_an_obstacle_at_range_min)
    rng = np.random.default_rng(23)
    for _ in range(100):
        gap, bearing = rng.uniform(0.15, 3.0), rng.uniform(-math.pi, math.pi)
        centre = ((B_O + gap) * math.cos(bearing), (B_O + gap) * math.sin(bearing))
        ranges = disk_ranges([centre], radius=B_O, noise=0.02, rng=rng)
        res = extract(with_too_close(ranges), params=NOISY)
        assert len(res.centres) == 1, (gap, bearing)
        assert nearest_error(res.centres, centre) < 0.1      # the radius is fitted too
        assert abs(np.hypot(*res.centres[0]) - res.obstacles.radii[0] - gap) < 0.04


def test_an_outlier_behind_a_disk_becomes_a_small_circle_of_its_own():
    # behaviour changed on purpose: with the radius fitted, no circle explains the arc and a
    # return 12 cm behind it within circle_residual_m, so the outlier's piece is kept as a
    # small circle (what was seen is covered) and the disk itself is recovered
    centre = (1.5, 0.0)
    ranges = disk_ranges([centre], radius=B_O)
    hit = np.flatnonzero(np.isfinite(ranges))
    ranges[hit[len(hit) // 3]] += 0.12          # 12 cm behind the surface: same cluster
    res = extract(ranges)
    assert res.clusters == 1 and res.circles == len(res.centres) <= 3
    assert nearest_error(res.centres, centre) < 0.02


def test_residual_tolerances_are_live_positive_lengths():
    for name in ('circle_residual_m', 'line_residual_m'):
        info = {i.name: i for i in describe(ScanParams)}[name]
        assert info.unit == 'm' and info.dynamic
        with pytest.raises(ParameterError, match=name):
            ScanParams(**{name: 0.0})


# -- REP-117 special values and degenerate scans -----------------------------------------------
def test_minus_inf_is_an_obstacle_at_range_min():
    ranges = np.full(360, np.inf, dtype=np.float32)
    ranges[175:186] = -np.inf          # around bearing -0.09 .. +0.09 rad (beam 180 = 0 rad)
    res = extract(ranges)
    assert res.ok and len(res.centres) == 1
    cx, cy = res.centres[0]
    assert abs(math.atan2(cy, cx)) < math.radians(1.0)
    # the surface (centre minus fitted radius) is at range_min
    assert math.hypot(cx, cy) - res.obstacles.radii[0] == pytest.approx(RANGE_MIN, abs=0.01)


@pytest.mark.parametrize('gap', [0.04, 0.08])
def test_minus_inf_returns_beside_real_ones_are_left_out_of_the_fit(gap):
    # the sensor 4-8 cm from a disk (inside range_min = 0.12): the beams toward the nearest
    # surface read -inf, an arc at range_min no shape has; the disk is fitted to the others.
    # Two disks 8 mm apart, the sensor under the first, as on paper_3's path
    pose = (1.0, 0.5 - B_O - gap, 0.4)
    ranges = with_too_close(disk_ranges(PAIR, radius=B_O, sensor=pose))
    assert np.count_nonzero(ranges == -np.inf) >= 5
    res = extract(ranges, pose=pose)
    assert res.circles == 2 and res.segments == 0
    for centre in PAIR:
        assert nearest_error(res.centres, centre) < 0.02


def test_plus_inf_and_out_of_limits_values_are_free_space():
    ranges = np.full(360, np.inf, dtype=np.float32)
    ranges[10:20] = RANGE_MAX + 0.5      # beyond range_max: discarded
    ranges[30:40] = 0.05                 # finite below range_min: discarded (not -inf)
    ranges[50:60] = 0.0
    res = extract(ranges)
    assert res.ok and res.valid_beams == 0 and len(res.centres) == 0


def test_nan_dropouts_do_not_split_an_arc():
    centre = (3.0, 0.0)                      # surface at 2.5 m: 4.4 cm between beams
    ranges = disk_ranges([centre])
    hit = np.flatnonzero(np.isfinite(ranges))
    ranges[hit[2::5]] = np.nan
    ranges[hit[8:11]] = np.nan               # a triple dropout: neighbours 17 cm apart
    res = extract(ranges)
    assert res.ok and res.clusters == 1 and len(res.centres) == 1
    assert nearest_error(res.centres, centre) < 1e-5


def test_plus_inf_dropouts_do_not_split_an_arc_but_a_longer_run_does():
    # behaviour changed on purpose: a real lidar drops single beams (+inf) on an arc; up to
    # max_dropout_beams of them in a row keep the cluster, a longer run is an opening
    ranges = disk_ranges([(2.0, 0.0)])
    hit = np.flatnonzero(np.isfinite(ranges))
    middle = hit[len(hit) // 2]
    ranges[[hit[2], middle, middle + 1]] = np.inf
    res = extract(ranges)
    assert res.clusters == 1 and len(res.centres) == 1
    assert nearest_error(res.centres, (2.0, 0.0)) < 1e-5
    ranges[middle + 2] = np.inf                      # three in a row > max_dropout_beams = 2
    assert extract(ranges).clusters == 2
    assert extract(ranges, params=ScanParams(max_dropout_beams=3)).clusters == 1


def test_nan_gap_between_distant_objects_keeps_them_apart():
    ranges = np.full(360, np.inf, dtype=np.float32)
    ranges[100:110] = 1.0
    ranges[110:115] = np.nan
    ranges[115:125] = 2.0
    assert extract(ranges).clusters == 2


def test_empty_scan_is_a_sensor_failure():
    res = extract(np.zeros(0, dtype=np.float32))
    assert not res.ok and 'empty' in res.failure and len(res.centres) == 0


def test_all_nan_scan_is_a_sensor_failure():
    res = extract(np.full(360, np.nan, dtype=np.float32))
    assert not res.ok and res.nan_fraction == 1.0 and len(res.centres) == 0


def test_nan_fraction_threshold_is_strict_and_configurable():
    ranges = disk_ranges([(2.0, 0.0)])
    ranges[:180] = np.nan                 # exactly half: not above 0.5
    assert extract(ranges).ok
    ranges[180] = np.nan
    res = extract(ranges)
    assert not res.ok and 'NaN' in res.failure
    assert len(res.centres) == 1          # still computed, for display
    assert extract(ranges, params=ScanParams(max_nan_fraction=1.0)).ok


def test_scan_shorter_than_a_cluster_has_no_obstacles():
    res = extract(np.array([1.0, 1.0], dtype=np.float32), angle_min=0.0, inc=0.01)
    assert res.ok and res.valid_beams == 2 and len(res.centres) == 0


def test_small_clusters_are_dropped():
    ranges = np.full(360, np.inf, dtype=np.float32)
    ranges[50:52] = 1.0
    ranges[100:103] = 1.0
    res = extract(ranges, params=ScanParams(min_cluster_points=3))
    assert res.clusters == 1 and len(res.centres) == 1
    assert math.atan2(res.centres[0][1], res.centres[0][0]) == pytest.approx(
        -math.pi + 101 * FULL_INC, abs=1e-6)


def test_range_jump_separates_overlapping_disks():
    # the far disk peeks out beside the near one: adjacent beams, ranges 1 m apart
    near, far = (1.5, 0.0), (2.6, 0.75)
    ranges = disk_ranges([near, far])
    res = extract(ranges)
    assert len(res.centres) == 2
    assert nearest_error(res.centres, near) < 1e-5
    assert nearest_error(res.centres, far) < 1e-5


@pytest.mark.parametrize('bad', [
    dict(angle_min=math.nan), dict(inc=math.inf), dict(inc=0.0),
    dict(pose=(0.0, math.nan, 0.0)), dict(pose=(0.0, 0.0)), dict(inflation=-0.1),
    dict(inflation=math.nan)])
def test_malformed_scans_raise(bad):
    with pytest.raises(ScanError):
        extract(disk_ranges([(2.0, 0.0)]), **bad)


def test_inverted_range_limits_raise():
    with pytest.raises(ScanError, match='range_min'):
        extract_obstacles(np.ones(10), 0.0, 0.01, 2.0, 1.0, (0.0, 0.0, 0.0), ScanParams(),
                          inflation=0.0)


# -- angles, wrap-around, frames -----------------------------------------------------------------
def test_beam_angles_come_from_len_ranges_not_angle_max():
    # two producer conventions for the same sensor: 360 beams, or 361 with the first repeated
    centre = (-1.0, 1.8)
    a = disk_ranges([centre], beams=360)
    b = disk_ranges([centre], beams=361)
    for ranges in (a, b):
        res = extract(ranges, inc=float(np.float32(FULL_INC)))
        assert len(res.centres) == 1
        assert nearest_error(res.centres, centre) < 1e-4


def test_partial_scan_starting_elsewhere():
    centre = (1.0, 2.0)
    angle_min, inc = 0.3, math.radians(0.5)
    ranges = disk_ranges([centre], beams=300, angle_min=angle_min, inc=inc)
    res = extract(ranges, angle_min=angle_min, inc=inc)
    assert nearest_error(res.centres, centre) < 1e-5


def test_wrap_around_cluster_is_joined_on_a_full_circle():
    ranges = disk_ranges([(-2.0, 0.05)])           # straight behind: first and last beams
    assert np.isfinite(ranges[0]) and np.isfinite(ranges[-1])
    res = extract(ranges)
    assert res.clusters == 1 and len(res.centres) == 1
    assert nearest_error(res.centres, (-2.0, 0.05)) < 1e-5


def test_wrap_around_link_skips_invalid_beams_but_not_a_no_return():
    centre = (-2.0, 0.05)
    ranges = disk_ranges([centre])
    ranges[[0, 1, -1]] = [np.nan, 0.05, np.nan]    # NaN and below range_min at the seam
    res = extract(ranges)
    assert res.clusters == 1 and len(res.centres) == 1
    assert nearest_error(res.centres, centre) < 1e-5
    ranges[[0, 2, 3]] = np.inf                       # three no-returns at the seam cut the arc
    assert extract(ranges).clusters == 2


def test_readings_below_range_min_inside_an_arc_do_not_split_it():
    centre = (2.5, 0.5)
    ranges = disk_ranges([centre])
    hit = np.flatnonzero(np.isfinite(ranges))
    ranges[hit[3::6]] = 0.05                         # invalid (not -inf): skipped like NaN
    res = extract(ranges)
    assert res.ok and res.nan_fraction == 0.0
    assert res.clusters == 1 and len(res.centres) == 1
    assert nearest_error(res.centres, centre) < 1e-5


def test_ends_of_a_partial_scan_are_not_joined():
    # 358 beams of 1°: the two ends are 3° apart yet their points are close; no wrap link
    ranges = disk_ranges([(-2.0, 0.0)], beams=358, angle_min=-math.pi + 1.5 * FULL_INC)
    res = extract(ranges, angle_min=-math.pi + 1.5 * FULL_INC)
    assert res.clusters == 2


def test_laser_offset_and_robot_pose_map_to_odom():
    mount = dict(laser_x_m=0.2, laser_y_m=-0.1, laser_yaw_rad=math.pi / 2)
    pose = (1.0, 2.0, 0.5)
    lx = pose[0] + math.cos(pose[2]) * 0.2 - math.sin(pose[2]) * -0.1
    ly = pose[1] + math.sin(pose[2]) * 0.2 + math.cos(pose[2]) * -0.1
    world_centre = (3.0, 1.0)
    ranges = disk_ranges([world_centre], sensor=(lx, ly, pose[2] + math.pi / 2))
    res = extract(ranges, pose=pose, params=ScanParams(**mount))
    assert nearest_error(res.centres, world_centre) < 1e-5
    wrong = extract(ranges, pose=pose)
    assert nearest_error(wrong.centres, world_centre) > 0.5


# -- tracker -----------------------------------------------------------------------------------
TRUE = np.array([[1.0, 0.0], [3.0, 1.0]])


def test_ids_are_stable_under_noise_and_input_order():
    rng = np.random.default_rng(5)
    tracker = ObstacleTracker(ScanParams())
    first = tracker.update(TRUE, R)
    ids = dict(zip(first.ids, map(tuple, first.centres)))
    for k in range(50):
        seen = TRUE + rng.normal(0.0, 0.03, TRUE.shape)
        out = tracker.update(seen[::-1] if k % 2 else seen, R)
        assert set(out.ids) == set(ids)
        for i, c in zip(out.ids, out.centres):
            assert np.hypot(*(c - ids[i])) < 0.1
    assert np.allclose(out.radii, R)


def test_new_obstacle_gets_a_new_id_and_ids_are_never_reused():
    tracker = ObstacleTracker(ScanParams(max_missed_scans=1))
    a = tracker.update(TRUE[:1], R).ids[0]
    both = tracker.update(TRUE, R)
    b = (set(both.ids) - {a}).pop()
    assert b != a
    tracker.update(np.zeros((0, 2)), R)
    assert len(tracker.update(np.zeros((0, 2)), R)) == 0      # missed twice > 1: dropped
    again = tracker.update(TRUE[:1], R)
    assert again.ids[0] not in (a, b)


def test_lost_track_is_reported_until_dropped():
    tracker = ObstacleTracker(ScanParams(max_missed_scans=3))
    tracker.update(TRUE, R)
    for _ in range(3):
        out = tracker.update(TRUE[1:], R)
        assert len(out) == 2                                     # coasting at last centre
        assert nearest_error(out.centres, TRUE[0]) == 0.0
    out = tracker.update(TRUE[1:], R)
    assert len(out) == 1 and nearest_error(out.centres, TRUE[1]) == 0.0


def test_association_gate_is_half_b_o_by_default():
    tracker = ObstacleTracker(ScanParams())
    a = tracker.update([[0.0, 0.0]], R).ids[0]
    assert tracker.update([[0.24, 0.0]], R).ids == (a,)
    out = tracker.update([[0.24 + 0.5 * R + 0.01, 0.0]], R)
    assert a in out.ids and len(out) == 2                         # too far: new track


def test_closest_pair_is_associated_first():
    tracker = ObstacleTracker(ScanParams(association_radius_m=0.3, track_gain=1.0))
    left, right = tracker.update([[0.0, 0.0], [0.5, 0.0]], R).ids
    # 0.27 is nearer the right track (0.23) than the left (0.27), but 0.52 is nearer still
    # (0.02): the pair (right, 0.52) goes first, so 0.27 continues the left track
    out = tracker.update([[0.27, 0.0], [0.52, 0.0]], R)
    assert out.ids == (left, right)
    assert out.centres.tolist() == [[0.27, 0.0], [0.52, 0.0]]


def test_track_centre_is_low_pass_filtered():
    tracker = ObstacleTracker(ScanParams(track_gain=0.5))
    tracker.update([[1.0, 0.0]], R)
    out = tracker.update([[1.1, 0.0]], R)
    assert out.centres[0] == pytest.approx((1.05, 0.0))


def test_non_finite_detections_raise_and_keep_tracks():
    tracker = ObstacleTracker(ScanParams())
    before = tracker.update(TRUE, R)
    with pytest.raises(HybridNavError, match='finite'):
        tracker.update([[math.nan, 0.0]], R)
    with pytest.raises(HybridNavError, match='radius'):
        tracker.update(TRUE, math.inf)
    after = tracker.obstacles(R)
    assert after.ids == before.ids and np.array_equal(after.centres, before.centres)


def test_reset_forgets_tracks_but_not_the_id_counter():
    tracker = ObstacleTracker(ScanParams())
    old = set(tracker.update(TRUE, R).ids)
    tracker.reset()
    assert len(tracker.obstacles(R)) == 0
    assert not old & set(tracker.update(TRUE, R).ids)
