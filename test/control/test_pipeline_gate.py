"""The pipeline's R5 stages: the collision gate as the last stage, moving tracks grown by τ·|v|,
and what ``~/state`` and the overlay report of capsules, the stored ℓ and the gate."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hybrid_nav_ros.control.gate import GateParams, gate_command
from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.moving import MovingParams, inflate_moving, moves, return_velocities
from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.control.pipeline import (Command, ControlPipeline, SafetyParams,
                                             check_gate_margin, default_gate)
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.errors import ParameterError

PARAMS = profile('robot')
INC = 2.0 * math.pi / 360
RANGE_MIN, RANGE_MAX = 0.05, 8.0


def ranges_with(returns: dict[int, float]) -> np.ndarray:
    """A 360-beam scan with no return except ``{beam: range}``."""
    ranges = np.full(360, math.inf)
    for beam, r in returns.items():
        ranges[beam] = r
    return ranges


def scan(pipe: ControlPipeline, t: float, ranges: np.ndarray) -> str | None:
    return pipe.on_scan(t, ranges, 0.0, INC, RANGE_MIN, RANGE_MAX)


def moving_pipe(**kwargs) -> ControlPipeline:
    pipe = ControlPipeline(PARAMS, **kwargs)
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    return pipe


# two returns 0.3 m ahead: too few for an obstacle (min_cluster_points = 3), seen by the gate
SPECK = {0: 0.3, 1: 0.3}


def test_a_return_the_perception_ignores_scales_the_command_and_is_counted():
    pipe = moving_pipe()
    assert scan(pipe, 0.0, ranges_with(SPECK)) is None
    assert len(pipe.scan.value) == 0                     # not an obstacle for the hybrid law
    cmd = pipe.step(0.0)
    reach = PARAMS.robot_radius + pipe.gate_params.stop_margin_m
    sigma = 0.3 * math.cos(INC / 2) - math.sqrt(reach ** 2 - (0.3 * math.sin(INC / 2)) ** 2)
    assert cmd.mode == 'GO_TO_GOAL' and cmd.stop_reason == ''
    assert cmd.gate_scale == pytest.approx(sigma / (PARAMS.v_max * 1.0), rel=0.05)
    assert cmd.vx == pytest.approx(PARAMS.v_max * cmd.gate_scale) and cmd.gate_reason
    assert pipe.gate_interventions == 1
    gate = pipe.state_dict(0.0)['gate']
    assert gate['interventions'] == 1 and gate['reason'] == cmd.gate_reason
    assert gate['scale'] == cmd.gate_scale and gate['points'] == 2


def test_free_scan_passes_and_a_disabled_gate_passes_everything():
    pipe = moving_pipe()
    scan(pipe, 0.0, ranges_with({180: 2.0, 181: 2.0}))           # behind the robot
    cmd = pipe.step(0.0)
    assert (cmd.vx, cmd.gate_scale, cmd.gate_reason) == (PARAMS.v_max, 1.0, '')
    off = moving_pipe(gate=dataclasses.replace(default_gate(PARAMS), enabled=False))
    scan(off, 0.0, ranges_with(SPECK))
    assert off.step(0.0).vx == pytest.approx(PARAMS.v_max) and off.gate_interventions == 0


def test_the_gate_points_follow_the_robot_between_scans():
    """Kept in odom: a robot that moved 0.05 m toward the return sees it 0.05 m nearer."""
    pipe = moving_pipe()
    scan(pipe, 0.0, ranges_with(SPECK))
    first = pipe.step(0.0).gate_scale
    pipe.on_odom(0.05, 0.05, 0.0, 0.0)
    np.testing.assert_allclose(pipe.gate_points_in_base()[:, 0].min(),
                               0.25 * math.cos(INC), atol=0.01)
    assert pipe.step(0.05).gate_scale < first


def test_inside_the_stop_margin_translation_stops_with_the_gate_reason():
    pipe = moving_pipe()
    scan(pipe, 0.0, ranges_with({0: 0.2, 1: 0.2}))
    cmd = pipe.step(0.0)
    assert (cmd.vx, cmd.vy, cmd.wz) == (0.0, 0.0, 0.0)
    assert cmd.mode == 'GO_TO_GOAL' and cmd.stop_reason.startswith('collision gate:')


def test_unicycle_commands_are_gated_on_their_arc():
    robot = UnicycleParams()
    tb = profile('turtlebot')
    pipe = ControlPipeline(tb, robot=robot)
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    scan(pipe, 0.0, ranges_with({0: 0.45, 359: 0.45}))
    cmd = pipe.step(0.0)
    assert cmd.vy == 0.0 and 0.0 < cmd.gate_scale < 1.0
    assert 0.0 < cmd.vx <= cmd.gate_scale * robot.v_max + 1e-12      # v and ω scaled together


def test_with_pose_array_obstacles_only_the_gate_has_no_points_and_passes():
    pipe = moving_pipe(safety=SafetyParams(obstacle_source='obstacles'))
    pipe.on_obstacles(0.0, [])
    cmd = pipe.step(0.0)
    assert cmd.vx == pytest.approx(PARAMS.v_max) and cmd.gate_reason == ''
    assert pipe.state_dict(0.0)['gate']['points'] == 0


def test_stop_margin_above_the_controller_margin_is_rejected_at_start_and_live():
    too_wide = GateParams(stop_margin_m=PARAMS.safety_margin + 0.01)
    with pytest.raises(ParameterError, match='gate.stop_margin_m.*safety_margin'):
        ControlPipeline(PARAMS, gate=too_wide)
    pipe = ControlPipeline(PARAMS)
    with pytest.raises(ParameterError, match='gate.stop_margin_m'):
        pipe.set_gate(too_wide)
    assert pipe.gate_params == default_gate(PARAMS)
    with pytest.raises(ParameterError, match='gate.stop_margin_m'):
        pipe.set_params(PARAMS.replace(safety_margin=0.0))
    paper = profile('paper')
    assert default_gate(paper).stop_margin_m == 0.0
    check_gate_margin(default_gate(paper), paper)


# -- moving tracks --------------------------------------------------------------------------
def test_moving_disks_grow_by_tau_v_up_to_the_cap_and_walls_do_not():
    obstacles = Obstacles(np.zeros((4, 2)) + [[0, 0], [2, 0], [4, 0], [6, 0]],
                          [0.4, 0.4, 0.4, 0.23], (3, 5, 7, 9),
                          [[0, 0], [0, 0], [0, 0], [1.0, 0.0]])
    velocities = np.array([[0.2, 0.0], [0.0, 0.5], [0.05, 0.0], [0.5, 0.0]])
    params = MovingParams(inflation_s=0.5, max_inflation_m=0.15, min_speed_mps=0.1)
    grown = inflate_moving(obstacles, velocities, params)
    np.testing.assert_allclose(grown.radii, [0.5, 0.55, 0.4, 0.23])
    assert grown.ids == obstacles.ids
    np.testing.assert_array_equal(grown.centres, obstacles.centres)
    assert inflate_moving(obstacles, velocities, MovingParams(inflation_s=0.0)) is obstacles


def test_only_disks_at_or_above_the_speed_floor_move_and_a_moving_wall_grows_nothing():
    half_axes = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    velocities = np.array([[0.1, 0.0], [math.nan, 0.0], [0.06, 0.06], [0.5, 0.0]])
    assert _moving(velocities, half_axes, 0.1) == [0]          # NaN, 0.085 m/s, a wall: no
    wall_only = Obstacles(np.array([[2.0, 0.0], [0.0, 3.0]]), np.array([0.3, 0.23]), (1, 2),
                          np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert inflate_moving(wall_only, np.array([[0.0, 0.0], [0.5, 0.0]]),
                          MovingParams()) is wall_only


def _moving(velocities, half_axes, min_speed) -> list[int]:
    """The rows of the tracks that move, by the rule of moving.moves."""
    return [k for k, (v, h) in enumerate(zip(velocities, half_axes)) if moves(*v, *h, min_speed)]


def test_the_tracks_grown_are_the_moving_disks():
    """inflate_moving grows exactly the tracks that move, each by min(tau*|v|, cap)."""
    rng = np.random.default_rng(3)
    params = MovingParams()
    for _ in range(200):
        n = int(rng.integers(1, 8))
        half_axes = rng.uniform(-1, 1, (n, 2)) * (rng.random((n, 1)) < 0.3)
        velocities = rng.normal(0.0, 0.15, (n, 2))
        obstacles = Obstacles(rng.uniform(-3, 3, (n, 2)), rng.uniform(0.2, 0.5, n),
                              tuple(range(n)), half_axes)
        moving = _moving(velocities, half_axes, params.min_speed_mps)
        speed = np.hypot(velocities[:, 0], velocities[:, 1])
        expected = obstacles.radii.copy()
        expected[moving] += np.minimum(params.inflation_s * speed[moving],
                                       params.max_inflation_m)
        grown = inflate_moving(obstacles, velocities, params)
        np.testing.assert_allclose(grown.radii, expected, rtol=0.0, atol=1e-15)
        assert (grown is obstacles) == (not moving)


def test_each_return_takes_the_velocity_of_the_moving_disk_it_lies_in():
    """return_velocities: a return inside a moving disk track carries its velocity (a later
    track wins where two overlap), returns elsewhere, in a static disk or on a moving wall's
    track carry zero, and the flag says whether any return moves."""
    centres = np.array([[1.0, 0.0], [1.3, 0.0], [3.0, 0.0], [0.0, 2.0]])
    radii = np.array([0.4, 0.4, 0.4, 0.3])
    half_axes = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    velocities = np.array([[0.5, 0.0], [0.0, 0.4], [0.05, 0.0], [0.5, 0.0]])
    points = np.array([[0.7, 0.0], [1.15, 0.0], [3.0, 0.1], [0.0, 2.1], [5.0, 5.0]])
    out, moving = return_velocities(points, centres, radii, half_axes, velocities, 0.1)
    np.testing.assert_array_equal(out, [[0.5, 0.0], [0.0, 0.4], [0, 0], [0, 0], [0, 0]])
    assert moving
    out, moving = return_velocities(points, centres, radii, half_axes, velocities, 1.0)
    assert not moving and not out.any()


def test_moving_parameters_are_range_checked():
    with pytest.raises(ParameterError, match='inflation_s'):
        MovingParams(inflation_s=-1.0)
    with pytest.raises(ParameterError, match='max_inflation_m'):
        MovingParams(max_inflation_m=2.0)


def disk_ranges(centre: tuple[float, float], radius: float) -> np.ndarray:
    """Exact returns of a physical disk seen from the origin."""
    ranges = np.full(360, math.inf)
    m = np.asarray(centre)
    for k in range(360):
        d = np.array([math.cos(k * INC), math.sin(k * INC)])
        disc = (m @ d) ** 2 - (m @ m - radius ** 2)
        if disc >= 0.0 and m @ d > 0.0:
            ranges[k] = m @ d - math.sqrt(disc)
    return ranges


def test_a_tracked_moving_disk_reaches_the_automaton_grown_and_state_lists_capsules():
    pipe = ControlPipeline(PARAMS, moving=MovingParams(inflation_s=0.5, max_inflation_m=0.3))
    pipe.set_goal(3.0, 0.0)
    rho = PARAMS.inflation
    for k in range(30):                                    # 0.3 m/s across, 10 Hz scans
        t = 0.1 * k
        pipe.on_odom(t, 0.0, 0.0, 0.0)
        assert scan(pipe, t, disk_ranges((1.5, -1.0 + 0.3 * t), 0.25)) is None
    cmd = pipe.step(t)
    state = pipe.state_dict(t)
    (person,) = state['obstacles']
    assert set(person) == {'id', 'centre', 'half_axis', 'radius', 'velocity'}
    assert person['velocity'][1] == pytest.approx(0.3, abs=0.05)
    assert person['half_axis'] == [0.0, 0.0]
    perceived = float(pipe.scan.value.radii[0])
    assert person['radius'] == pytest.approx(perceived + 0.5 * math.hypot(*person['velocity']))
    assert perceived == pytest.approx(0.25 + rho, abs=0.03)
    assert {'ell_half_axis', 'ell_radius'} <= set(state) and cmd.mode


def test_the_gate_sees_a_crossing_person_move_and_yields_where_it_would_have_stopped():
    """The returns on a moving track carry its velocity into the gate (G4), rotated into
    base_link; a person walking at the robot from ahead makes the unicycle back off (G5)."""
    robot = UnicycleParams()
    pipe = ControlPipeline(PARAMS, robot=robot)
    pipe.set_goal(3.0, 0.0)
    yaw = 0.5
    for k in range(12):                                    # walking at -0.4 m/s along odom x
        t = 0.1 * k
        pipe.on_odom(t, 0.0, 0.0, yaw)
        centre = (1.2 - 0.4 * t, 0.0)
        local = (math.cos(yaw) * centre[0], -math.sin(yaw) * centre[0])    # in base_link
        assert scan(pipe, t, disk_ranges(local, 0.25)) is None
    moving = np.abs(pipe.gate_velocities).sum(axis=1) > 0.0
    assert moving.all() and len(moving) >= 3
    np.testing.assert_allclose(pipe.gate_velocities[:, 0], -0.4, atol=0.08)
    np.testing.assert_allclose(pipe.gate_velocities_in_base(),
                               np.outer(pipe.gate_velocities[:, 0], [math.cos(yaw),
                                                                     -math.sin(yaw)]),
                               atol=1e-12)
    # the person's front is now ~0.5 m from the body centre: forward is unsafe, so is stopping
    gate = dataclasses.replace(pipe.gate_params, sweep_step_m=0.0)
    ahead = pipe.gate_points_in_base()
    assert not gate_command(0.2, 0.0, 0.0, ahead, PARAMS.robot_radius, gate, True).intervened
    cmd = pipe._gated(Command(0.2, 0.0, 0.0, (0.2, 0.0), 'GO_TO_GOAL', None, ''))
    assert cmd.vx < 0.0 and cmd.wz == 0.0 and 'yielding' in cmd.gate_reason
    assert pipe.gate_interventions == 1


def test_overlay_wedge_is_the_stored_capsule_boundary_and_carries_obstacles():
    pipe = ControlPipeline(PARAMS)
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    scan(pipe, 0.0, disk_ranges((1.0, 0.1), 0.27))
    pipe.step(0.0)
    overlay = pipe.overlay()
    stored = pipe.controller.stored_wedge
    assert stored is not None and overlay.ell is not None
    st = pipe.controller.state
    np.testing.assert_allclose(overlay.wedge, stored.boundary(
        st.q, arm_length=2.0 * (st.ell_radius + PARAMS.c0)))
    assert len(overlay.obstacles) == 1 and overlay.velocities.shape == (1, 2)


def test_returns_in_odom_are_the_base_link_returns_placed_with_the_pose():
    from hybrid_nav_ros.perception.scan import ScanParams, extract_obstacles
    mount = ScanParams(laser_x_m=0.1, laser_y_m=-0.05, laser_yaw_rad=0.3)
    ranges = np.random.default_rng(1).uniform(0.2, 3.0, 90)
    ranges[::7] = math.nan
    ranges[3] = -math.inf

    def returns(pose):
        return extract_obstacles(ranges, -1.0, 0.02, 0.12, 3.5, pose, mount,
                                 inflation=0.2).returns

    base = returns((0.0, 0.0, 0.0))       # beam 3 (-inf) is the third return (beam 0 is NaN)
    assert len(base) == 90 - 13 and np.hypot(*base[2] - [0.1, -0.05]) == pytest.approx(0.12)
    x, y, yaw = 1.0, -2.0, 2.5
    c, s = math.cos(yaw), math.sin(yaw)
    odom = returns((x, y, yaw))
    np.testing.assert_allclose(odom, np.column_stack((x + c * base[:, 0] - s * base[:, 1],
                                                      y + s * base[:, 0] + c * base[:, 1])))


@pytest.mark.parametrize('half_axis', [(0.0, 0.0), (0.8, 0.3)])
def test_capsule_outline_lies_at_the_radius_from_the_segment_and_closes(half_axis):
    from hybrid_nav_ros.control.geometry import capsule_outline, segment_distances
    centre, radius = np.array([1.0, -2.0]), 0.3
    ring = capsule_outline(centre, half_axis, radius)
    h = np.asarray(half_axis)
    d = [segment_distances(p, (centre - h)[None, :], (centre + h)[None, :])[0] for p in ring]
    np.testing.assert_allclose(d, radius, atol=1e-9)
    np.testing.assert_array_equal(ring[0], ring[-1])
