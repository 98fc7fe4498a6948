"""The collision gate (REAL_WORLD R5): closed-form contact distances against sampled paths, and
the property that the gated command never brings the predicted body inside the stop margin."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.gate import (MAX_SWEEP_SAMPLES, GateParams, arc_contact_distance,
                                         clear_pass,
                                         gate_command, least_clearance,
                                         line_contact_distance, swept_returns)
from hybrid_nav_ros.errors import ParameterError

BODY = 0.18
PARAMS = GateParams(horizon_s=1.0, stop_margin_m=0.05)
REACH = BODY + PARAMS.stop_margin_m


def path_centres(vx: float, vy: float, wz: float, unicycle: bool, duration: float,
                 samples: int = 2000) -> np.ndarray:
    """Body centre along the held command, sampled (base_link at t = 0)."""
    t = np.linspace(0.0, duration, samples)
    if not unicycle or abs(wz) < 1e-12:
        return np.column_stack((vx * t, vy * t))
    theta = wz * t
    return np.column_stack((vx / wz * np.sin(theta), vx / wz * (1.0 - np.cos(theta))))


def sampled_contact(centres: np.ndarray, points: np.ndarray, reach: float) -> float:
    """Path length to the first sample within reach of a point (inf if none)."""
    d = np.linalg.norm(centres[:, None, :] - points[None, :, :], axis=2).min(axis=1)
    steps = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(centres, axis=0), axis=1))]
    inside = np.nonzero(d < reach)[0]
    return math.inf if not len(inside) else float(steps[inside[0]])


def test_straight_at_a_wall_the_command_is_scaled_to_reach_the_margin_at_the_horizon():
    wall = np.column_stack((np.full(21, 1.0), np.linspace(-1.0, 1.0, 21)))
    res = gate_command(1.0, 0.0, 0.0, wall, BODY, PARAMS, unicycle=False)
    sigma = 1.0 - REACH
    assert res.contact_distance == pytest.approx(sigma)
    assert res.scale == pytest.approx(sigma / 1.0)
    assert res.vx == pytest.approx(sigma) and res.vy == 0.0 and res.intervened


def test_a_far_or_sideways_return_leaves_the_command_unchanged():
    points = np.array([[3.0, 0.0], [0.0, 1.0]])
    res = gate_command(0.3, 0.0, 0.0, points, BODY, PARAMS, unicycle=False)
    assert (res.vx, res.vy, res.scale, res.intervened) == (0.3, 0.0, 1.0, False)
    behind = gate_command(-0.3, 0.0, 0.0, np.array([[0.5, 0.0]]), BODY, PARAMS, unicycle=False)
    assert not behind.intervened


def test_inside_the_margin_only_moves_away_pass_and_the_unicycle_keeps_turning():
    near = np.array([[0.2, 0.0]])
    toward = gate_command(0.2, 0.0, 0.7, near, BODY, PARAMS, unicycle=True)
    assert (toward.vx, toward.vy, toward.wz) == (0.0, 0.0, 0.7) and toward.intervened
    away = gate_command(-0.2, 0.0, 0.0, near, BODY, PARAMS, unicycle=True)
    assert away.vx == -0.2 and not away.intervened


def test_non_finite_commands_become_zero_and_disabled_gate_passes_everything():
    res = gate_command(math.nan, 0.0, 0.0, np.zeros((0, 2)), BODY, PARAMS, unicycle=False)
    assert (res.vx, res.vy, res.wz) == (0.0, 0.0, 0.0) and res.intervened
    off = GateParams(enabled=False)
    res = gate_command(0.3, 0.0, 0.0, np.array([[0.1, 0.0]]), BODY, off, unicycle=False)
    assert res.vx == 0.3 and not res.intervened


def test_parameters_are_range_checked():
    with pytest.raises(ParameterError, match='horizon_s'):
        GateParams(horizon_s=0.0)
    with pytest.raises(ParameterError, match='stop_margin_m'):
        GateParams(stop_margin_m=-0.1)


coords = st.floats(-3.0, 3.0, allow_nan=False)
point_sets = st.lists(st.tuples(coords, coords), min_size=1, max_size=12).map(np.array)


@settings(max_examples=150, deadline=None)
@given(v=st.floats(-0.5, 0.5), w=st.floats(-2.0, 2.0), points=point_sets)
def test_arc_and_line_contact_distances_match_the_sampled_path(v, w, points):
    points = points[np.hypot(points[:, 0], points[:, 1]) > REACH + 1e-3]
    if not len(points) or abs(v) < 1e-3:
        return
    if abs(w) < 1e-3:
        exact = line_contact_distance(math.copysign(1.0, v), 0.0, points, REACH, math.inf)
        centres = path_centres(math.copysign(1.0, v), 0.0, 0.0, False, 6.0)
    else:
        exact = arc_contact_distance(v, w, points, REACH, math.inf)
        turn_time = 2.0 * math.pi / abs(w)
        centres = path_centres(v, 0.0, w, True, turn_time, samples=4000)
    sampled = sampled_contact(centres, points, REACH)
    path_length = float(np.sum(np.linalg.norm(np.diff(centres, axis=0), axis=1)))
    step = path_length / (len(centres) - 1)
    if math.isinf(sampled):
        assert exact >= path_length - 2 * step or math.isinf(exact)
    else:
        assert exact == pytest.approx(sampled, abs=2 * step + 1e-6)


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-0.5, 0.5), vy=st.floats(-0.5, 0.5), w=st.floats(-2.0, 2.0),
       unicycle=st.booleans(), points=point_sets)
def test_the_gated_command_never_brings_the_predicted_body_inside_the_margin(
        vx, vy, w, unicycle, points):
    if unicycle:
        vy = 0.0
    start_clear = np.hypot(points[:, 0], points[:, 1]).min()
    res = gate_command(vx, vy, w, points, BODY, PARAMS, unicycle)
    assert all(math.isfinite(c) for c in (res.vx, res.vy, res.wz))
    assert math.hypot(res.vx, res.vy) <= math.hypot(vx, vy) + 1e-12
    centres = path_centres(res.vx, res.vy, res.wz, unicycle, PARAMS.horizon_s, samples=400)
    clear = np.linalg.norm(centres[:, None, :] - points[None, :, :], axis=2).min(axis=1)
    if start_clear >= REACH:
        assert clear.min() >= REACH - 1e-6
    else:   # already inside: the first motion does not close in on the near returns
        # moving strictly away to first order; an arc's curvature is second order in the step
        assert clear[1] >= start_clear - 1e-5 or res.vx == res.vy == 0.0


def test_applied_every_tick_the_robot_slows_down_and_never_reaches_the_margin():
    wall = np.column_stack((np.full(41, 1.0), np.linspace(-2.0, 2.0, 41)))
    x, dt = 0.0, 0.05
    for _ in range(400):
        res = gate_command(0.5, 0.0, 0.0, wall - [x, 0.0], BODY, PARAMS, unicycle=False)
        x += res.vx * dt
    assert 1.0 - x >= REACH - 1e-9
    assert 1.0 - x == pytest.approx(REACH, abs=0.01)      # and it does get there


def test_gate_points_keep_returns_and_too_close_beams_in_base_link():
    from hybrid_nav_ros.perception.scan import ScanParams, extract_obstacles
    mount = ScanParams(laser_x_m=0.1, laser_y_m=0.0, laser_yaw_rad=math.pi / 2)
    ranges = np.array([1.0, math.nan, math.inf, -math.inf, 0.01, 50.0])
    pts = extract_obstacles(ranges, 0.0, math.pi / 2, 0.1, 12.0, (0.0, 0.0, 0.0), mount,
                            inflation=0.2).returns      # robot at the origin: base_link
    # beam 0 (laser +x = base +y) at 1 m; beam 3 (−inf, laser −y = base +x) at range_min
    np.testing.assert_allclose(pts, [[0.1, 1.0], [0.2, 0.0]], atol=1e-12)


# -- moving returns: G4 (prediction along the tracked velocity) and G5 (yield) ---------------

def test_a_moving_return_is_swept_along_its_velocity_one_point_per_step_capped():
    points = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    velocities = np.array([[0.0, -0.5], [0.0, 0.0], [100.0, 0.0]])
    swept, moving = swept_returns(points, velocities, 1.0, 0.02)
    first = swept[3:3 + 25]                             # 0.5 m in 0.02 m steps: 25 samples
    assert first[:, 0] == pytest.approx(1.0) and first[-1, 1] == pytest.approx(-0.5)
    assert np.abs(np.diff(np.r_[0.0, first[:, 1]])).max() <= 0.02 + 1e-12
    assert len(swept) == 3 + 25 + MAX_SWEEP_SAMPLES           # the fast one is capped
    assert moving.tolist() == [True, False, True] + [True] * (25 + MAX_SWEEP_SAMPLES)
    static, mask = swept_returns(points, np.zeros((3, 2)), 1.0, 0.02)
    assert static is points and not mask.any()
    assert swept_returns(points, velocities, 1.0, 0.0)[0] is points       # step 0: off


def test_a_person_crossing_ahead_slows_the_robot_that_the_static_gate_lets_through():
    # a person's front 0.45 m ahead and 0.5 m to the left, walking right at 0.5 m/s
    person = np.array([[0.45, 0.5]])
    walking = np.array([[0.0, -0.5]])
    static = gate_command(0.3, 0.0, 0.0, person, BODY, PARAMS, unicycle=True)
    moving = gate_command(0.3, 0.0, 0.0, person, BODY, PARAMS, unicycle=True,
                          velocities=walking)
    assert not static.intervened
    assert moving.intervened and 0.0 <= moving.vx < 0.3


def test_a_person_walking_into_the_robot_makes_it_back_off_not_freeze():
    ahead = np.array([[0.6, 0.0]])                  # 0.6 m ahead, walking at the robot
    toward = np.array([[-0.5, 0.0]])
    res = gate_command(0.2, 0.0, 0.4, ahead, BODY, PARAMS, unicycle=True, velocities=toward,
                       yield_speed=0.25)
    assert (res.vx, res.wz) == (-0.25, 0.0) and 'yielding' in res.reason   # straight back
    held = gate_command(0.2, 0.0, 0.4, ahead, BODY, PARAMS, unicycle=True, velocities=toward,
                        can_reverse=False)
    assert (held.vx, held.wz) == (0.0, 0.4)                   # no reverse: G3's stop
    wall = np.array([[-0.35, 0.0]])               # a wall behind: backing off would hit it
    boxed = gate_command(0.2, 0.0, 0.4, np.vstack((ahead, wall)), BODY, PARAMS, unicycle=True,
                         velocities=np.vstack((toward, [[0.0, 0.0]])))
    assert (boxed.vx, boxed.wz) == (0.0, 0.4)
    side = gate_command(0.2, 0.0, 0.0, ahead, BODY, PARAMS, unicycle=False, velocities=toward)
    assert 'yielding' in side.reason and abs(side.vy) > 0.1            # off the person's line
    assert least_clearance(ahead, toward, side.vx, side.vy, 2.0) > 0.2


def test_least_clearance_is_the_closest_approach_under_relative_motion():
    person = np.array([[1.0, 1.0]])
    assert least_clearance(person, np.array([[0.0, -1.0]]), 0.0, 0.0, 3.0) == pytest.approx(1.0)
    assert least_clearance(person, np.array([[0.0, -1.0]]), 0.0, 0.0, 0.5) == pytest.approx(
        math.hypot(1.0, 0.5))                                   # not yet there at T
    assert least_clearance(person, np.zeros((1, 2)), 1.0, 1.0, 2.0) == pytest.approx(0.0)


velocity_sets = st.lists(st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8)),
                         min_size=12, max_size=12).map(np.array)


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-0.5, 0.5), vy=st.floats(-0.5, 0.5), w=st.floats(-2.0, 2.0),
       unicycle=st.booleans(), points=point_sets, velocities=velocity_sets,
       still=st.lists(st.booleans(), min_size=12, max_size=12))
def test_the_gated_command_keeps_the_margin_from_where_moving_returns_will_be(
        vx, vy, w, unicycle, points, velocities, still):
    """G4: over the horizon of the gated command the body keeps reach − step/2 from every
    return at its predicted position p + w·t (relative motion), or the command recedes."""
    if unicycle:
        vy = 0.0
    vel = velocities[:len(points)] * ~np.array(still[:len(points)])[:, None]
    res = gate_command(vx, vy, w, points, BODY, PARAMS, unicycle, velocities=vel)
    assert all(math.isfinite(c) for c in (res.vx, res.vy, res.wz))
    assert math.hypot(res.vx, res.vy) <= math.hypot(vx, vy) + 1e-12
    t = np.linspace(0.0, PARAMS.horizon_s, 400)
    centres = path_centres(res.vx, res.vy, res.wz, unicycle, PARAMS.horizon_s, samples=400)
    where = points[None, :, :] + vel[None, :, :] * t[:, None, None]          # (time, point)
    clear = np.linalg.norm(centres[:, None, :] - where, axis=2).min(axis=1)
    swept, _ = swept_returns(points, vel, PARAMS.moving_horizon_s, PARAMS.sweep_step_m,
                             REACH)
    d = np.hypot(swept[:, 0], swept[:, 1])
    if d.min() >= REACH:                           # G1/G2: outside every predicted reach
        assert clear.min() >= REACH - PARAMS.sweep_step_m / 2 - 1e-6
    elif 'yielding' in res.reason:                 # G5: closer to no return than standing still
        t_m = np.linspace(0.0, PARAMS.moving_horizon_s, 801)[:, None, None]
        moved = np.linalg.norm(points + (vel - [res.vx, res.vy]) * t_m, axis=2).min()
        still = np.linalg.norm(points + vel * t_m, axis=2).min()
        assert moved > still
    elif vx or vy:                                 # G3 inside: the motion recedes from
        near = swept[d <= d.min() + PARAMS.inside_tolerance_m]     # the nearest ones
        assert (near @ np.array([res.vx, res.vy]) < 0.0).all() or res.vx == res.vy == 0.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)), min_size=1,
                max_size=30),
       st.floats(-0.4, 0.4), st.floats(-0.4, 0.4), st.floats(-1.0, 1.0), st.booleans(),
       st.floats(0.0, 0.5))
def test_the_clear_pass_is_what_the_gate_returns(points, vx, vy, wz, unicycle, looser):
    """Whenever the distance bound decides (every static return beyond reach + travel), the
    result is gate_command's own, field for field; a bound below the least distance (a robot
    that moved since the scan) decides less often, never differently."""
    pts = np.array(points)
    vy = 0.0 if unicycle else vy
    least = math.sqrt(float(np.einsum('ij,ij->i', pts, pts).min())) - looser
    quick = clear_pass(vx, vy, wz, least, BODY, PARAMS)
    full = gate_command(vx, vy, wz, pts, BODY, PARAMS, unicycle=unicycle)
    if quick is not None:
        assert quick == full
    if least >= REACH + math.hypot(vx, vy) * PARAMS.horizon_s:
        assert quick is not None


def test_the_clear_pass_leaves_close_or_unknown_returns_to_the_gate():
    assert clear_pass(0.3, 0.0, 0.0, REACH + 0.29, BODY, PARAMS) is None      # within travel
    assert clear_pass(0.3, 0.0, 0.0, -math.inf, BODY, PARAMS) is None         # no bound
    assert clear_pass(math.nan, 0.0, 0.0, math.inf, BODY, PARAMS) is None     # non-finite
    assert clear_pass(0.3, 0.0, 0.5, REACH + 0.31, BODY, PARAMS).scale == 1.0
