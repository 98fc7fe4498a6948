"""ControlPipeline: watchdogs, bad inputs, body-frame output, speed bound, unicycle (no ROS)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.automaton import Mode, TickResult
from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.params import ControllerParams, profile
from hybrid_nav_ros.control.pipeline import (IDLE, POSE_ARRAY_ID_OFFSET, STOPPED, ControlPipeline,
                                             SafetyParams, merge_obstacles, ray_count_problem,
                                             world_to_body, yaw_from_quaternion)
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.errors import ParameterError
from hybrid_nav_ros.sim.closed_loop import segment_clearance
from hybrid_nav_ros.sim.unicycle_model import (UnicycleModel, arc_sagitta, body_obstacles,
                                               simulate_unicycle)
from hybrid_nav_ros.sim.worlds import load_world

PRM = ControllerParams()
#: What the lidar sees of PRM's disks: the physical radius b_o − ρ (REAL_WORLD R1).
PHYSICAL_R = PRM.obstacle_radius - PRM.inflation
BEAMS = 360
INC = 2.0 * math.pi / BEAMS


def _scan_ranges(pose, centres, radius, range_max=8.0):
    """Exact ranges of a 360-beam lidar at ``pose`` seeing disks of ``radius`` (+inf: no hit)."""
    x, y, yaw = pose
    ranges = np.full(BEAMS, math.inf)
    for k in range(BEAMS):
        d = np.array([math.cos(yaw + k * INC), math.sin(yaw + k * INC)])
        for c in centres:
            m = np.asarray(c) - (x, y)
            along = m @ d
            disc = along ** 2 - (m @ m - radius ** 2)
            if disc >= 0.0 and along - math.sqrt(disc) > 0.0:
                ranges[k] = min(ranges[k], along - math.sqrt(disc))
    ranges[ranges > range_max] = math.inf
    return ranges


def _scan(pipe, t, ranges, **kw):
    header = dict(angle_min=0.0, angle_increment=INC, range_min=0.05, range_max=8.0)
    header.update(kw)
    return pipe.on_scan(t, ranges, **header)


def _pose_array_pipe(**safety) -> ControlPipeline:
    """Pipeline fed by PoseArray obstacles, goal (3, 0), robot at the origin facing +x."""
    pipe = ControlPipeline(PRM, safety=SafetyParams(obstacle_source='obstacles', **safety))
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    pipe.on_obstacles(0.0, [])
    return pipe


def _assert_zero(cmd, needle):
    assert (cmd.vx, cmd.vy, cmd.wz, cmd.u) == (0.0, 0.0, 0.0, (0.0, 0.0))
    assert needle in cmd.stop_reason


def test_no_goal_and_no_odom_give_zero_with_reason():
    pipe = ControlPipeline(PRM)
    cmd = pipe.step(0.0)
    _assert_zero(cmd, 'no goal')
    assert cmd.mode == IDLE
    pipe.set_goal(3.0, 0.0)
    _assert_zero(pipe.step(0.0), 'no odometry received yet')


def test_free_space_moves_toward_goal_at_most_v_max():
    pipe = _pose_array_pipe()
    cmd = pipe.step(0.1)
    assert cmd.mode == Mode.GO_TO_GOAL.value and cmd.stop_reason == ''
    assert cmd.vx > 0.0 and abs(cmd.vy) < 1e-12 and cmd.wz == 0.0
    assert cmd.speed == pytest.approx(PRM.v_max)


def test_body_frame_rotation_yaw_90_degrees():
    pipe = _pose_array_pipe()
    pipe.on_odom(0.0, 0.0, 0.0, math.pi / 2)
    cmd = pipe.step(0.1)
    assert cmd.u[0] > 0.0 and cmd.u[1] == pytest.approx(0.0, abs=1e-12)
    assert cmd.vx == pytest.approx(0.0, abs=1e-12)
    assert cmd.vy == pytest.approx(-cmd.u[0])


def test_world_to_body_is_a_rotation_by_minus_yaw():
    for yaw in np.linspace(-3.0, 3.0, 7):
        b = world_to_body((math.cos(yaw), math.sin(yaw)), yaw)
        assert b == pytest.approx((1.0, 0.0))


def test_stale_odom_stops_and_fresh_odom_resumes():
    pipe = _pose_array_pipe(odom_timeout_s=0.5, obstacles_timeout_s=10.0)
    assert pipe.step(0.5).speed > 0.0
    _assert_zero(pipe.step(0.55), 'odometry stale')
    pipe.on_odom(0.6, 0.0, 0.0, 0.0)
    assert pipe.step(0.65).speed > 0.0


def test_clock_jumping_back_stops():
    pipe = _pose_array_pipe()
    pipe.on_odom(5.0, 0.0, 0.0, 0.0)
    _assert_zero(pipe.step(1.0), 'future')


@pytest.mark.parametrize('pose', [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0),
                                  (0.0, 0.0, math.nan)])
def test_non_finite_odom_rejected_last_good_kept(pose):
    pipe = _pose_array_pipe()
    pipe.on_odom(0.0, 1.0, 0.0, 0.0)
    assert 'finite' in pipe.on_odom(0.1, *pose)
    assert pipe.pose.value == (1.0, 0.0, 0.0) and pipe.pose.t == 0.0


def test_quaternion_yaw_and_invalid_quaternion():
    half = math.radians(30.0) / 2.0
    assert yaw_from_quaternion(0.0, 0.0, math.sin(half), math.cos(half)) == \
        pytest.approx(math.radians(30.0))
    assert math.isnan(yaw_from_quaternion(0.0, 0.0, 0.0, 0.0))
    assert math.isnan(yaw_from_quaternion(math.nan, 0.0, 0.0, 1.0))


def test_non_finite_goal_and_obstacles_rejected():
    pipe = _pose_array_pipe()
    assert 'finite' in pipe.set_goal(math.nan, 1.0)
    assert pipe.goal == (3.0, 0.0)
    assert 'finite' in pipe.on_obstacles(0.1, [[1.0, math.nan]])
    assert len(pipe.pose_array.value) == 0


def test_blocked_and_reached_stop_with_reason():
    pipe = _pose_array_pipe()
    pipe.on_obstacles(0.0, [[0.51, 0.0], [-0.51, 0.0]])
    cmd = pipe.step(0.1)
    _assert_zero(cmd, 'blocked')
    assert cmd.mode == Mode.BLOCKED.value and cmd.tick is not None
    pipe.on_obstacles(0.1, [])
    pipe.on_odom(0.1, 3.0, 0.01, 0.0)
    cmd = pipe.step(0.2)
    _assert_zero(cmd, 'goal reached')
    assert cmd.mode == Mode.REACHED.value


@pytest.mark.parametrize('u', [(math.nan, 0.0), (0.0, math.inf), (PRM.v_max, 0.01)])
def test_invalid_tick_output_never_moves(monkeypatch, u):
    pipe = _pose_array_pipe()
    monkeypatch.setattr(pipe.controller, 'tick', lambda x, obs, t: TickResult(
        u, Mode.GO_TO_GOAL, pipe.controller.state))
    cmd = pipe.step(0.1)
    _assert_zero(cmd, 'invalid command')
    assert cmd.mode == STOPPED


@settings(max_examples=150, deadline=None)
@given(pose=st.tuples(*[st.floats(-3.0, 3.0)] * 2, st.floats(-4.0, 4.0)),
       goal=st.tuples(*[st.floats(-3.0, 3.0)] * 2),
       centres=st.lists(st.tuples(*[st.floats(-3.0, 3.0)] * 2), max_size=4))
def test_command_is_always_finite_and_bounded(pose, goal, centres):
    pipe = ControlPipeline(PRM, safety=SafetyParams(obstacle_source='obstacles'))
    pipe.set_goal(*goal)
    pipe.on_odom(0.0, *pose)
    pipe.on_obstacles(0.0, centres)
    cmd = pipe.step(0.05)
    assert all(math.isfinite(v) for v in (cmd.vx, cmd.vy, cmd.wz, *cmd.u))
    assert cmd.speed <= PRM.v_max * (1.0 + 1e-9) and cmd.wz == 0.0


def test_live_v_max_change_scales_the_command():
    pipe = _pose_array_pipe()
    fast = pipe.step(0.1).speed
    pipe.set_params(PRM.replace(v_max=0.1))
    slow = pipe.step(0.2).speed
    assert fast == pytest.approx(0.3) and slow == pytest.approx(0.1)


def _placed_centre(odometry, scan_after: int, scan_stamp_ns, scan_pose):
    """Where one scan cast at ``scan_pose`` puts the disk at (1.5, 0.2), handled after the
    first ``scan_after`` of ``odometry`` ((stamp ns, pose) at 100 Hz)."""
    pipe = ControlPipeline(PRM)
    pipe.set_goal(4.0, 0.0)
    for k, (stamp, pose) in enumerate(odometry[:scan_after]):
        pipe.on_odom(0.01 * k, *pose, stamp_ns=stamp)
    ranges = _scan_ranges(scan_pose, [(1.5, 0.2)], PHYSICAL_R)
    assert _scan(pipe, 0.01 * scan_after, ranges, stamp_ns=scan_stamp_ns) is None
    return pipe.scan.value.centres[0]


def test_a_scan_is_placed_with_the_pose_at_its_stamp_whatever_odometry_came_first():
    # 0.3 m/s along x while turning 1 rad/s: odometry at 100 Hz, the scan cast at k = 2
    odometry = [(k * 10_000_000, (0.003 * k, 0.0, 0.01 * k)) for k in range(8)]
    stamp, pose = odometry[2]
    expected = _placed_centre(odometry, 3, stamp, pose)      # right after its odometry
    assert expected == pytest.approx((1.5, 0.2), abs=1e-6)
    for late in (4, 6, 8):                                    # behind 1, 3, 5 more messages
        assert _placed_centre(odometry, late, stamp, pose) == pytest.approx(expected,
                                                                            abs=1e-9)
    between = (stamp + 5_000_000, (0.0075, 0.0, 0.025))       # cast between two messages
    assert _placed_centre(odometry, 6, *between) == pytest.approx((1.5, 0.2), abs=1e-6)
    ahead = odometry[4]                                       # handled before its odometry
    assert _placed_centre(odometry, 4, *ahead) == pytest.approx((1.5, 0.2), abs=1e-6)
    # without a stamp the latest pose places it: 5 messages late is 15 mm and 0.05 rad off
    off = _placed_centre(odometry, 8, None, pose)
    assert math.dist(off, expected) > 0.05


def test_scan_obstacle_is_tracked_with_stable_id_and_goes_stale():
    pipe = ControlPipeline(PRM, safety=SafetyParams(scan_timeout_s=0.5))
    pipe.set_goal(4.0, 0.0)
    pose = (0.0, 0.0, 0.3)
    pipe.on_odom(0.0, *pose)
    ranges = _scan_ranges(pose, [(1.5, 0.2)], PHYSICAL_R)
    assert _scan(pipe, 0.0, ranges) is None
    assert _scan(pipe, 0.1, ranges) is None
    obstacles = pipe.scan.value
    assert obstacles.ids == (0,)
    assert obstacles.centres[0] == pytest.approx((1.5, 0.2), abs=1e-6)
    pipe.on_odom(0.6, *pose)
    assert pipe.step(0.6).speed > 0.0
    _assert_zero(pipe.step(0.65), 'scan stale')


@pytest.mark.parametrize('ranges, header, needle', [
    (np.full(BEAMS, math.nan), {}, 'sensor failure'),
    (np.zeros(0), {}, 'empty scan'),
    (np.full(10, math.inf), {'angle_max': 2.0 * math.pi - INC}, 'rays do not fit'),
    (np.full(BEAMS, 5.0), {'angle_increment': 0.0}, 'malformed scan'),
    (np.full(BEAMS, 5.0), {'range_min': math.nan}, 'malformed scan'),
])
def test_bad_scans_stop_until_a_good_scan(ranges, header, needle):
    pipe = ControlPipeline(PRM)
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    assert _scan(pipe, 0.0, np.full(BEAMS, math.inf)) is None
    assert pipe.step(0.0).speed > 0.0
    assert needle in _scan(pipe, 0.05, ranges, **header)
    _assert_zero(pipe.step(0.1), needle)
    assert _scan(pipe, 0.15, np.full(BEAMS, math.inf), angle_max=2.0 * math.pi - INC) is None
    assert pipe.step(0.2).speed > 0.0


def test_scan_without_odometry_is_ignored():
    pipe = ControlPipeline(PRM)
    assert 'no odometry' in _scan(pipe, 0.0, np.full(BEAMS, math.inf))
    assert pipe.scan is None


def test_ray_count_accepts_both_conventions_only():
    span_max = 2.0 * math.pi - INC
    for rays in (BEAMS - 1, BEAMS, BEAMS + 1):
        assert ray_count_problem(rays, 0.0, span_max, INC) == ''
    assert ray_count_problem(BEAMS // 2, 0.0, span_max, INC)
    assert ray_count_problem(BEAMS, 0.0, span_max, -INC)          # sign mismatch
    assert ray_count_problem(1, 0.0, 0.0, INC) == ''


def test_both_sources_need_both_and_merge_without_duplicates():
    pipe = ControlPipeline(PRM, safety=SafetyParams(obstacle_source='both'))
    pipe.set_goal(4.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    _scan(pipe, 0.0, _scan_ranges((0.0, 0.0, 0.0), [(2.0, 0.0), (0.0, 2.5)], PHYSICAL_R))
    _assert_zero(pipe.step(0.0), 'no obstacles received yet')
    pipe.on_obstacles(0.0, [[2.01, 0.0]])
    merged = pipe._obstacles()
    scan_id = next(i for i, c in zip(pipe.scan.value.ids, pipe.scan.value.centres) if c[1] > 1)
    assert merged.ids == (POSE_ARRAY_ID_OFFSET, scan_id)
    assert merged.centres[1] == pytest.approx((0.0, 2.5), abs=1e-6)
    assert pipe.step(0.05).speed > 0.0


def test_merge_keeps_everything_when_nothing_is_known():
    scanned = Obstacles.from_points([(1.0, 1.0)], 0.5, [7])
    merged = merge_obstacles(Obstacles(), scanned, 0.25)
    assert merged.ids == (7,) and merged.radii.tolist() == [0.5]


def test_safety_params_validate_source_and_ranges():
    with pytest.raises(ParameterError, match='obstacle_source'):
        SafetyParams(obstacle_source='lidar')
    with pytest.raises(ParameterError, match='odom_timeout_s'):
        SafetyParams(odom_timeout_s=-1.0)


def test_state_and_overlay_while_avoiding():
    pipe = _pose_array_pipe()
    pipe.on_obstacles(0.0, [[1.0, 0.05]])
    cmd = pipe.step(0.1)
    assert cmd.mode == Mode.AVOIDING.value
    state = json.loads(json.dumps(pipe.state_dict(0.1)))
    assert state['p'] == 1 and state['ell'] == pytest.approx([1.0, 0.05])
    assert state['last_event']['kind'] == 'D1a' and state['mode'] == 'AVOIDING'
    overlay = pipe.overlay()
    assert overlay.detection_radius == pytest.approx(PRM.obstacle_radius + PRM.c0)
    assert overlay.wedge.shape[1] == 2 and overlay.ell == (1.0, 0.05)
    assert overlay.u == cmd.u


def test_state_reports_the_ticks_potential_and_none_without_a_tick():
    pipe = _pose_array_pipe()
    cmd = pipe.step(0.1)
    state = json.loads(json.dumps(pipe.state_dict(0.1)))
    # no obstacle: V_q = V_o = |x - x_t|^2 / 2 at the origin with the goal (3, 0)
    assert state['potential'] == pytest.approx(cmd.tick.potential) == pytest.approx(4.5)
    pipe.on_odom(0.2, math.nan, 0.0, 0.0)
    assert pipe.step(5.0).tick is None                      # stale odometry: no tick
    assert pipe.state_dict(5.0)['potential'] is None


# -- differential drive (controller.md §7)
# ---------------------------------------------------------
TB_PRM = profile('turtlebot')
TB = UnicycleParams()
HEADING = dataclasses.replace(TB, mapping='heading')


def _unicycle_pipe(robot=TB, yaw=0.0, centres=()) -> ControlPipeline:
    """Turtlebot pipeline fed by PoseArray obstacles, goal (3, 0), axle at the origin."""
    pipe = ControlPipeline(TB_PRM, safety=SafetyParams(obstacle_source='obstacles'),
                           robot=robot)
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, yaw)
    pipe.on_obstacles(0.0, list(centres))
    return pipe


def _point_velocity(cmd, yaw, lookahead):
    """ṗ = R(θ)·diag(1, l)·(v, ω) (controller.md §7a), l = lookahead."""
    return np.array([math.cos(yaw) * cmd.vx - math.sin(yaw) * lookahead * cmd.wz,
                     math.sin(yaw) * cmd.vx + math.cos(yaw) * lookahead * cmd.wz])


def test_unicycle_command_has_only_v_and_omega_and_is_exact_unsaturated():
    unsaturated = dataclasses.replace(TB, lookahead_m=0.15)
    for yaw in np.linspace(-3.0, 3.0, 13):
        pipe = _unicycle_pipe(robot=unsaturated, yaw=yaw)
        cmd = pipe.step(0.05)
        assert cmd.mode == Mode.GO_TO_GOAL.value and cmd.vy == 0.0
        # |u| = 0.28 <= v_max 0.31 and 0.28/l = 1.87 <= omega_max 1.9: no scaling, ṗ = u.
        assert np.hypot(*cmd.u) == pytest.approx(TB_PRM.v_max)
        assert _point_velocity(cmd, yaw, 0.15) == pytest.approx(cmd.u, abs=1e-12)


def test_unicycle_ticks_at_the_lookahead_point_on_grown_disks():
    pipe = _unicycle_pipe(yaw=math.pi / 2)
    assert pipe.control_point() == pytest.approx((0.0, TB.lookahead_m))
    cmd = pipe.step(0.05)
    u_dir = np.array((3.0, -TB.lookahead_m)) / math.hypot(3.0, TB.lookahead_m)
    assert np.array(cmd.u) / np.hypot(*cmd.u) == pytest.approx(u_dir)   # from p, not the axle
    assert pipe.control_params.obstacle_radius == pytest.approx(
        TB_PRM.obstacle_radius + TB.lookahead_m)
    assert pipe.params == TB_PRM


def test_unicycle_detects_the_grown_disk_and_perception_keeps_b_o():
    # Centre at distance b_o + c0 + l/2 from p: outside the holonomic detection disk,
    # inside the grown one (b_o + l + c0).
    gap = TB_PRM.obstacle_radius + TB_PRM.c0 + TB.lookahead_m / 2
    centre = (TB.lookahead_m + gap, 0.0)
    unicycle = _unicycle_pipe(centres=[centre])
    assert unicycle.step(0.05).mode == Mode.AVOIDING.value
    assert unicycle.pose_array.value.radii.tolist() == [TB_PRM.obstacle_radius]
    assert unicycle.controller.state.ell_radius == pytest.approx(
        TB_PRM.obstacle_radius + TB.lookahead_m)
    overlay = unicycle.overlay()
    assert overlay.robot == pytest.approx((TB.lookahead_m, 0.0))
    assert overlay.detection_radius == pytest.approx(
        TB_PRM.obstacle_radius + TB.lookahead_m + TB_PRM.c0)
    point_mass = ControlPipeline(TB_PRM, safety=SafetyParams(obstacle_source='obstacles'))
    point_mass.set_goal(3.0, 0.0)
    point_mass.on_odom(0.0, TB.lookahead_m, 0.0, 0.0)
    point_mass.on_obstacles(0.0, [centre])
    assert point_mass.step(0.05).mode == Mode.GO_TO_GOAL.value


def test_unicycle_state_reports_point_and_twist_point_mass_state_unchanged():
    pipe = _unicycle_pipe(yaw=0.4)
    cmd = pipe.step(0.05)
    state = json.loads(json.dumps(pipe.state_dict(0.05)))
    assert state['point'] == pytest.approx(list(pipe.control_point()))
    assert state['twist'] == pytest.approx([cmd.vx, cmd.wz])
    assert 'point' not in _pose_array_pipe().state_dict(0.0)


@settings(max_examples=150, deadline=None)
@given(pose=st.tuples(*[st.floats(-3.0, 3.0)] * 2, st.floats(-4.0, 4.0)),
       goal=st.tuples(*[st.floats(-3.0, 3.0)] * 2),
       centres=st.lists(st.tuples(*[st.floats(-3.0, 3.0)] * 2), max_size=4),
       v_max=st.floats(0.05, 0.5), omega_max=st.floats(0.2, 3.0),
       mapping=st.sampled_from(('lookahead', 'heading')), reverse=st.booleans())
def test_unicycle_command_is_finite_within_limits_and_keeps_direction(
        pose, goal, centres, v_max, omega_max, mapping, reverse):
    robot = UnicycleParams(mapping=mapping, v_max=v_max, omega_max=omega_max,
                           allow_reverse=reverse)
    pipe = ControlPipeline(TB_PRM, safety=SafetyParams(obstacle_source='obstacles'),
                           robot=robot)
    pipe.set_goal(*goal)
    pipe.on_odom(0.0, *pose)
    pipe.on_obstacles(0.0, centres)
    cmd = pipe.step(0.05)
    assert all(math.isfinite(v) for v in (cmd.vx, cmd.vy, cmd.wz, *cmd.u)) and cmd.vy == 0.0
    assert abs(cmd.vx) <= v_max * (1 + 1e-9) and abs(cmd.wz) <= omega_max * (1 + 1e-9)
    # the final approach (mode APPROACH) drives base_link, not p: ṗ = s·u holds before it
    if mapping == 'lookahead' and reverse and cmd.speed > 0.0 and cmd.mode != 'APPROACH':
        pdot = _point_velocity(cmd, pose[2], robot.lookahead_m)        # ṗ = s·u, 0 < s <= 1
        assert abs(pdot[0] * cmd.u[1] - pdot[1] * cmd.u[0]) <= 1e-9 * np.hypot(*cmd.u)
        assert pdot @ cmd.u > 0.0 and np.hypot(*pdot) <= np.hypot(*cmd.u) * (1 + 1e-9)


def test_unicycle_saturation_slows_p_along_u():
    pipe = _unicycle_pipe(robot=dataclasses.replace(TB, omega_max=0.5), yaw=math.pi / 2)
    cmd = pipe.step(0.05)
    assert abs(cmd.wz) == pytest.approx(0.5)                          # turn limit binds
    pdot = _point_velocity(cmd, math.pi / 2, TB.lookahead_m)
    assert pdot / np.hypot(*pdot) == pytest.approx(np.array(cmd.u) / np.hypot(*cmd.u))


def test_heading_mapping_steers_the_axle_without_inflation():
    pipe = _unicycle_pipe(robot=HEADING, yaw=math.pi / 2)
    assert pipe.control_point() == (0.0, 0.0) and pipe.control_params == TB_PRM
    cmd = pipe.step(0.05)
    assert cmd.u == pytest.approx((TB_PRM.v_max, 0.0))
    assert cmd.vx >= 0.0 and cmd.wz < 0.0 and cmd.vy == 0.0           # turns right toward u


def test_no_reverse_unicycle_never_backs_up():
    pipe = _unicycle_pipe(robot=dataclasses.replace(TB, allow_reverse=False), yaw=math.pi)
    cmd = pipe.step(0.05)
    assert cmd.vx == 0.0 and abs(cmd.wz) > 0.0
    assert _unicycle_pipe(yaw=math.pi).step(0.05).vx < 0.0             # reverse allowed


def test_unicycle_live_limits_and_fixed_offset():
    pipe = _unicycle_pipe()
    assert pipe.step(0.05).vx == pytest.approx(TB_PRM.v_max)
    pipe.set_robot(dataclasses.replace(TB, v_max=0.1))
    assert pipe.step(0.1).vx == pytest.approx(0.1)
    with pytest.raises(ParameterError, match='robot'):
        pipe.set_robot(dataclasses.replace(TB, lookahead_m=0.2))
    with pytest.raises(ParameterError, match='robot'):
        ControlPipeline(TB_PRM).set_robot(TB)
    pipe.set_params(TB_PRM.replace(v_max=0.2))
    assert pipe.control_params.v_max == 0.2
    assert pipe.controller.params.obstacle_radius == pytest.approx(
        TB_PRM.obstacle_radius + TB.lookahead_m)


def test_infeasible_inflation_names_c0():
    tight = TB_PRM.replace(c0=0.25)                  # feasible for b_o, not for b_o + l = 0.73
    with pytest.raises(ParameterError, match="'c0'.*look-ahead"):
        ControlPipeline(tight, robot=dataclasses.replace(TB, lookahead_m=0.3))
    assert ControlPipeline(tight, robot=HEADING).control_params == tight


@pytest.mark.parametrize('u', [(math.nan, 0.0), (TB_PRM.v_max, 0.01)])
def test_invalid_tick_output_never_turns(monkeypatch, u):
    pipe = _unicycle_pipe()
    monkeypatch.setattr(pipe.controller, 'tick', lambda x, obs, t: TickResult(
        u, Mode.GO_TO_GOAL, pipe.controller.state))
    _assert_zero(pipe.step(0.05), 'invalid command')


@pytest.mark.parametrize('name', ['turtlebot_1_single', 'turtlebot_3_four_down',
                                  'turtlebot_4_reduction'])
@pytest.mark.parametrize('mapping', ['lookahead', 'heading'])
def test_pipeline_closed_loop_equals_the_offline_unicycle_run(name, mapping):
    """The node's path (PoseArray centres, pipeline, (v, ω)) drives the model exactly as
    simulate_unicycle does; these worlds have one b_o for every disk, as a PoseArray does."""
    world = load_world(name)
    robot = dataclasses.replace(TB, mapping=mapping)
    reference = simulate_unicycle(world, robot)
    pipe = ControlPipeline(world.params, safety=SafetyParams(obstacle_source='obstacles'),
                           robot=robot)
    pipe.set_goal(*world.target)
    body = body_obstacles(world.obstacles, robot)
    theta0 = math.atan2(world.target[1] - world.start[1], world.target[0] - world.start[0])
    model = UnicycleModel(robot, (*world.start, theta0))
    dt, clearance = world.params.dt, math.inf
    for k in range(len(reference.trajectory.t)):
        t = k * dt
        pipe.on_odom(t, *model.pose)
        pipe.on_obstacles(t, world.obstacles.centres)
        cmd = pipe.step(t)
        if cmd.stop_reason:
            break
        before = model.pose
        model.step(cmd.vx, cmd.wz, dt)
        clearance = min(clearance, segment_clearance(before[:2], model.pose[:2], body)
                        - arc_sagitta(model.v, model.omega, dt))
    assert cmd.mode == Mode.REACHED.value and reference.reached
    assert t == pytest.approx(reference.time_s)
    assert clearance == pytest.approx(reference.min_clearance_m, abs=1e-9)
    assert clearance > (robot.safety_margin_m if mapping == 'lookahead' else 0.0)
