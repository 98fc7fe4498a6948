"""The carrot on a global plan: look-ahead, monotone projection, feasibility, hysteresis."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.carrot import (CarrotParams, CarrotTracker, feasible, in_sight,
                                           subtended_angle)
from hybrid_nav_ros.control.geometry import Obstacles, segment_segment_distances
from hybrid_nav_ros.errors import HybridNavError

DELTA = 0.05
STRAIGHT = [(0.0, 0.0), (10.0, 0.0)]


def tracker(**kw):
    t = CarrotTracker(CarrotParams(**kw))
    assert t.set_plan(STRAIGHT) is None
    return t


def test_disk_angle_is_twice_asin_and_feasibility_is_sqrt2_rs():
    o = Obstacles(np.array([[0.0, 0.0]]), np.array([0.5]))
    r_s = 0.5 + DELTA
    for dist in (0.8, 1.0, 2.0):
        w = subtended_angle((dist, 0.0), o.segment_starts, o.segment_ends, o.radii + DELTA)
        assert w[0] == pytest.approx(2.0 * math.asin(r_s / dist))
    edge = math.sqrt(2.0) * r_s
    assert feasible((edge + 1e-6, 0.0), o, DELTA, 0.0)[0]
    assert not feasible((edge - 1e-6, 0.0), o, DELTA, 0.0)[0]
    # D_min: the same test with r_s + D_min.
    assert not feasible((edge + 0.01, 0.0), o, DELTA, 0.05)[0]
    assert feasible((math.sqrt(2.0) * (r_s + 0.05) + 1e-6, 0.0), o, DELTA, 0.05)[0]


def test_wall_in_front_of_the_target_subtends_its_hull():
    wall = Obstacles.from_segments(np.array([[1.0, -2.0]]), np.array([[1.0, 2.0]]),
                                   np.array([0.23]))
    w = subtended_angle((0.0, 0.0), wall.segment_starts, wall.segment_ends, wall.radii)
    expected = 2.0 * (math.atan2(2.0, 1.0) + math.asin(0.23 / math.hypot(1.0, 2.0)))
    assert w[0] == pytest.approx(expected)
    assert subtended_angle((1.0, 0.1), wall.segment_starts, wall.segment_ends,
                           wall.radii)[0] == pytest.approx(math.pi)


def test_carrot_is_a_lookahead_ahead_of_the_projection():
    t = tracker(lookahead_m=1.0, reach_radius_m=0.3)
    assert t.update((2.0, 0.5), Obstacles(), DELTA) == pytest.approx((3.0, 0.0))
    assert t.changes == 1 and t.changed


def test_carrot_holds_until_reached_or_passed():
    t = tracker(lookahead_m=1.0, reach_radius_m=0.3)
    t.update((0.0, 0.0), Obstacles(), DELTA)
    assert t.carrot == pytest.approx((1.0, 0.0))
    for x in (0.2, 0.4, 0.6):                      # moving on: the carrot stays
        assert t.update((x, 0.0), Obstacles(), DELTA) == pytest.approx((1.0, 0.0))
        assert not t.changed
    t.update((0.75, 0.0), Obstacles(), DELTA)      # within reach_radius: moves on
    assert t.changed and t.carrot == pytest.approx((1.75, 0.0))
    t.update((1.8, 0.4), Obstacles(), DELTA)       # passed along the path (off to the side)
    assert t.changed and t.carrot == pytest.approx((2.8, 0.0))
    assert t.changes == 3


def test_projection_is_monotone_along_the_path():
    # A hairpin: back along y = 1. Standing near the start again must not re-aim behind.
    t = CarrotTracker(CarrotParams(lookahead_m=1.0, reach_radius_m=0.3))
    t.set_plan([(0.0, 0.0), (3.0, 0.0), (3.0, 1.0), (0.0, 1.0)])
    for x in np.linspace(0.0, 3.0, 31):
        t.update((x, 0.0), Obstacles(), DELTA)
    s = t.s_projection
    t.update((0.5, 0.1), Obstacles(), DELTA)
    assert t.s_projection >= s


def test_infeasible_carrot_is_replaced_by_a_feasible_one():
    t = tracker(lookahead_m=2.0, reach_radius_m=0.3, min_target_clearance_m=0.05)
    t.update((0.0, 0.0), Obstacles(), DELTA)
    assert t.carrot == pytest.approx((2.0, 0.0))
    disk = Obstacles(np.array([[2.3, 0.0]]), np.array([0.4]))   # seen now, near the carrot
    carrot = t.update((0.1, 0.0), disk, DELTA)
    assert t.changed and t.feasible
    assert feasible(carrot, disk, DELTA, 0.05)[0]
    assert math.dist(carrot, (2.3, 0.0)) > math.sqrt(2.0) * (0.4 + DELTA + 0.05)


def test_no_feasible_candidate_keeps_the_carrot_and_says_so():
    t = tracker(lookahead_m=1.0, reach_radius_m=0.3)
    t.update((0.0, 0.0), Obstacles(), DELTA)
    wall = Obstacles.from_segments(np.array([[0.0, 0.6]]), np.array([[10.0, 0.6]]),
                                   np.array([0.5]))          # a wall along the whole path
    t.update((0.1, 0.0), wall, DELTA)
    assert not t.changed and not t.feasible
    assert t.carrot == pytest.approx((1.0, 0.0))


def test_the_goal_is_the_last_carrot_and_stays():
    t = tracker(lookahead_m=1.0, reach_radius_m=0.3)
    t.update((9.5, 0.0), Obstacles(), DELTA)
    assert t.carrot == pytest.approx((10.0, 0.0)) and t.at_goal
    t.update((9.9, 0.0), Obstacles(), DELTA)
    assert not t.changed and t.goal == (10.0, 0.0)


def test_advance_moves_the_carrot_beyond_the_current_one():
    t = tracker(lookahead_m=1.0, reach_radius_m=0.3)
    t.update((0.0, 0.0), Obstacles(), DELTA)
    assert t.advance((0.0, 0.0), Obstacles(), DELTA) == pytest.approx((2.0, 0.0))
    assert t.changes == 2


def test_empty_plan_clears_and_non_finite_plan_is_rejected():
    t = tracker()
    t.update((0.0, 0.0), Obstacles(), DELTA)
    assert 'finite' in t.set_plan([(0.0, 0.0), (math.nan, 1.0)])
    assert t.active                                # rejected: the old plan is kept
    assert t.set_plan([]) is None
    assert not t.active and t.update((0.0, 0.0), Obstacles(), DELTA) is None


def test_single_point_plan_is_the_goal():
    t = CarrotTracker()
    t.set_plan([(2.0, 1.0)])
    assert t.update((0.0, 0.0), Obstacles(), DELTA) == (2.0, 1.0)


def test_reach_radius_must_be_below_the_lookahead():
    with pytest.raises(HybridNavError, match='reach_radius_m'):
        CarrotParams(lookahead_m=0.5, reach_radius_m=0.6)


def test_the_same_plan_again_keeps_carrot_and_projection():
    t = tracker(lookahead_m=1.0, reach_radius_m=0.3)
    t.update((2.0, 0.0), Obstacles(), DELTA)
    carrot, s = t.carrot, t.s_projection
    assert t.set_plan(list(STRAIGHT)) is None
    assert t.carrot == carrot and t.s_projection == s and t.changes == 1


# -- rooms (issue 15): which obstacles count, how far the carrot goes, when it moves ---------
RHO = 0.23
DETECTION = 0.45 + 0.05             # c0 + ε of the turtlebot profile


def room(*segments):
    a = np.array([s[0] for s in segments], dtype=float)
    b = np.array([s[1] for s in segments], dtype=float)
    return Obstacles.from_segments(a, b, np.full(len(segments), RHO), ids=range(len(segments)))


def test_only_the_obstacles_detected_from_the_robot_constrain_the_carrot():
    # A 4 m wall across the plan at x = 2.6, 3.37 m from the robot: beyond c0_i + ε = c0 + L
    # + ε = 2.5 m, so the automaton does not detect it from here, yet every candidate within
    # about 2 m of it subtends 90° or more there. Counting it (the old rule) left no feasible
    # carrot; counting what is detected keeps the far carrot until the wall is detected.
    wall = room(((2.6, -2.0), (2.6, 2.0)))
    t = CarrotTracker(CarrotParams(lookahead_m=3.0))
    t.set_plan([(-1.0, 0.0), (2.0, 0.0)])
    assert not any(feasible((x, 0.0), wall, DELTA, 0.05)[0] for x in np.arange(0.6, 2.01, 0.1))
    carrot = t.update((-1.0, 0.0), wall, DELTA, DETECTION)
    assert t.feasible and carrot == pytest.approx((2.0, 0.0))
    assert not feasible(carrot, wall, DELTA, 0.05, (0.5, 0.0), DETECTION)[0]   # detected


def test_carrot_is_the_farthest_point_in_sight_up_to_the_lookahead():
    # The plan turns round the end of a wall at x = 2 (from y = 0.5 up to 3): beyond the
    # corner the plan is hidden from the start, so the carrot stops short of it.
    wall = room(((2.0, 0.5), (2.0, 3.0)))
    t = CarrotTracker(CarrotParams(lookahead_m=4.0, reach_radius_m=0.3))
    t.set_plan([(0.0, 1.5), (2.0, 0.0), (4.0, 1.5)])
    carrot = t.update((0.0, 1.5), wall, DELTA, DETECTION)
    assert in_sight((0.0, 1.5), carrot, wall)
    assert 2.0 < t.s_carrot < 4.0
    beyond = t.point_at(t.s_carrot + 0.2)
    assert not in_sight((0.0, 1.5), beyond, wall)


def test_carrot_changes_seldom_along_a_straight_plan():
    # Each change resets the hybrid state: 10 m at the default look-ahead (4 m) and reach
    # radius (0.35 m) take 4 carrots (at 1.2 m look-ahead it was 12).
    t = tracker()
    for x in np.arange(0.0, 10.0, 0.05):
        t.update((x, 0.0), Obstacles(), DELTA, DETECTION)
    assert t.changes <= 4 and t.at_goal


def test_carrot_is_chosen_again_when_an_obstacle_seen_later_hides_it():
    t = tracker(lookahead_m=4.0, reach_radius_m=0.3)
    t.update((0.0, 0.0), Obstacles(), DELTA, DETECTION)
    assert t.carrot == pytest.approx((4.0, 0.0))
    disk = Obstacles(np.array([[2.0, 0.0]]), np.array([0.4]))   # between robot and carrot
    carrot = t.update((0.05, 0.0), disk, DELTA, DETECTION)
    assert t.changed and in_sight((0.05, 0.0), carrot, disk)


def test_a_new_carrot_counts_obstacles_a_little_beyond_detection_a_kept_one_does_not():
    # hysteresis in x: a disk 0.56 m from the robot (beyond c0 + ε = 0.5, within 1.5 times
    # it) makes the point beside it infeasible for a new carrot, not for the kept one
    disk = Obstacles(np.array([[2.0, 0.5]]), np.array([0.3]))
    x = (1.3, 0.0)
    assert 0.5 < disk.distances(x)[0] < 0.75
    t = tracker(lookahead_m=2.0, reach_radius_m=0.3)
    first = t.update((0.0, 0.0), Obstacles(), DELTA, DETECTION)
    assert first == pytest.approx((2.0, 0.0))
    assert not feasible(first, disk, DELTA, 0.05)[0]
    kept = t.update(x, disk, DELTA, DETECTION)
    assert kept == first and t.feasible and not t.changed
    fresh = tracker(lookahead_m=2.0, reach_radius_m=0.3)
    fresh.s_projection = 1.3
    chosen = fresh.update(x, disk, DELTA, DETECTION)
    assert chosen != pytest.approx((2.0, 0.0))


def test_without_a_feasible_carrot_in_sight_the_first_feasible_one_past_the_door():
    # A door 0.9 m wide in the wall x = 2; every point in the door subtends more than 90° at a
    # jamb, and the robot, off the door's axis, does not see past the jambs.
    wall = room(((2.0, -3.0), (2.0, -0.45)), ((2.0, 0.45), (2.0, 3.0)))
    t = CarrotTracker(CarrotParams(lookahead_m=4.0, reach_radius_m=0.3))
    t.set_plan([(0.0, -1.0), (1.7, 0.0), (2.3, 0.0), (4.0, 0.0)])
    x = (1.5, -0.4)
    carrot = t.update(x, wall, DELTA, DETECTION)
    assert t.feasible and carrot[0] > 2.3
    assert feasible(carrot, wall, DELTA, 0.05, x, DETECTION)[0]


@pytest.mark.parametrize('width_deg, moves', [(91.0, False), (100.0, True)])
def test_a_kept_carrot_moves_only_when_clearly_infeasible(width_deg, moves):
    # Lidar noise on a fit moves a subtended angle by a degree or two about 90°: a kept carrot
    # is infeasible only below a −3° margin, so it does not move back and forth.
    t = tracker(lookahead_m=4.0, reach_radius_m=0.3)
    t.update((0.0, 0.0), Obstacles(), DELTA)
    assert t.carrot == pytest.approx((4.0, 0.0))
    grown = 0.3 + DELTA + 0.05                    # ρ + δ + D_min
    d = grown / math.sin(math.radians(0.5 * width_deg))
    disk = Obstacles(np.array([[4.0, d]]), np.array([0.3]))
    t.update((0.05, 0.0), disk, DELTA)
    assert t.changed is moves


def test_in_sight_is_the_segment_distance_test_of_every_obstacle():
    rng = np.random.default_rng(21)
    hidden = 0
    for _ in range(300):
        n = int(rng.integers(1, 10))
        obstacles = Obstacles(rng.uniform(-3, 3, (n, 2)), rng.uniform(0.1, 0.4, n),
                              tuple(range(n)),
                              rng.uniform(-1, 1, (n, 2)) * (rng.random((n, 1)) < 0.5))
        x, target = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        margin = float(rng.uniform(-0.1, 0.1))
        gap = segment_segment_distances(np.tile(x, (n, 1)), np.tile(target, (n, 1)),
                                        obstacles.segment_starts, obstacles.segment_ends)
        expected = bool(np.all(gap >= obstacles.radii + margin))
        assert in_sight(x, target, obstacles, margin) == expected
        hidden += not expected
    assert 50 < hidden < 250
    assert in_sight((0.0, 0.0), (1.0, 0.0), Obstacles())
