"""The simulated robots of the ROS loop: hold, timeout, bad commands, contact, unicycle."""

import dataclasses
import math

import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.pipeline import world_to_body, yaw_from_quaternion
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.errors import ParameterError
from hybrid_nav_ros.sim.pointmass import (PointMassSim, SimulatorParams, body_to_world,
                                          yaw_to_quaternion)
from hybrid_nav_ros.sim.unicycle_model import UnicycleSim, arc_step

STEP = 0.01
ONE_DISK = Obstacles.from_points([(1.0, 0.0)], 0.5)


def twist(vx: float, vy: float = 0.0) -> tuple[float, ...]:
    return (vx, vy, 0.0, 0.0, 0.0, 0.0)


def test_held_command_integrates_exactly_and_measures_path() -> None:
    sim = PointMassSim((0.0, 0.0), Obstacles(), STEP, cmd_timeout_s=1.0)
    sim.set_command(twist(0.3, -0.1))
    for _ in range(50):
        sim.step()
    assert sim.t == pytest.approx(0.5)
    assert sim.x == pytest.approx((0.15, -0.05))
    assert sim.path_length_m == pytest.approx(0.5 * math.hypot(0.3, 0.1))


def test_body_frame_command_is_rotated_by_yaw() -> None:
    sim = PointMassSim((0.0, 0.0), Obstacles(), STEP, cmd_timeout_s=1.0, yaw=math.pi / 2)
    sim.set_command(twist(1.0))
    result = sim.step()
    assert sim.x == pytest.approx((0.0, STEP))
    assert result.applied_body == (1.0, 0.0)
    assert body_to_world((0.0, 1.0), math.pi / 2) == pytest.approx((-1.0, 0.0))
    assert world_to_body(body_to_world((0.3, -0.2), 2.0), 2.0) == pytest.approx((0.3, -0.2))


def test_command_older_than_timeout_is_replaced_by_zero() -> None:
    sim = PointMassSim((0.0, 0.0), Obstacles(), STEP, cmd_timeout_s=0.1)
    sim.set_command(twist(1.0))
    positions = []
    for _ in range(30):
        positions.append(sim.step().x[0])
    # Moves while the command is at most 0.1 s old (steps at t = 0 .. 0.1), then stops.
    assert positions[10] == pytest.approx(0.11)
    assert positions[-1] == positions[11] == pytest.approx(0.11)
    assert sim.applied_command() == (0.0, 0.0)
    sim.set_command(twist(1.0))
    assert sim.step().x[0] == pytest.approx(0.12)


def test_no_command_means_no_motion() -> None:
    sim = PointMassSim((0.2, 0.3), Obstacles(), STEP, cmd_timeout_s=0.5)
    for _ in range(5):
        sim.step()
    assert sim.x == (0.2, 0.3)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('index', [0, 1, 5])
def test_non_finite_command_is_rejected_and_stops_the_robot(bad: float, index: int) -> None:
    sim = PointMassSim((0.0, 0.0), Obstacles(), STEP, cmd_timeout_s=1.0)
    sim.set_command(twist(0.5))
    sim.step()
    fields = list(twist(0.5))
    fields[index] = bad
    assert sim.set_command(fields) is False
    before = sim.x
    sim.step()
    assert sim.x == before
    assert sim.rejected_commands == 1
    assert all(math.isfinite(v) for v in sim.x)


def test_wrong_number_of_fields_is_rejected() -> None:
    sim = PointMassSim((0.0, 0.0), Obstacles(), STEP, cmd_timeout_s=1.0)
    assert sim.set_command((1.0, 0.0)) is False
    assert sim.rejected_commands == 1


def test_collision_counted_once_per_entry_without_teleport() -> None:
    disk = Obstacles.from_points([(1.05, 0.0)], 0.5)           # covers x in [0.55, 1.55]
    sim = PointMassSim((0.0, 0.0), disk, 0.1, cmd_timeout_s=10.0)
    sim.set_command(twist(1.0))
    flags = [sim.step().new_collision for _ in range(8)]     # x: 0.1 .. 0.8
    assert flags == [False] * 5 + [True] + [False] * 2
    assert sim.collisions == 1
    assert sim.x == pytest.approx((0.8, 0.0))               # kept inside the disk, not pushed out
    assert sim.min_clearance_m == pytest.approx(-0.25)
    sim.set_command(twist(-1.0))
    for _ in range(5):                                        # leave: 0.8 -> 0.3
        sim.step()
    sim.set_command(twist(1.0))
    sim.step()
    sim.step()                                                # re-enter: 0.3 -> 0.5
    assert sim.collisions == 1
    sim.step()
    assert sim.collisions == 2


def test_contact_between_samples_is_detected() -> None:
    thin = Obstacles.from_points([(0.5, 0.0)], 0.05)
    sim = PointMassSim((0.0, 0.0), thin, 1.0, cmd_timeout_s=10.0)
    sim.set_command(twist(1.0))                               # one step from 0 to 1 crosses it
    result = sim.step()
    assert result.new_collision and sim.collisions == 1
    assert result.clearance == pytest.approx(-0.05)


def test_min_clearance_tracks_closest_approach() -> None:
    sim = PointMassSim((0.0, 0.8), ONE_DISK, 0.1, cmd_timeout_s=10.0)
    sim.set_command(twist(1.0))
    for _ in range(20):
        sim.step()
    assert sim.collisions == 0
    assert sim.min_clearance_m == pytest.approx(0.3)


def test_params_defaults_and_validation() -> None:
    p = SimulatorParams()
    assert (p.sim_rate_hz, p.real_time_factor, p.cmd_timeout_s) == (100.0, 1.0, 0.5)
    assert p.publish_clock and not p.enable_stamped_cmd_vel
    assert p.wall_period_s == pytest.approx(0.01)
    assert SimulatorParams(real_time_factor=4.0).wall_period_s == pytest.approx(0.0025)
    for bad in ({'sim_rate_hz': 0.0}, {'real_time_factor': -1.0}, {'cmd_timeout_s': math.nan}):
        with pytest.raises(ParameterError) as err:
            SimulatorParams(**bad)
        assert err.value.name == next(iter(bad))


@pytest.mark.parametrize('yaw', [0.0, 0.7, -2.5, math.pi - 1e-6])
def test_yaw_quaternion_round_trip(yaw: float) -> None:
    z, w = yaw_to_quaternion(yaw)
    assert z * z + w * w == pytest.approx(1.0)
    assert yaw_from_quaternion(0.0, 0.0, z, w) == pytest.approx(yaw)


# -- differential-drive base (robot_model unicycle, controller.md §7) -----------------------------
TB = UnicycleParams()


def test_unicycle_sim_follows_exact_arcs_and_turns_its_yaw() -> None:
    sim = UnicycleSim((0.0, 0.0), Obstacles(), STEP, 1.0, TB, yaw=0.3)
    assert sim.set_command((0.2, 0.7, 0.0, 0.0, 0.0, 0.5))        # linear.y is ignored
    pose = (0.0, 0.0, 0.3)
    for _ in range(100):
        result = sim.step()
        pose = arc_step(pose, 0.2, 0.5, STEP)
    assert (*sim.x, sim.yaw) == pytest.approx(pose, abs=1e-12)
    assert result.applied_body == (0.2, 0.0) and result.wz == 0.5
    assert sim.path_length_m == pytest.approx(0.2, rel=1e-4)       # chords of a 1 s arc


def test_unicycle_sim_clips_to_body_limits_and_applies_acceleration_limits() -> None:
    sim = UnicycleSim((0.0, 0.0), Obstacles(), STEP, 1.0, TB)
    sim.set_command((2.0, 0.0, 0.0, 0.0, 0.0, -9.0))
    result = sim.step()
    assert result.applied_body == (TB.v_max, 0.0) and result.wz == -TB.omega_max
    slow = UnicycleSim((0.0, 0.0), Obstacles(), STEP, 1.0,
                       dataclasses.replace(TB, v_accel_limit=1.0))
    slow.set_command((0.3, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert [slow.step().applied_body[0] for _ in range(3)] == pytest.approx([0.01, 0.02, 0.03])
    slow.set_robot(dataclasses.replace(TB, v_max=0.015))
    assert slow.step().applied_body[0] == 0.015


def test_unicycle_sim_rejects_non_finite_and_times_out_commands() -> None:
    sim = UnicycleSim((0.0, 0.0), Obstacles(), STEP, 0.05, TB)
    sim.set_command((0.2, 0.0, 0.0, 0.0, 0.0, 0.1))
    sim.step()
    assert not sim.set_command((0.2, 0.0, 0.0, 0.0, 0.0, math.nan))
    x = sim.x
    assert sim.step().applied_body == (0.0, 0.0) and sim.x == x and sim.rejected_commands == 1
    sim.set_command((0.2, 0.0, 0.0, 0.0, 0.0, 0.0))
    for _ in range(10):
        result = sim.step()
    assert result.applied_body == (0.0, 0.0) and result.wz == 0.0   # stale after 0.05 s


def test_unicycle_sim_counts_body_contact_not_b_o_contact() -> None:
    # b_o = 0.43 = r_obs 0.2 + robot 0.18 + margin 0.05: the body touches at |c - o| = 0.38.
    disk = Obstacles.from_points([(1.0, 0.0)], 0.43)
    sim = UnicycleSim((0.0, 0.0), disk, STEP, 10.0, TB)
    assert sim.min_clearance_m == pytest.approx(1.0 - 0.38)
    sim.set_command((0.3, 0.0, 0.0, 0.0, 0.0, 0.0))
    entered_b_o = None
    for _ in range(400):                                              # 1.2 m at most
        sim.step()
        if entered_b_o is None and sim.x[0] > 1.0 - 0.43:
            entered_b_o = sim.x[0]
        if sim.collisions:
            break
    assert sim.collisions == 1 and entered_b_o is not None and entered_b_o < sim.x[0]
    assert sim.x[0] == pytest.approx(1.0 - 0.38, abs=0.3 * STEP)


def test_simulator_params_robot_model_and_start_yaw() -> None:
    assert SimulatorParams().robot_model == 'holonomic'
    with pytest.raises(ParameterError, match='robot_model'):
        SimulatorParams(robot_model='dubins')
    with pytest.raises(ParameterError, match='start_yaw_rad'):
        SimulatorParams(start_yaw_rad=4.0)
