"""ClockFollower: the steps a simulator following /clock makes, and its stamps (no ROS)."""

from __future__ import annotations

import pytest

from hybrid_nav_ros.sim.clock_follower import FIRST_CLOCK, MAX_CATCH_UP_S, ClockFollower

STEP_NS = 10_000_000          # 100 Hz


def test_first_clock_anchors_then_whole_steps_follow_the_clock() -> None:
    follower = ClockFollower(0.01)
    start = 47_000_000_000                       # the shared clock is 47 s ahead of step 0
    assert follower.steps_due(start, 0).reanchored == FIRST_CLOCK
    assert follower.stamp_ns(0) == start
    steps = 0
    for clock in (start + STEP_NS, start + 3 * STEP_NS, start + 3 * STEP_NS + STEP_NS // 2,
                  start + 4 * STEP_NS):
        due = follower.steps_due(clock, steps)
        assert not due.reanchored
        steps += due.steps
        # after stepping, the follower's stamp is the latest whole step not after the clock
        assert clock - STEP_NS < follower.stamp_ns(steps) <= clock
    assert steps == 4


def test_clock_going_back_or_jumping_far_ahead_reanchors_without_stepping() -> None:
    follower = ClockFollower(0.01)
    follower.steps_due(5 * STEP_NS, 0)
    back = follower.steps_due(2 * STEP_NS, 0)
    assert back.steps == 0 and 'back' in back.reanchored
    assert follower.stamp_ns(0) == 2 * STEP_NS
    jump = 2 * STEP_NS + int((MAX_CATCH_UP_S + 0.5) * 1e9)
    ahead = follower.steps_due(jump, 0)
    assert ahead.steps == 0 and 'ahead' in ahead.reanchored
    assert follower.stamp_ns(0) == jump


def test_stamp_needs_a_clock_and_step_must_be_positive() -> None:
    with pytest.raises(RuntimeError):
        ClockFollower(0.01).stamp_ns(0)
    with pytest.raises(ValueError):
        ClockFollower(0.0)
