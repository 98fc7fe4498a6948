"""The point-mass simulator of the ROS loop: hold, timeout, bad commands, contact counting."""

import math

import pytest

from hybrid_nav_ros.core.errors import ParameterError
from hybrid_nav_ros.core.geometry import Obstacles
from hybrid_nav_ros.core.pipeline import world_to_body, yaw_from_quaternion
from hybrid_nav_ros.core.pointmass import (PointMassSim, SimulatorParams, body_to_world,
                                          yaw_to_quaternion)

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
