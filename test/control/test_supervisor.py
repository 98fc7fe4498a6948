"""Progress watchdog, bounded recovery and the supervisor (plan, status) around the automaton."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_nav_ros.control import automaton
from hybrid_nav_ros.control.automaton import HybridController, Mode
from hybrid_nav_ros.control.carrot import CarrotParams
from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.params import ControllerParams
from hybrid_nav_ros.control.pipeline import ControlPipeline, SafetyParams, SupervisionParams
from hybrid_nav_ros.control.progress import ProgressParams, ProgressWatchdog
from hybrid_nav_ros.control.recovery import Recovery, RecoveryParams, Status, escape_normal
from hybrid_nav_ros.control.supervisor import Supervisor
from hybrid_nav_ros.sim.closed_loop import simulate
from hybrid_nav_ros.sim.supervised import SupervisedController
from hybrid_nav_ros.sim.worlds import world_from_dict

#: The dense world of issue 15: the hybrid dithers from t ≈ 22 s for over a minute.
DENSE_065 = {
    'name': 'dense_065', 'profile': 'robot', 'start': [0.0, 0.0],
    'target': [1.399743, 7.93896], 'obstacle_radius': 0.5,
    'obstacles': [[1.247006, 6.614791], [0.40063, 3.401549], [1.376425, 4.271789],
                  [0.349003, 5.79773], [-1.075419, 5.816603], [-2.018806, 4.730477],
                  [1.64741, 5.44638]],
    'max_time_s': 167.5,
}
DITHER_START_S = 22.0


# -- progress watchdog -----------------------------------------------------------------------
def test_watchdog_fires_a_window_after_the_last_progress():
    dog = ProgressWatchdog(ProgressParams(window_s=10.0, min_progress_m=0.2))
    times = np.arange(0.0, 30.0, 0.05)
    fired = None
    for t in times:
        distance = 5.0 - 0.3 * min(t, 5.0) + 0.05 * math.sin(5.0 * t)   # stalls at t = 5
        if dog.update(float(t), distance) and fired is None:
            fired = float(t)
    # The last 0.2 m step was reached before t = 5; the window ends 10 s later.
    assert fired is not None and 10.0 < fired <= 15.05


def test_watchdog_steady_progress_is_never_stuck_and_reset_restarts():
    dog = ProgressWatchdog(ProgressParams(window_s=2.0, min_progress_m=0.2))
    assert not any(dog.update(0.1 * k, 10.0 - 0.03 * k) for k in range(300))
    assert dog.update(40.0, 1.0) is False or dog.update(43.0, 1.0)
    dog.reset()
    assert not dog.update(50.0, 1.0)


def test_escape_episodes_give_stuck_before_the_window():
    dog = ProgressWatchdog(ProgressParams(window_s=10.0, max_escapes=3))
    states = [False, True, False, True, False, True]
    assert [dog.update(0.1 * k, 1.0, e) for k, e in enumerate(states)][-1]
    assert dog.escapes == 3


def test_zero_window_disables_the_watchdog():
    dog = ProgressWatchdog(ProgressParams(window_s=0.0))
    assert not any(dog.update(float(t), 1.0) for t in range(100))


def test_dense_065_dithering_is_stuck_within_the_window(monkeypatch):
    # The ESCAPE of ∇d̃_q alone (before the tangential ESCAPE at a reduced c) dithers here
    # from t ≈ 22 s for 90 s: 590 ESCAPE episodes while moving, inside a 0.4 × 0.1 m box.
    monkeypatch.setattr(automaton, 'tangential_escape', lambda g, radial, n: g)
    world = world_from_dict(DENSE_065)
    progress = ProgressParams(window_s=10.0, min_progress_m=0.2)
    ctl = SupervisedController(world.params, world.target, progress=progress,
                               recovery=RecoveryParams(max_recoveries=0))
    simulate(world, ctl, max_time_s=40.0)
    stuck = ctl.first(Status.STUCK)
    assert stuck is not None
    assert DITHER_START_S < stuck <= DITHER_START_S + progress.window_s + 1.0


def test_dense_065_is_crossed_without_dithering():
    # With the tangential ESCAPE at a reduced c (automaton.tangential_escape); 590 ESCAPE
    # episodes without it, 3 with it, 6 since the barrier scale follows c (controller.md §4.2).
    world = world_from_dict(DENSE_065)
    run = simulate(world)
    assert run.reached and not run.collided
    assert run.time_s < 40.0 and run.escapes <= 8
    for seed in range(3):
        noisy = simulate(world, noise_sigma=0.01, seed=seed)
        assert noisy.reached and not noisy.collided and noisy.time_s < 45.0


# -- recovery --------------------------------------------------------------------------------
def test_escape_normal_points_away_from_the_nearest_obstacle():
    disk = Obstacles(np.array([[1.0, 0.0]]), np.array([0.5]))
    assert escape_normal((0.3, 0.0), disk, 0.3) == pytest.approx((-1.0, 0.0))
    wall = Obstacles.from_segments(np.array([[-2.0, 1.0]]), np.array([[2.0, 1.0]]),
                                   np.array([0.2]))
    assert escape_normal((0.5, 0.5), wall, 0.3) == pytest.approx((0.0, -1.0))
    assert escape_normal((0.0, 0.0), Obstacles(), 0.3) is None


def test_backoff_goes_the_distance_and_never_closes_on_an_obstacle():
    disks = Obstacles(np.array([[0.8, 0.0], [-0.2, -1.2]]), np.array([0.5, 0.5]))
    rec = Recovery(RecoveryParams(backoff_m=0.3, backoff_speed_mps=0.2))
    x = np.array([0.2, 0.0])
    assert rec.start(0.0, x, disks, 'STUCK')
    least = disks.clearance(x)
    t = 0.0
    while (u := rec.command(t, x, disks, 0.3, 0.05)) is not None:
        x = x + 0.05 * np.asarray(u)
        assert disks.clearance(x) >= least - 1e-12
        least = min(least, disks.clearance(x))
        t += 0.05
    assert math.dist(x, (0.2, 0.0)) == pytest.approx(0.3, abs=0.011)
    assert not rec.active and rec.count == 1


def test_backoff_ends_at_the_timeout():
    disk = Obstacles(np.array([[1.0, 0.0]]), np.array([0.5]))
    rec = Recovery(RecoveryParams(backoff_m=5.0, backoff_timeout_s=1.0))
    rec.start(0.0, (0.4, 0.0), disk, 'BLOCKED')
    assert rec.command(0.5, (0.3, 0.0), disk, 0.3, 0.05) is not None
    assert rec.command(1.0, (0.2, 0.0), disk, 0.3, 0.05) is None


def test_recovery_is_bounded_then_failed_and_stopped():
    # The goal sits inside a ring of disks with 2 cm gaps (< 2 c_min): unreachable; the
    # robot must give up.
    radius = 1.02 / (2.0 * math.sin(math.pi / 10.0))
    ring = [[2.0 + radius * math.cos(a), radius * math.sin(a)]
            for a in np.linspace(0.0, 2.0 * math.pi, 10, endpoint=False)]
    world = world_from_dict({'start': [-2.0, 0.3], 'target': [2.0, 0.0],
                             'obstacle_radius': 0.5, 'obstacles': ring, 'max_time_s': 200})
    ctl = SupervisedController(world.params, world.target,
                               progress=ProgressParams(window_s=5.0),
                               recovery=RecoveryParams(max_recoveries=2))
    result = simulate(world, ctl)
    statuses = [s for _, s, _ in ctl.log]
    assert statuses.count(Status.RECOVERING) == 2
    assert statuses[-1] is Status.FAILED and not result.reached and not result.collided
    assert ctl.supervisor.recovery.count == 2
    assert 'after 2 recoveries' in ctl.log[-1][2]
    # Once FAILED the command is zero for good (until a new goal).
    sup = ctl.supervisor
    assert sup.tick((0.0, 0.0), world.obstacles, 500.0).u == (0.0, 0.0)
    sup.set_goal((-3.0, 0.0))
    assert sup.tick((-2.0, 0.3), world.obstacles, 501.0).status is Status.NAVIGATING


def test_blocked_is_reported_then_recovered_from():
    # Between two disks 2 cm apart (< 2 c_min): both detected even at c_min.
    disks = Obstacles(np.array([[0.0, 0.51], [0.0, -0.51]]), np.array([0.5, 0.5]))
    sup = Supervisor(HybridController(ControllerParams(), (3.0, 0.0)))
    first = sup.tick((-0.05, 0.0), disks, 0.0)
    assert first.status is Status.BLOCKED and first.u == (0.0, 0.0)
    second = sup.tick((-0.05, 0.0), disks, 0.05)
    assert second.status is Status.RECOVERING
    assert 'BLOCKED' in second.reason and sup.recovery.count == 1
    # On toward the target every step closes on both disks: the back-off waits for that way
    # (recovery.FALLBACK_WAIT_S), then backs out, away.
    moves = [sup.tick((-0.05, 0.0), disks, 0.05 * k).u for k in range(2, 30)]
    assert second.u == (0.0, 0.0) and moves[0] == (0.0, 0.0)
    assert any(u[0] < 0.0 for u in moves) and sup.recovery.count == 1


# -- supervisor with a plan -------------------------------------------------------------------
def _supervisor(**carrot):
    prm = ControllerParams()
    return Supervisor(HybridController(prm, (0.0, 0.0)), CarrotParams(**carrot))


def test_plan_carrot_is_the_target_and_changes_reset_the_state():
    sup = _supervisor(lookahead_m=1.0, reach_radius_m=0.3)
    assert sup.set_plan([(0.0, 0.0), (4.0, 0.0), (4.0, 4.0)]) is None
    assert sup.goal == (4.0, 4.0)
    x = np.zeros(2)
    targets = []
    for k in range(600):
        s = sup.tick(x, Obstacles(), 0.05 * k)
        targets.append(sup.controller.target)
        if s.status is Status.REACHED:
            break
        x = x + 0.05 * np.asarray(s.u)
    assert s.status is Status.REACHED and math.dist(x, (4.0, 4.0)) <= 0.05
    changes = sum(a != b for a, b in zip(targets, targets[1:])) + 1
    assert sup.tracker.changes == changes and 6 <= changes <= 12


def test_replan_to_the_same_goal_keeps_the_recovery_count():
    sup = _supervisor()
    sup.set_plan([(0.0, 0.0), (3.0, 0.0)])
    sup.recovery.count = 2
    sup.set_plan([(0.5, 0.0), (1.0, 1.0), (3.0, 0.0)])
    assert sup.recovery.count == 2
    sup.set_plan([(0.5, 0.0), (5.0, 0.0)])           # another goal: a fresh count
    assert sup.recovery.count == 0


# -- pipeline hooks -----------------------------------------------------------------------------
def _pipe() -> ControlPipeline:
    pipe = ControlPipeline(ControllerParams(), safety=SafetyParams(obstacle_source='obstacles'))
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    pipe.on_obstacles(0.0, [])
    return pipe


def test_plan_in_another_frame_is_rejected_with_the_reason():
    pipe = _pipe()
    reason = pipe.set_plan([(0.0, 0.0), (2.0, 0.0)], 'map')
    assert "frame 'map' is not 'odom'" in reason
    assert pipe.goal is None and pipe.status_dict(0.0)['status'] == 'IDLE'


def test_plan_sets_goal_and_carrot_and_reports_status():
    pipe = _pipe()
    assert pipe.set_plan([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 'odom') is None
    command = pipe.step(0.05)
    status = pipe.status_dict(0.05)
    assert status['status'] == 'NAVIGATING' and status['plan'] is True
    assert status['goal'] == [3.0, 3.0]
    # The farthest point in sight up to the default look-ahead (4 m): the corner (3, 0) is
    # 3 m along, then 1 m up the second leg.
    assert status['target'] == pytest.approx([3.0, 1.0])
    assert command.vx > 0.0 and status['carrot_changes'] == 1


def test_empty_plan_is_ignored_before_a_goal_and_ends_following_after():
    pipe = _pipe()
    assert pipe.set_plan([], 'odom') is None and pipe.goal is None
    pipe.set_plan([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 'odom')
    pipe.step(0.05)
    assert pipe.set_plan([], 'odom') is None
    pipe.step(0.1)
    status = pipe.status_dict(0.1)
    assert status['plan'] is False and status['target'] == [3.0, 3.0]


def test_non_finite_plan_is_rejected():
    assert 'finite' in _pipe().set_plan([(0.0, 0.0), (math.inf, 0.0)], 'odom')


def test_goal_pose_alone_still_works_and_drops_a_plan():
    pipe = _pipe()
    pipe.set_plan([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 'odom')
    pipe.set_goal(-2.0, 0.0)
    command = pipe.step(0.05)
    assert command.vx < 0.0
    status = pipe.status_dict(0.05)
    assert status['plan'] is False and status['goal'] == [-2.0, 0.0]


def test_a_republished_plan_does_not_reset_the_automaton():
    sup = _supervisor()
    sup.set_plan([(0.0, 0.0), (3.0, 0.0)])
    sup.tick((0.0, 0.0), Obstacles(), 0.0)
    sup.recovery.count = 1
    sup.set_plan([(0.0, 0.0), (3.0, 0.0)])
    sup.tick((0.1, 0.0), Obstacles(), 0.05)
    assert sup.tracker.changes == 1 and sup.recovery.count == 1


def test_infeasible_target_in_clear_sight_is_approached_straight():
    # The goal 0.5 m in front of a 4 m wall (it subtends about 150° there: inside H_q): the
    # automaton's flow comes to rest on ∂H_q short of it (INFEASIBLE). The segment to the goal
    # is clear of the wall, so the supervisor drives straight at it (eq. 7).
    prm = ControllerParams()
    wall = Obstacles.from_segments(np.array([[0.0, -2.0]]), np.array([[0.0, 2.0]]),
                                   np.array([0.23]), ids=[7])
    x, goal = (1.0, 0.0), (1.5, 0.0)
    alone = HybridController(prm, goal).tick(x, wall, 0.0)
    assert alone.mode is Mode.INFEASIBLE
    sup = Supervisor(HybridController(prm, goal))
    out = sup.tick(x, wall, 0.0)
    assert out.tick.mode is Mode.GO_TO_GOAL and out.status is Status.NAVIGATING
    assert out.tick.u == pytest.approx((prm.v_max, 0.0))
    assert sup.straight
    # A post on the segment to the goal: no straight approach (the automaton's tick stands).
    post = Obstacles(np.vstack((wall.centres, [[1.3, 0.3]])), np.array([0.23, 0.25]),
                     (7, 8), np.vstack((wall.half_axes, [[0.0, 0.0]])))
    sup.tick(x, post, 0.05)
    assert not sup.straight


def test_the_carrot_is_hidden_by_every_obstacle_perceived_not_only_the_automatons():
    # a row of disks whose inflated fits touch: the automaton gets only its nearest member
    # (nearest_of_overlapping); the carrot must not be in sight through the others
    row = Obstacles(np.array([[1.0, -0.5], [1.0, 0.0], [1.0, 0.5]]), np.full(3, 0.26))
    nearest = Obstacles(row.centres[:1], row.radii[:1], row.ids[:1])
    plan = [(0.0, 0.0), (4.0, 0.0)]
    for perceived, hidden in ((nearest, False), (row, True)):
        sup = _supervisor(lookahead_m=3.0, reach_radius_m=0.3)
        sup.set_plan(plan)
        sup.tick((0.0, 0.0), nearest, 0.0, perceived)
        assert (sup.controller.target[0] < 1.0) is hidden


def test_after_a_goal_the_robot_waits_for_a_plan_up_to_plan_wait_s():
    pipe = _pipe()
    pipe.set_supervision(SupervisionParams(carrot=CarrotParams(plan_wait_s=2.0)))
    pipe.set_goal(3.0, 0.0)

    def step(t):
        pipe.on_odom(t, 0.0, 0.0, 0.0)
        pipe.on_obstacles(t, [])
        return pipe.step(t)

    held = step(0.05)
    assert held.speed == 0.0 and 'waiting for a plan' in held.stop_reason
    assert step(1.9).speed == 0.0
    pipe.set_plan([(0.0, 0.0), (1.0, 1.0), (3.0, 0.0)], 'odom')
    moving = step(2.0)
    assert moving.speed > 0.0 and pipe.status_dict(2.0)['plan'] is True
    pipe.set_goal(-3.0, 0.0)                              # no plan comes: goes alone
    assert step(2.1).speed == 0.0
    alone = step(4.2)
    assert alone.vx < 0.0 and pipe.status_dict(4.2)['plan'] is False
