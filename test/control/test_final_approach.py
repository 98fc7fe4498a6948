"""Final approach of the unicycle: base_link onto the goal, then (optionally) its yaw (no ROS)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hybrid_nav_ros.control.final_approach import FinalApproach, approach_command
from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.control.pipeline import ControlPipeline, SafetyParams
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams, wrap_angle
from hybrid_nav_ros.sim.unicycle_model import UnicycleModel

TB = UnicycleParams()
TOL = 0.05
DT = 0.05


def _drive(params: UnicycleParams, pose, goal, goal_yaw=None, steps=400):
    """Apply the approach law to the model until it reports reached; poses and commands."""
    model = UnicycleModel(params, pose)
    poses, commands = [model.pose], []
    for _ in range(steps):
        cmd = approach_command(model.pose, goal, goal_yaw, TOL, params)
        commands.append(cmd)
        if cmd.reached:
            break
        poses.append(model.step(cmd.v, cmd.omega, DT))
    return poses, commands


@pytest.mark.parametrize('pose', [(-0.2, 0.0, 0.0), (-0.1, 0.12, -0.6), (0.15, 0.1, 0.0),
                                  (0.0, -0.2, math.pi)])
@pytest.mark.parametrize('reverse', [True, False])
def test_approach_ends_within_tolerance_and_never_moves_away(pose, reverse) -> None:
    params = dataclasses.replace(TB, allow_reverse=reverse)
    poses, commands = _drive(params, pose, (0.0, 0.0))
    assert commands[-1].reached
    distances = [math.hypot(x, y) for x, y, _ in poses]
    assert distances[-1] <= TOL
    assert all(b <= a + 1e-3 for a, b in zip(distances, distances[1:]))   # d' = -v cos e <= 0
    assert all(abs(c.v) <= params.v_max and abs(c.omega) <= params.omega_max for c in commands)
    if not reverse:
        assert min(c.v for c in commands) >= 0.0


def test_yaw_alignment_turns_on_the_spot_only_when_asked() -> None:
    aligned = dataclasses.replace(TB, align_goal_yaw=True)
    poses, commands = _drive(aligned, (-0.1, 0.0, 0.0), (0.0, 0.0), goal_yaw=2.0)
    assert commands[-1].reached
    assert abs(wrap_angle(poses[-1][2] - 2.0)) <= aligned.yaw_tolerance_rad
    turning = [c for c in commands if not c.reached and c.v == 0.0]
    assert turning and all(c.omega > 0.0 for c in turning)
    ignored = approach_command((0.0, 0.0, 0.0), (0.0, 0.0), 2.0, TOL, TB)
    assert ignored.reached and (ignored.v, ignored.omega) == (0.0, 0.0)


def test_latch_starts_at_the_points_reached_and_leaves_when_pushed_away() -> None:
    latch = FinalApproach(TB, TOL)
    goal = (0.0, 0.0)
    assert latch.command((-0.2, 0.0, 0.0), goal, None, point_reached=False) is None
    assert latch.command((-0.2, 0.0, 0.0), goal, None, point_reached=True).v > 0.0
    assert latch.active       # the point left the goal region: still approaching
    assert latch.command((-0.15, 0.0, 0.0), goal, None, point_reached=False) is not None
    far = -(TB.lookahead_m + 2 * TOL + 0.01)
    assert latch.command((far, 0.0, 0.0), goal, None, point_reached=False) is None
    assert not latch.active
    off = FinalApproach(dataclasses.replace(TB, final_approach=False), TOL)
    assert off.command((-0.2, 0.0, 0.0), goal, None, point_reached=True) is None


def test_pipeline_drives_base_link_onto_the_goal_and_turns_to_its_yaw() -> None:
    prm = profile('turtlebot')
    robot = dataclasses.replace(TB, align_goal_yaw=True)
    pipe = ControlPipeline(prm, safety=SafetyParams(obstacle_source='obstacles'), robot=robot)
    model = UnicycleModel(robot, (0.0, 0.0, 0.0))
    pipe.set_goal(1.0, 0.0, yaw=-math.pi / 2)
    modes = []
    for k in range(2000):
        t = k * prm.dt
        pipe.on_odom(t, *model.pose)
        pipe.on_obstacles(t, [])
        cmd = pipe.step(t)
        modes.append(cmd.mode)
        if cmd.mode == 'REACHED':
            break
        model.step(cmd.vx, cmd.wz, prm.dt)
    x, y, yaw = model.pose
    assert modes[-1] == 'REACHED' and 'APPROACH' in modes
    assert math.hypot(x - 1.0, y) <= prm.goal_tolerance
    assert abs(wrap_angle(yaw + math.pi / 2)) <= robot.yaw_tolerance_rad
    assert pipe.state_dict(t)['mode'] == 'REACHED'
    # a new goal ends the phase: the automaton steers again
    pipe.set_goal(2.0, 0.0)
    assert pipe.step(t).mode == 'GO_TO_GOAL' and not pipe.approach.active


def test_point_mass_pipeline_has_no_approach() -> None:
    pipe = ControlPipeline(profile('robot'), safety=SafetyParams(obstacle_source='obstacles'))
    assert pipe.approach is None
    pipe.set_goal(0.0, 0.0, yaw=1.0)
    pipe.on_odom(0.0, 0.01, 0.0, 0.0)
    pipe.on_obstacles(0.0, [])
    assert pipe.step(0.0).mode == 'REACHED'        # the point mass: position only
