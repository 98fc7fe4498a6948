"""The visibility-graph planner among capsules: against the exact disk path, and in rooms."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.planning.planner import (PlannerParams, PlanningError, inflated_union,
                                             plan_path)
from hybrid_nav_ros.planning.shortest_path import shortest_path_length

RHO = 0.23      # robot radius + margin: the capsule radius of a wall


def walls(*segments, radius=RHO):
    """Capsules from ((ax, ay), (bx, by)) pairs, all of radius ``radius``."""
    a = np.array([s[0] for s in segments], float)
    b = np.array([s[1] for s in segments], float)
    return Obstacles.from_segments(a, b, np.full(len(a), radius))


def join(*groups):
    """One Obstacles of several, ids renumbered."""
    return Obstacles(np.vstack([g.centres for g in groups]),
                     np.concatenate([g.radii for g in groups]), (),
                     np.vstack([g.half_axes for g in groups]))


def clearance_along(points, obstacles, step=0.005):
    """Least dist(x, Ō_i) over points sampled every ``step`` along the polyline."""
    worst = math.inf
    for p, q in zip(points, points[1:]):
        n = max(2, int(math.dist(p, q) / step) + 1)
        for s in np.linspace(0.0, 1.0, n):
            worst = min(worst, float(obstacles.distances(p + s * (q - p)).min()))
    return worst


@pytest.mark.parametrize('seed', range(6))
def test_disjoint_disks_agree_with_the_exact_path(seed):
    # The circumscribed polygons contain the disks (so the plan is no shorter than the exact
    # path) and lie inside the disks of radius r/cos(π/4q) (so it is no longer than the exact
    # path among those).
    rng = np.random.default_rng(seed)
    centres = rng.uniform([1.0, -1.5], [7.0, 1.5], (6, 2))
    keep = [c for k, c in enumerate(centres)
            if all(math.dist(c, d) > 1.1 for d in centres[:k])]
    disks = Obstacles(np.array(keep), np.full(len(keep), 0.45))
    start, goal = (0.0, 0.1), (8.0, -0.1)
    params = PlannerParams(clearance_m=0.0, quad_segs=8, max_clearance_m=0.0)
    plan = plan_path(start, goal, disks, params)
    exact = shortest_path_length(start, goal, disks)
    grow = 1.0 / math.cos(math.pi / 32.0)
    outer = shortest_path_length(start, goal, Obstacles(disks.centres, disks.radii * grow))
    assert exact - 1e-9 <= plan.length <= outer + 1e-9
    assert plan.length == pytest.approx(exact, rel=0.01)
    assert clearance_along(plan.points, disks) >= -1e-6


def test_circumscribed_polygon_contains_the_capsule():
    obstacles = walls(((0.0, 0.0), (2.0, 1.0)))
    union = inflated_union(obstacles, 0.0, 3)
    ring = np.asarray(union.exterior.coords)
    # Every polygon edge stays outside the capsule: its midpoints are at distance >= ρ.
    mids = 0.5 * (ring[1:] + ring[:-1])
    assert min(float(obstacles.distances(m).min()) for m in mids) >= -1e-9


def test_wall_across_the_line_is_passed_round_an_end_with_clearance():
    obstacles = walls(((2.0, -1.0), (2.0, 3.0)))
    plan = plan_path((0.0, 0.0), (4.0, 0.0), obstacles,
                     PlannerParams(clearance_m=0.1, max_clearance_m=0.1))
    assert plan.clearance_m == 0.1
    assert np.allclose(plan.points[[0, -1]], [[0.0, 0.0], [4.0, 0.0]])
    assert clearance_along(plan.points, obstacles) >= 0.1 - 1e-6
    # Round the lower end (-1): two straight legs to a point just beyond its cap.
    corner = math.hypot(2.0, 1.0 + RHO + 0.1)
    assert plan.length == pytest.approx(2.0 * corner, rel=0.02)
    assert plan.points[:, 1].min() < -1.0


def test_u_trap_in_front_of_the_goal_is_left_by_its_open_side():
    # A U open toward the start (-x), the goal behind its bottom: the path must go round.
    trap = walls(((1.0, -1.0), (3.0, -1.0)), ((3.0, -1.0), (3.0, 1.0)),
                 ((3.0, 1.0), (1.0, 1.0)))
    plan = plan_path((0.0, 0.0), (5.0, 0.0), trap)
    assert clearance_along(plan.points, trap) >= 0.0
    assert np.abs(plan.points[:, 1]).max() > 1.0 + RHO       # goes round an arm
    assert plan.length < 5.0 + 2.0 * 2.0


def test_door_off_the_straight_line_between_two_rooms():
    # Wall x = 2 from y = -3 to 3 with a 0.9 m door centred at y = 2 (off the line y = 0).
    door_low, door_high = 1.55, 2.45
    room = walls(((2.0, -3.0), (2.0, door_low)), ((2.0, door_high), (2.0, 3.0)))
    plan = plan_path((0.0, 0.0), (4.0, 0.0), room, PlannerParams(clearance_m=0.1))
    assert clearance_along(plan.points, room) >= 0.0
    crossing = [p for p, q in zip(plan.points, plan.points[1:]) if (p[0] - 2) * (q[0] - 2) <= 0]
    assert crossing
    ys = [y for p, q in zip(plan.points, plan.points[1:]) if (p[0] - 2) * (q[0] - 2) <= 0
          for y in [p[1] + (2.0 - p[0]) * (q[1] - p[1]) / (q[0] - p[0])]]
    assert door_low < ys[0] < door_high


def test_narrow_door_needs_less_clearance_and_the_planner_retries():
    # Two closed rooms; door width 0.56 m: free width after inflation 0.56 - 2·0.23 = 0.10 m
    # < 2·0.1 clearance, so only a smaller clearance gets through.
    room = walls(((2.0, -3.0), (2.0, -0.28)), ((2.0, 0.28), (2.0, 3.0)),
                 ((-1.0, -3.0), (5.0, -3.0)), ((5.0, -3.0), (5.0, 3.0)),
                 ((5.0, 3.0), (-1.0, 3.0)), ((-1.0, 3.0), (-1.0, -3.0)))
    plan = plan_path((0.0, 0.0), (4.0, 0.0), room, PlannerParams(clearance_m=0.1))
    assert plan.clearance_m < 0.05
    assert clearance_along(plan.points, room) >= 0.0


def test_closed_room_has_no_path_and_says_why():
    box = walls(((1.0, -1.0), (3.0, -1.0)), ((3.0, -1.0), (3.0, 1.0)),
                ((3.0, 1.0), (1.0, 1.0)), ((1.0, 1.0), (1.0, -1.0)))
    with pytest.raises(PlanningError, match='no path'):
        plan_path((0.0, 0.0), (2.0, 0.0), box)


@pytest.mark.parametrize('which, start, goal', [('start', (2.0, 0.1), (5.0, 0.0)),
                                                ('goal', (0.0, 0.0), (2.05, 0.0))])
def test_start_or_goal_inside_an_obstacle_is_a_clear_error(which, start, goal):
    obstacles = join(walls(((2.0, -1.0), (2.0, 1.0))))
    with pytest.raises(PlanningError, match=f'{which} .* inside obstacle'):
        plan_path(start, goal, obstacles)


def test_non_finite_points_are_rejected():
    with pytest.raises(PlanningError, match='finite'):
        plan_path((math.nan, 0.0), (1.0, 0.0), Obstacles())


def test_free_space_is_the_straight_segment():
    plan = plan_path((0.0, 0.0), (3.0, 4.0), Obstacles())
    assert plan.length == pytest.approx(5.0)
    assert len(plan.points) == 2


def test_narrow_door_is_crossed_in_its_middle_with_the_widest_clearance():
    # Two rooms, a 0.9 m door centred at y = 1.1 (tb_rooms_door_09_off): the free width
    # after inflation is 0.9 - 2·0.23 = 0.44 m. With clearance_m alone the path rounds the
    # lower jamb's corner 0.1 m off its inflated cap; the widest clearance (about 0.21 m)
    # leaves it the door's middle.
    room = walls(((-1.0, -2.0), (7.0, -2.0)), ((7.0, -2.0), (7.0, 2.0)),
                 ((7.0, 2.0), (-1.0, 2.0)), ((-1.0, 2.0), (-1.0, -2.0)),
                 ((3.0, -2.0), (3.0, 0.65)), ((3.0, 1.55), (3.0, 2.0)))
    tight = plan_path((0.0, 0.0), (5.5, 0.0), room,
                      PlannerParams(clearance_m=0.1, max_clearance_m=0.1))
    plan = plan_path((0.0, 0.0), (5.5, 0.0), room)
    assert 0.18 < plan.clearance_m < 0.22
    assert clearance_along(plan.points, room) >= plan.clearance_m - 1e-6
    assert plan.length <= PlannerParams().max_detour * tight.length

    def crossing(points):
        for p, q in zip(points, points[1:]):
            if (p[0] - 3.0) * (q[0] - 3.0) <= 0.0 and p[0] != q[0]:
                return p[1] + (3.0 - p[0]) * (q[1] - p[1]) / (q[0] - p[0])
    assert abs(crossing(tight.points) - 1.1) > 0.1
    assert abs(crossing(plan.points) - 1.1) < 0.05
