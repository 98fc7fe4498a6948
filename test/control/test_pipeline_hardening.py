"""Pipeline hardening (issue 11): caps, REP-117 scan validity, frames, bounds, steady watchdog.

Each test reproduces a failure found by the hostile-input campaign: the pipeline used to move
(or do unbounded work) on the input, and now gives the zero command with a reason.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from hybrid_nav_ros.control.params import ControllerParams, describe
from hybrid_nav_ros.control.pipeline import (MAX_TIMEOUT_S, ControlPipeline, SafetyParams,
                                             invalid_as_nan, scan_problem)
from hybrid_nav_ros.errors import ParameterError

PRM = ControllerParams()
BEAMS = 360
INC = 2.0 * math.pi / BEAMS
HEADER = dict(angle_min=0.0, angle_increment=INC, range_min=0.05, range_max=8.0)


def _moving_scan_pipe(**safety) -> ControlPipeline:
    """Scan-fed pipeline, robot at the origin, goal (3, 0), moving on a free (+inf) scan."""
    pipe = ControlPipeline(PRM, safety=SafetyParams(**safety))
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    assert pipe.on_scan(0.0, np.full(BEAMS, math.inf), **HEADER) is None
    assert pipe.step(0.0).speed > 0.0
    return pipe


def _assert_stops(pipe: ControlPipeline, t: float, needle: str) -> None:
    cmd = pipe.step(t)
    assert (cmd.vx, cmd.vy, cmd.wz) == (0.0, 0.0, 0.0)
    assert needle in cmd.stop_reason, cmd.stop_reason


# -- REP-117 validity -------------------------------------------------------------------------
@pytest.mark.parametrize('value, needle', [
    (0.0, 'sensor failure'),             # "no reading" of many drivers: not free space
    (-1.0, 'sensor failure'),
    (9.0, 'sensor failure'),             # finite beyond range_max: discarded (REP-117)
    (0.01, 'sensor failure'),            # finite below range_min
    (-math.inf, 'sensor blinded'),       # everything closer than range_min
])
def test_a_scan_of_invalid_or_too_close_beams_stops(value, needle):
    pipe = _moving_scan_pipe()
    reason = pipe.on_scan(0.05, np.full(BEAMS, value), **HEADER)
    assert needle in reason
    _assert_stops(pipe, 0.05, needle)
    assert pipe.on_scan(0.1, np.full(BEAMS, math.inf), **HEADER) is None     # recovers
    assert pipe.step(0.1).speed > 0.0


def test_valid_fraction_threshold_is_the_parameter():
    ranges = np.full(BEAMS, math.inf)
    ranges[: BEAMS * 6 // 10] = 0.0                   # 40 % valid
    safety = SafetyParams()
    assert 'min_valid_fraction = 0.5' in scan_problem(ranges, 0.05, 8.0, safety)
    assert scan_problem(ranges, 0.05, 8.0, SafetyParams(min_valid_fraction=0.4)) == ''
    too_close = np.full(BEAMS, math.inf)
    too_close[: BEAMS * 9 // 10] = -math.inf          # 90 % (a narrow gap): still usable
    assert scan_problem(too_close, 0.05, 8.0, safety) == ''
    too_close[BEAMS * 9 // 10] = -math.inf
    assert 'blinded' in scan_problem(too_close, 0.05, 8.0, safety)


def test_zero_ranges_with_range_min_zero_are_not_returns():
    """range_min = 0 would make 0.0 a return at the sensor; it is a driver's "no reading"."""
    ranges = np.full(BEAMS, math.inf)
    ranges[100:140] = 0.0
    assert np.isnan(invalid_as_nan(ranges)[100:140]).all()
    pipe = _moving_scan_pipe()
    assert pipe.on_scan(0.05, ranges, **dict(HEADER, range_min=0.0)) is None
    assert len(pipe.scan.value) == 0 and pipe.step(0.05).speed > 0.0


def test_a_few_minus_inf_beams_are_an_obstacle_not_free_space():
    ranges = np.full(BEAMS, math.inf)
    ranges[-5:] = -math.inf
    ranges[:6] = -math.inf                            # straight ahead, closer than range_min
    pipe = _moving_scan_pipe()
    assert pipe.on_scan(0.05, ranges, **HEADER) is None
    assert len(pipe.scan.value) == 1
    assert np.hypot(*pipe.scan.value.centres[0]) < PRM.obstacle_radius + 0.06


# -- frames -----------------------------------------------------------------------------------
def test_scan_in_another_frame_stops():
    pipe = _moving_scan_pipe(laser_frame_id='laser')
    assert pipe.on_scan(0.05, np.full(BEAMS, math.inf), frame_id='laser', **HEADER) is None
    reason = pipe.on_scan(0.1, np.full(BEAMS, math.inf), frame_id='map', **HEADER)
    assert "frame 'map' is not laser_frame_id 'laser'" in reason
    _assert_stops(pipe, 0.1, 'laser_frame_id')


# -- caps -------------------------------------------------------------------------------------
def test_oversized_scan_is_rejected_before_any_work():
    pipe = _moving_scan_pipe()
    ranges = np.full(20_000, 1.0)
    started = time.perf_counter()
    reason = pipe.on_scan(0.05, ranges, **dict(HEADER, angle_increment=2 * math.pi / 20_000))
    assert 'max_scan_beams = 4096' in reason
    assert time.perf_counter() - started < 0.05           # not clustered, not fitted
    _assert_stops(pipe, 0.05, 'max_scan_beams')


def test_scan_with_too_many_detections_never_reaches_the_tracker():
    beams = 4000
    ranges = np.full(beams, math.inf)
    for k in range(0, beams - 4, 8):                  # ~500 small clusters of 4 returns
        ranges[k:k + 4] = 2.0
    pipe = _moving_scan_pipe(max_scan_detections=50)
    calls = []
    real = pipe.tracker.update
    pipe.tracker.update = lambda *a: calls.append(a) or real(*a)
    reason = pipe.on_scan(0.05, ranges, **dict(HEADER, angle_increment=2 * math.pi / beams))
    assert 'max_scan_detections = 50' in reason and not calls
    _assert_stops(pipe, 0.05, 'max_scan_detections')


def test_oversized_pose_array_stops_and_keeps_tracks():
    pipe = ControlPipeline(PRM, safety=SafetyParams(obstacle_source='obstacles'))
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    assert pipe.on_obstacles(0.0, [(2.0, 2.0)]) is None
    assert pipe.step(0.0).speed > 0.0
    huge = np.random.default_rng(0).uniform(-50, 50, (20_000, 2))
    assert 'max_pose_array_poses = 256' in pipe.on_obstacles(0.05, huge)
    _assert_stops(pipe, 0.05, 'max_pose_array_poses')
    assert pipe.pose_array.value.ids == (0,)                # tracker untouched
    assert pipe.on_obstacles(0.1, [(2.0, 2.0)]) is None
    assert pipe.step(0.1).speed > 0.0
    assert 'at least 300 poses' in pipe.pose_cap_problem(300, 'at least ')
    assert pipe.pose_cap_problem(256) == ''


# -- parameters cannot switch safety off --------------------------------------------------------
@pytest.mark.parametrize('name, value', [
    ('odom_timeout_s', 0.0), ('scan_timeout_s', 0.0), ('obstacles_timeout_s', 0.0),
    ('clock_timeout_s', 0.0), ('odom_timeout_s', 1e9), ('scan_timeout_s', MAX_TIMEOUT_S + 1),
    ('min_valid_fraction', 0.0), ('max_too_close_fraction', 1.0),
    ('max_scan_beams', 0), ('max_scan_beams', 2 ** 62), ('max_scan_detections', 10 ** 6),
    ('max_pose_array_poses', 0), ('max_pose_array_poses', 2.5), ('laser_frame_id', ''),
])
def test_safety_parameters_reject_disabling_and_absurd_values(name, value):
    with pytest.raises(ParameterError, match=name):
        SafetyParams(**{name: value})


def test_every_safety_number_is_bounded_on_both_sides():
    for info in describe(SafetyParams):
        if info.type in (int, float):
            assert info.low is not None and info.high is not None, info.name
    assert not {i.name: i for i in describe(SafetyParams)}['obstacle_source'].dynamic


# -- steady-clock watchdog --------------------------------------------------------------------
def test_watchdog_stops_after_clock_timeout_of_wall_time():
    pipe = _moving_scan_pipe(clock_timeout_s=0.5)
    assert pipe.watchdog(0.49) is None and pipe.last_command.speed > 0.0
    cmd = pipe.watchdog(0.51)
    assert cmd.speed == 0.0 and 'no control tick' in cmd.stop_reason
    assert pipe.last_command is cmd
