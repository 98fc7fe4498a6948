"""CommandWatch: warnings when nothing executes the commands (no ROS)."""

from __future__ import annotations

import math

import pytest

from hybrid_nav_ros.control.command_watch import (TWIST, TWIST_STAMPED, CommandWatch,
                                                  CommandWatchParams)
from hybrid_nav_ros.errors import ParameterError

DT = 0.05


def test_unmatched_publisher_warns_after_the_timeout_and_names_the_fix() -> None:
    watch = CommandWatch(CommandWatchParams(no_subscriber_timeout_s=1.0))
    texts = [watch.unmatched(k * DT, True, 0, TWIST, [TWIST_STAMPED]) for k in range(30)]
    first = next(k for k, text in enumerate(texts) if text)
    assert first * DT == pytest.approx(1.0)
    assert 'geometry_msgs/msg/TwistStamped' in texts[-1]
    assert 'enable_stamped_cmd_vel:=true' in texts[-1] and '--params-file' in texts[-1]
    stamped = watch.unmatched(10.0, True, 0, TWIST_STAMPED, [TWIST, TWIST])
    assert 'enable_stamped_cmd_vel:=false' in stamped


def test_unmatched_is_quiet_when_matched_idle_or_disabled_and_restarts() -> None:
    watch = CommandWatch()
    assert watch.unmatched(0.0, True, 0, TWIST, []) == ''
    assert 'nobody subscribes' in watch.unmatched(1.5, True, 0, TWIST, [])
    assert watch.unmatched(1.6, True, 1, TWIST, [TWIST]) == ''        # matched: window ends
    assert watch.unmatched(1.7, True, 0, TWIST, []) == ''             # starts again
    assert watch.unmatched(2.0, False, 0, TWIST, []) == ''            # zero command
    off = CommandWatch(CommandWatchParams(no_subscriber_timeout_s=0.0))
    assert all(off.unmatched(k, True, 0, TWIST, []) == '' for k in range(5))


def _stall_run(watch: CommandWatch, poses, speed: float, turn_rate: float = 0.0) -> list[str]:
    return [watch.stalled(k * DT, pose, speed, turn_rate) for k, pose in enumerate(poses)]


def test_odometry_frozen_under_a_command_warns_after_the_timeout() -> None:
    watch = CommandWatch(CommandWatchParams(stall_timeout_s=2.0))
    texts = _stall_run(watch, [(1.0, 2.0, 0.3)] * 60, speed=0.2)
    first = next(k for k, text in enumerate(texts) if text)
    assert first * DT == pytest.approx(2.0)
    assert 'not moved' in texts[-1] and 'enable_stamped_cmd_vel' in texts[-1]


def test_turning_in_place_counts_as_commanded_motion() -> None:
    watch = CommandWatch(CommandWatchParams(stall_timeout_s=1.0))
    assert any(_stall_run(watch, [(0.0, 0.0, 0.0)] * 40, speed=0.0, turn_rate=0.5))


def test_moving_robot_tiny_commands_and_zero_commands_never_warn() -> None:
    watch = CommandWatch(CommandWatchParams(stall_timeout_s=1.0))
    moving = [(0.2 * k * DT, 0.0, 0.0) for k in range(100)]
    assert not any(_stall_run(watch, moving, speed=0.2))
    # asked for 0.001 m/s over 5 s = 5 mm < 2 x 1 cm: not a stall
    assert not any(_stall_run(CommandWatch(), [(0.0, 0.0, 0.0)] * 100, speed=0.001))
    frozen = CommandWatch(CommandWatchParams(stall_timeout_s=1.0))
    texts = [frozen.stalled(k * DT, (0.0, 0.0, 0.0), 0.0 if k % 10 == 0 else 0.3, 0.0)
             for k in range(100)]                   # a zero command every 0.5 s restarts
    assert not any(texts)
    assert not any(_stall_run(CommandWatch(), [None] * 100, speed=0.3))
    assert not any(_stall_run(CommandWatch(), [(math.nan, 0.0, 0.0)] * 100, speed=0.3))


def test_params_validate() -> None:
    with pytest.raises(ParameterError, match='stall_distance_m'):
        CommandWatchParams(stall_distance_m=0.0)
    with pytest.raises(ParameterError, match='stall_timeout_s'):
        CommandWatchParams(stall_timeout_s=-1.0)
