"""The back-off of a recovery in a gap: its direction (along the gap, toward the target) and its
robustness to a lidar that refits the gap's sides on every scan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.recovery import Recovery, RecoveryParams, escape_normal

#: A 0.9 m door in a wall along x = 0 seen by a unicycle's controlled point: the jambs grown by
#: ρ + l = 0.38 m (+ 2 cm of the lidar's fit), 5 cm left on either side of the door's middle.
GROWN = 0.40
DOOR = Obstacles.from_segments(np.array([[0.0, -2.0], [0.0, 0.45]]),
                               np.array([[0.0, -0.45], [0.0, 2.0]]),
                               np.array([GROWN, GROWN]), ids=[1, 2])
TARGET = (2.5, -1.0)


def _rates(x, obstacles, u):
    """d/dt of each obstacle's distance when x moves along unit u."""
    a, b = obstacles.segment_starts, obstacles.segment_ends
    f = np.clip(np.einsum('ij,ij->i', np.asarray(x) - a, b - a)
                / np.einsum('ij,ij->i', b - a, b - a), 0.0, 1.0)
    away = np.asarray(x) - (a + f[:, None] * (b - a))
    return away @ np.asarray(u) / np.hypot(*away.T)


def test_escape_direction_in_a_door_runs_along_it_not_across():
    # Just past the wall line, 3 cm nearer the upper jamb: a 1/distance-weighted sum of the
    # directions away from the jambs pointed across the door, into the lower jamb.
    x = (0.05, 0.03)
    u = escape_normal(x, DOOR, 0.3, TARGET)
    assert u[0] > 0.99 and abs(u[1]) < 0.1
    assert np.all(_rates(x, DOOR, u) > 0.0)        # it opens both jambs


def test_escape_direction_in_a_balanced_gap_follows_the_target():
    # On the wall line in the door's middle the jambs are exactly opposite: both ways along
    # the door open them alike, and the target decides (there was no direction at all).
    x = (0.0, 0.0)
    assert escape_normal(x, DOOR, 0.3, TARGET) == pytest.approx((1.0, 0.0), abs=1e-9)
    assert escape_normal(x, DOOR, 0.3, (-2.0, 0.5)) == pytest.approx((-1.0, 0.0), abs=1e-9)
    # One obstacle: straight away from it, whatever the target.
    disk = Obstacles(np.array([[1.0, 0.0]]), np.array([0.5]))
    assert escape_normal((0.3, 0.0), disk, 0.3, (5.0, 0.0)) == pytest.approx((-1.0, 0.0))


def test_backoff_holds_still_on_an_unsafe_tick_and_then_goes_on():
    disk = Obstacles(np.array([[1.0, 0.0]]), np.array([0.5]))
    rec = Recovery(RecoveryParams(backoff_m=0.3))
    assert rec.start(0.0, (0.4, 0.0), disk, 'BLOCKED')
    assert rec.command(0.05, (0.4, 0.0), disk, 0.3, 0.05)[0] < 0.0
    # One scan sees two more disks 2.5 cm behind the robot, either side: every way out closes
    # on one of them (it ended the back-off: the next trigger came a tick later).
    behind = Obstacles(np.array([[1.0, 0.0], [0.2, 0.3], [0.2, -0.3]]),
                       np.array([0.5, 0.33, 0.33]))
    assert rec.command(0.1, (0.39, 0.0), behind, 0.3, 0.05) == (0.0, 0.0)
    assert rec.active
    assert rec.command(0.15, (0.39, 0.0), disk, 0.3, 0.05)[0] < 0.0
    assert rec.count == 1


def test_backoff_leaves_a_door_whose_jambs_are_refitted_on_every_scan():
    # Every other scan fits the upper jamb's end as a circle that swallows the controlled
    # point (as the lidar did at the 0.9 m door): the back-off still goes the whole
    # backoff_m, through the door toward the target, never closer to the true jambs.
    refit = Obstacles.from_segments(np.array([[0.0, -2.0], [0.1, 0.68]]),
                                    np.array([[0.0, -0.45], [0.1, 0.68]]),
                                    np.array([GROWN, 0.64]), ids=[1, 2])
    rec = Recovery(RecoveryParams(backoff_m=0.3, backoff_speed_mps=0.15))
    x = np.array([0.03, 0.02])
    assert rec.start(0.0, x, DOOR, 'BLOCKED', TARGET)
    least, t = DOOR.clearance(x), 0.0
    for k in range(200):
        t += 0.05
        u = rec.command(t, x, refit if k % 2 else DOOR, 0.3, 0.05)
        if u is None:
            break
        x = x + 0.05 * np.asarray(u)
        assert DOOR.clearance(x) >= least - 1e-12
        least = min(least, DOOR.clearance(x))
    assert not rec.active and rec.count == 1
    assert x[0] >= 0.3 and abs(x[1] - 0.02) < 0.05
    assert math.dist(x, (0.03, 0.02)) == pytest.approx(0.3, abs=0.011)


def test_backoff_waits_for_the_way_through_while_a_scan_blocks_it():
    # The first scan of the back-off fits the upper jamb as a circle centred past the wall
    # line over the controlled point: the step through the door would close on it. The
    # back-off holds for that scan instead of backing out of the door, then goes through.
    glitch = Obstacles.from_segments(np.array([[0.0, -2.0], [0.19, 0.6]]),
                                     np.array([[0.0, -0.45], [0.19, 0.6]]),
                                     np.array([GROWN, 0.72]), ids=[1, 2])
    rec = Recovery(RecoveryParams(backoff_m=0.3))
    x = (0.02, 0.0)
    assert rec.start(0.0, x, DOOR, 'BLOCKED', TARGET)
    assert rec.command(0.05, x, glitch, 0.3, 0.05) == (0.0, 0.0)
    assert rec.command(0.1, x, DOOR, 0.3, 0.05)[0] > 0.1
