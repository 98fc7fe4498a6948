"""Unicycle mappings, model and closed loop (controller.md §7): exactness, limits, clearance."""

import dataclasses
import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.control.unicycle_mapping import (MAPPINGS, UnicycleParams, check_inflated,
                                                     control_point, feasibility_warnings,
                                                     heading_command, inflated_obstacles,
                                                     inflated_params, lookahead_command,
                                                     lookahead_point)
from hybrid_nav_ros.errors import HybridNavError, ParameterError
from hybrid_nav_ros.sim.unicycle_model import (UnicycleModel, arc_sagitta, arc_step,
                                               body_obstacles, simulate_unicycle)
from hybrid_nav_ros.sim.worlds import load_world

TB = UnicycleParams()
#: l = 0.15 ≥ v_max/ω_max = 0.28/1.9: the look-ahead map never saturates (the default 0.1 does)
UNSATURATED = dataclasses.replace(TB, lookahead_m=0.15)
TURTLEBOT_WORLDS = ('turtlebot_1_single', 'turtlebot_2_two', 'turtlebot_3_four_down',
                    'turtlebot_4_reduction')
# Robot-scale worlds (b_o = 0.5, robot profile v_max 0.3) and the look-ahead that keeps the
# grown disks disjoint (paper eq. 4): the narrowest gaps are 0.22 m (four_down) and 0.13 m
# (second_evasion) between b_o disks, so l must stay below half of that.
ROBOT_LOOKAHEAD = {'robot_1_single': 0.15, 'robot_2_two': 0.15, 'robot_3_four_down': 0.1,
                   'robot_4_reduction': 0.15, 'robot_code_4_second_evasion': 0.06,
                   'robot_code_5_four_obstacles': 0.15, 'robot_code_custom': 0.15}


def point_velocity(v: float, omega: float, theta: float, lookahead: float) -> np.ndarray:
    """ṗ = R(θ)·diag(1, l)·(v, ω) (controller.md §7a), l = lookahead."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * v - s * lookahead * omega, s * v + c * lookahead * omega])


def random_commands(n: int, speed: float, seed: int) -> list[tuple[np.ndarray, float]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        ang, mag = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, speed)
        out.append((mag * np.array([math.cos(ang), math.sin(ang)]),
                    float(rng.uniform(-math.pi, math.pi))))
    return out


# -- look-ahead mapping (controller.md §7a) -------------------------------------------------------
def test_lookahead_map_is_exact_when_unsaturated() -> None:
    # |u| <= 0.28 gives |v| <= 0.28 < 0.31 and |omega| <= 0.28/0.15 = 1.87 < 1.9: no scaling.
    h = 1e-6
    for u, theta in random_commands(300, 0.28, seed=1):
        pose = (0.4, -1.2, theta)
        v, omega = lookahead_command(u, theta, UNSATURATED)
        p0 = np.array(control_point(pose, UNSATURATED))
        p1 = np.array(control_point(arc_step(pose, v, omega, h), UNSATURATED))
        # Forward difference along the exact model: error O(h |u| |omega|) ~ 1e-6.
        assert np.allclose((p1 - p0) / h, u, atol=1e-5)
        assert point_velocity(v, omega, theta, UNSATURATED.lookahead_m) \
            == pytest.approx(u, abs=1e-12)


def test_lookahead_chord_over_one_control_step_deviates_by_half_the_turn() -> None:
    """With (v, ω) held over dt, p moves on an arc: |Δp − dt·u| ≤ dt|u|·|ω|dt/2."""
    dt = 0.05
    for u, theta in random_commands(100, 0.28, seed=2):
        pose = (0.0, 0.0, theta)
        v, omega = lookahead_command(u, theta, UNSATURATED)
        moved = (np.array(control_point(arc_step(pose, v, omega, dt), UNSATURATED))
                 - np.array(control_point(pose, UNSATURATED)))
        bound = dt * np.hypot(*u) * abs(omega) * dt / 2.0
        assert np.hypot(*(moved - dt * u)) <= bound * (1.0 + 1e-9) + 1e-15


def test_saturation_respects_limits_and_keeps_direction() -> None:
    scaled = 0
    for u, theta in random_commands(400, 3.0, seed=3):
        v, omega = lookahead_command(u, theta, TB)
        assert abs(v) <= TB.v_max * (1 + 1e-12)
        assert abs(omega) <= TB.omega_max * (1 + 1e-12)
        pdot = point_velocity(v, omega, theta, TB.lookahead_m)
        n = np.hypot(*u)
        if n == 0.0:
            continue
        assert abs(pdot[0] * u[1] - pdot[1] * u[0]) <= 1e-12 * n    # parallel ...
        assert pdot @ u > 0.0                                         # ... and same sense
        if np.hypot(*pdot) < n * (1 - 1e-9):                          # scaled: a limit is hit
            scaled += 1
            assert max(abs(v) / TB.v_max, abs(omega) / TB.omega_max) == pytest.approx(1.0)
    assert scaled > 100


def test_no_reverse_never_backs_up_and_never_opposes_u() -> None:
    forward = dataclasses.replace(TB, allow_reverse=False)
    for u, theta in random_commands(400, 1.0, seed=4):
        v, omega = lookahead_command(u, theta, forward)
        assert v >= 0.0
        assert abs(omega) <= forward.omega_max * (1 + 1e-12)
        assert point_velocity(v, omega, theta, forward.lookahead_m) @ u >= -1e-15
        if math.cos(theta) * u[0] + math.sin(theta) * u[1] >= 0.0:    # u ahead: unchanged
            assert (v, omega) == lookahead_command(u, theta, TB)


def test_no_reverse_turns_on_the_spot_when_u_is_straight_behind() -> None:
    forward = dataclasses.replace(UNSATURATED, allow_reverse=False)
    v, omega = lookahead_command((-0.2, 0.0), 0.0, forward)
    assert v == 0.0
    assert omega == pytest.approx(0.2 / forward.lookahead_m)          # the exact tie turns left
    v, omega = lookahead_command((-0.2, -0.01), 0.0, forward)         # behind, a bit right
    assert v == 0.0 and omega < 0.0


def test_bad_input_raises_before_any_motion() -> None:
    with pytest.raises(HybridNavError, match='u'):
        lookahead_command((math.nan, 0.0), 0.0, TB)
    with pytest.raises(HybridNavError, match='theta'):
        heading_command((0.1, 0.0), math.inf, TB)
    model = UnicycleModel(TB, (1.0, 2.0, 0.5))
    with pytest.raises(HybridNavError):
        model.step(math.nan, 0.0, 0.05)
    assert model.pose == (1.0, 2.0, 0.5) and model.body_twist() == (0.0, 0.0)
    with pytest.raises(ParameterError, match='mapping'):
        UnicycleParams(mapping='dubins')
    with pytest.raises(ParameterError, match='lookahead_m'):
        UnicycleParams(lookahead_m=0.0)


# -- heading alignment (controller.md §7b) --------------------------------------------------------
def test_heading_law_turns_toward_u_and_drives_only_forward() -> None:
    left = heading_command((0.0, 0.2), 0.0, TB)
    right = heading_command((0.0, -0.2), 0.0, TB)
    assert left[1] > 0.0 and right[1] == pytest.approx(-left[1])
    assert left[0] == pytest.approx(0.5 * 0.2)                        # (1 + cos 90°)/2
    assert heading_command((0.2, 0.0), 0.0, TB) == pytest.approx((0.2, 0.0))
    behind = heading_command((-0.2, 1e-9), 0.0, TB)
    assert behind[0] == pytest.approx(0.0, abs=1e-12)
    assert abs(behind[1]) == pytest.approx(TB.omega_max)              # 0.8 + 0.8π > 1.9
    assert heading_command((5.0, 0.0), 0.0, TB)[0] == TB.v_max
    assert heading_command((0.0, 0.0), 1.0, TB) == (0.0, 0.0)
    for u, theta in random_commands(200, 3.0, seed=5):
        v, omega = heading_command(u, theta, TB)
        assert 0.0 <= v <= TB.v_max and abs(omega) <= TB.omega_max


# -- model ------------------------------------------------------------------------------------
def test_arc_step_matches_fine_euler_and_straight_line() -> None:
    pose, v, omega, dt = (0.3, -0.2, 0.7), 0.31, 1.9, 0.6
    x, y, theta = pose
    n = 100_000                                   # Euler's global error ~ v·ω·dt²/(2n) = 1e-6
    for _ in range(n):
        x, y, theta = (x + dt / n * v * math.cos(theta), y + dt / n * v * math.sin(theta),
                       theta + dt / n * omega)
    assert arc_step(pose, v, omega, dt) == pytest.approx((x, y, theta), abs=2e-6)
    x, y, theta = arc_step((0.0, 0.0, math.pi / 2), 0.2, 0.0, 0.5)
    assert (x, y, theta) == pytest.approx((0.0, 0.1, math.pi / 2), abs=1e-15)
    nearly_straight = arc_step((0.0, 0.0, 0.0), 0.2, 1e-9, 0.5)
    assert nearly_straight == pytest.approx((0.1, 2.5e-11, 5e-10), abs=1e-13)


def test_arc_sagitta_bounds_the_distance_from_arc_to_chord() -> None:
    pose, v, omega, dt = (0.0, 0.0, 0.0), 0.31, 1.9, 0.4
    end = np.array(arc_step(pose, v, omega, dt)[:2])
    worst = 0.0
    for s in np.linspace(0.0, dt, 201):
        p = np.array(arc_step(pose, v, omega, s)[:2])
        worst = max(worst, abs(end[0] * p[1] - end[1] * p[0]) / np.hypot(*end))
    assert worst == pytest.approx(arc_sagitta(v, omega, dt), rel=1e-4)
    assert arc_sagitta(0.3, 0.0, 0.1) == 0.0


def test_model_applies_velocity_and_acceleration_limits() -> None:
    prm = dataclasses.replace(TB, v_accel_limit=1.0, omega_accel_limit=2.0)
    model = UnicycleModel(prm, (0.0, 0.0, 0.0))
    speeds = []
    for _ in range(20):
        model.step(5.0, -5.0, 0.05)
        speeds.append(model.body_twist())
    assert [s[0] for s in speeds[:6]] == pytest.approx([0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
    assert speeds[-1] == pytest.approx((TB.v_max, -TB.omega_max))
    free = UnicycleModel(TB, (0.0, 0.0, 0.0))
    free.step(-1.0, 0.5, 0.05)
    assert free.body_twist() == (-TB.v_max, 0.5)


# -- radii ------------------------------------------------------------------------------------
def test_inflation_adds_l_and_names_what_to_change() -> None:
    tb = profile('turtlebot')
    assert inflated_params(tb, 0.15).obstacle_radius == pytest.approx(0.58)
    assert inflated_params(tb, 0.0) is tb
    tight = profile('paper')                       # b_o 0.3, c0 0.3, delta 0.03
    with pytest.raises(ParameterError, match='c0') as info:
        inflated_params(tight, 0.5)
    assert 'above 0.3738' in str(info.value)      # (√2 − 1)·0.8 + √2·0.03
    grown = inflated_obstacles(Obstacles.from_points([(0.0, 0.0), (1.2, 0.0)], 0.5), 0.15)
    assert grown.radii.tolist() == pytest.approx([0.65, 0.65])
    with pytest.raises(ParameterError, match='lookahead_m'):
        check_inflated(grown, inflated_params(profile('robot'), 0.15))


def test_body_obstacles_remove_the_margin_and_reject_a_too_small_world() -> None:
    body = body_obstacles(Obstacles.from_points([(1.0, 0.0)], 0.43), TB)
    assert body.radii.tolist() == pytest.approx([0.38])             # r_obs 0.2 + robot 0.18
    with pytest.raises(ParameterError, match='robot_radius_m'):
        body_obstacles(Obstacles.from_points([(1.0, 0.0)], 0.2), TB)


def test_speed_check_warns_when_turns_would_saturate() -> None:
    assert feasibility_warnings(profile('turtlebot'), UNSATURATED) == []
    (msg,) = feasibility_warnings(profile('robot'), UNSATURATED)     # 0.3/0.15 = 2 > 1.9
    assert 'omega_max' in msg and '0.158' in msg and '95%' in msg
    (msg,) = feasibility_warnings(profile('turtlebot'), TB)          # 0.28/0.1 = 2.8 > 1.9
    assert 'no less than 68%' in msg                                 # 0.1·1.9/0.28
    assert feasibility_warnings(profile('robot'), dataclasses.replace(TB, mapping='heading')) \
        == []
    assert len(feasibility_warnings(profile('paper'), TB)) == 2      # v_max 0.5 > 0.31 too


# -- closed loop ------------------------------------------------------------------------------
def assert_run_within_limits(run, prm: UnicycleParams) -> None:
    twists = np.asarray(run.trajectory.twist)
    assert np.abs(twists[:, 0]).max() <= prm.v_max * (1 + 1e-12)
    assert np.abs(twists[:, 1]).max() <= prm.omega_max * (1 + 1e-12)


def flow_increases(run) -> list[float]:
    """V_q(next controlled point) − V_q(point) on every flow tick that increased it."""
    tr = run.trajectory
    return [after - now for mode, now, after in zip(tr.mode, tr.potential, tr.potential_next)
            if mode in ('GO_TO_GOAL', 'AVOIDING') and after > now + 1e-12 * max(1.0, now)]


def assert_potential_never_increases_along_flows(run) -> None:
    """Paper Fig. 6 on p: holds because ṗ = u (up to the O(dt²) arc of one step)."""
    assert flow_increases(run) == []


@pytest.mark.parametrize('name', TURTLEBOT_WORLDS + tuple(ROBOT_LOOKAHEAD))
def test_lookahead_reaches_with_the_body_clear(name: str) -> None:
    world = load_world(name)
    prm = dataclasses.replace(TB, lookahead_m=ROBOT_LOOKAHEAD.get(name, TB.lookahead_m))
    run = simulate_unicycle(world, prm, 'lookahead')
    assert run.reached and not run.collided
    # p outside b_o + l keeps the axle outside b_o: body clearance >= the safety margin.
    assert run.min_clearance_m > prm.safety_margin_m
    grown = inflated_obstacles(world.obstacles, prm.lookahead_m)
    assert min(grown.clearance(p) for p in run.trajectory.point) > 0.0
    assert_run_within_limits(run, prm)
    assert_potential_never_increases_along_flows(run)
    # goal reached = base_link (the axle centre) within tolerance, after the final approach
    assert math.dist(run.trajectory.x[-1], world.target) <= world.params.goal_tolerance
    assert run.trajectory.mode[-2] == 'APPROACH' and run.trajectory.mode[-1] == 'REACHED'


@pytest.mark.parametrize('mapping', MAPPINGS)
def test_offline_run_ends_with_base_link_on_the_goal_unless_disabled(mapping: str) -> None:
    world = load_world('turtlebot_2_two')
    tol = world.params.goal_tolerance
    run = simulate_unicycle(world, TB, mapping)
    assert run.reached and math.dist(run.trajectory.x[-1], world.target) <= tol
    short = simulate_unicycle(world, dataclasses.replace(TB, final_approach=False), mapping)
    # without it only the controlled point arrives: base_link stops up to l + tol short
    gap = math.dist(short.trajectory.x[-1], world.target)
    if mapping == 'lookahead':
        assert TB.lookahead_m - tol <= gap <= TB.lookahead_m + tol
        assert run.time_s > short.time_s
    else:
        assert gap <= tol and 'APPROACH' not in run.trajectory.mode      # l = 0: no approach


@pytest.mark.parametrize('name', TURTLEBOT_WORLDS + tuple(ROBOT_LOOKAHEAD))
def test_heading_mapping_reaches_without_contact(name: str) -> None:
    """What the heading law achieves here (no guarantee transfers, §7b): it reaches the
    target without body contact on these worlds; its measured body clearance (0.11–0.27 m)
    is below the look-ahead's, so only > 0 is asserted."""
    run = simulate_unicycle(load_world(name), TB, 'heading')
    assert run.reached and not run.collided and run.min_clearance_m > 0.0
    assert min(v for v, _ in run.trajectory.twist) >= 0.0
    assert_run_within_limits(run, TB)


def test_lookahead_mapping_keeps_the_descent_of_v_q() -> None:
    """The look-ahead map never lets V_q rise on a flow tick. (Measured before the tangential
    ESCAPE at a reduced c, the heading law's lagging axle let V_q rise on 19 flow ticks of
    robot_code_5_four_obstacles, all next to ESCAPE ↔ GO_TO_GOAL alternations; with it, on
    none of the shipped worlds. Nothing guarantees that for the heading law, controller.md §7b.)"""
    world = load_world('robot_code_5_four_obstacles')
    assert flow_increases(simulate_unicycle(world, TB, 'lookahead')) == []


@pytest.mark.parametrize('theta0', [math.pi, -math.pi / 2])
def test_no_reverse_robot_starting_away_from_the_target_reaches(theta0: float) -> None:
    prm = dataclasses.replace(TB, allow_reverse=False)
    run = simulate_unicycle(load_world('turtlebot_2_two'), prm, theta0=theta0)
    assert run.reached and run.min_clearance_m > prm.safety_margin_m
    assert min(v for v, _ in run.trajectory.twist) >= 0.0


def test_acceleration_limited_base_reaches_and_changes_speed_gradually() -> None:
    prm = dataclasses.replace(TB, v_accel_limit=1.0, omega_accel_limit=2.0)
    world = load_world('turtlebot_3_four_down')
    run = simulate_unicycle(world, prm, 'lookahead')
    assert run.reached and run.min_clearance_m > prm.safety_margin_m
    steps = np.abs(np.diff(np.asarray(run.trajectory.twist)[:-1], axis=0))
    dt = world.params.dt
    assert steps[:, 0].max() <= 1.0 * dt + 1e-12 and steps[:, 1].max() <= 2.0 * dt + 1e-12


def test_lookahead_point_and_unchanged_world_params() -> None:
    assert lookahead_point(1.0, 2.0, math.pi / 2, 0.15) == pytest.approx((1.0, 2.15))
    world = load_world('turtlebot_1_single')
    run = simulate_unicycle(world, TB, 'lookahead', noise_sigma=0.01, seed=3)
    assert run.controller == 'hybrid-unicycle-lookahead' and run.noise_sigma == 0.01
    assert world.params.obstacle_radius == 0.43                       # inflation is a copy
    assert run.reached and run.min_clearance_m > TB.safety_margin_m
