"""PoseHistory: the odometry pose at a scan's stamp (exact, interpolated, carried on, newest)."""

from __future__ import annotations

import math

import pytest

from hybrid_nav_ros.control.pose_history import (MAX_EXTRAPOLATION_S, VELOCITY_BASELINE_S,
                                                 PoseHistory)

MS = 1_000_000


def _history(*stamped) -> PoseHistory:
    history = PoseHistory(length=8)
    for stamp_ms, pose in stamped:
        history.add(stamp_ms * MS, pose)
    return history


def test_empty_history_has_no_pose():
    assert PoseHistory().at(0) is None


def test_a_kept_stamp_gives_its_own_pose():
    history = _history((0, (0.0, 0.0, 0.0)), (10, (0.01, 0.0, 0.1)), (20, (0.02, 0.0, 0.2)))
    assert history.at(10 * MS) == (0.01, 0.0, 0.1)
    assert history.at(20 * MS) == (0.02, 0.0, 0.2)
    assert history.at(0) == (0.0, 0.0, 0.0)


def test_between_two_stamps_the_pose_is_interpolated():
    history = _history((0, (0.0, 0.0, 0.0)), (10, (0.01, 0.02, 0.1)), (20, (0.03, 0.02, 0.2)))
    x, y, yaw = history.at(15 * MS)
    assert (x, y, yaw) == pytest.approx((0.02, 0.02, 0.15))


def test_yaw_is_interpolated_along_the_shorter_arc_across_pi():
    history = _history((0, (0.0, 0.0, math.pi - 0.1)), (10, (0.0, 0.0, -math.pi + 0.1)))
    yaw = history.at(5 * MS)[2]
    assert abs(abs(yaw) - math.pi) < 1e-9           # through ±π, not through 0
    assert history.at(int(7.5 * MS))[2] == pytest.approx(-math.pi + 0.05)


def test_just_past_the_newest_the_pose_moves_on_at_the_last_velocity():
    history = _history((0, (0.0, 0.0, 0.0)), (10, (0.003, 0.0, 0.01)))
    x, _, yaw = history.at(30 * MS)                  # 0.3 m/s, 1 rad/s for 20 ms more
    assert (x, yaw) == pytest.approx((0.009, 0.03))


def test_the_velocity_carried_on_is_taken_over_at_least_the_baseline():
    # two messages 0.1 ms apart: their 50 µm difference is not a 0.5 m/s velocity
    history = PoseHistory(length=8)
    for stamp_ns, x in ((0, 0.0), (10 * MS, 0.003), (10 * MS + 100_000, 0.00305)):
        history.add(stamp_ns, (x, 0.0, 0.0))
    assert VELOCITY_BASELINE_S * 1e9 > 10 * MS + 100_000
    x = history.at(30 * MS)[0]                        # over the whole 10.1 ms history
    assert x == pytest.approx(0.00305 * 30 / 10.1)


def test_far_ahead_or_before_the_span_gives_the_newest_pose():
    history = _history((1000, (0.0, 0.0, 0.0)), (1010, (0.003, 0.0, 0.0)))
    far = 1010 * MS + round(MAX_EXTRAPOLATION_S * 1e9) + 1
    assert history.at(far) == (0.003, 0.0, 0.0)       # another clock: no extrapolation
    assert history.at(0) == (0.003, 0.0, 0.0)         # older than kept (or another clock)
    assert _history((0, (1.0, 2.0, 3.0))).at(5 * MS) == (1.0, 2.0, 3.0)   # one pose only


def test_the_history_is_bounded_and_forgets_the_oldest():
    history = PoseHistory(length=4)
    for k in range(10):
        history.add(k * 10 * MS, (float(k), 0.0, 0.0))
    assert len(history) == 4
    assert history.at(60 * MS) == (6.0, 0.0, 0.0)
    assert history.at(50 * MS) == (9.0, 0.0, 0.0)     # forgotten: the newest pose


def test_a_stamp_going_back_starts_the_history_over_and_a_repeat_replaces():
    history = _history((100, (1.0, 0.0, 0.0)), (110, (2.0, 0.0, 0.0)))
    history.add(110 * MS, (2.5, 0.0, 0.0))
    assert len(history) == 2 and history.at(110 * MS) == (2.5, 0.0, 0.0)
    history.add(5 * MS, (7.0, 0.0, 0.0))              # a bag looped, a simulator restarted
    assert len(history) == 1 and history.at(105 * MS) == (7.0, 0.0, 0.0)
