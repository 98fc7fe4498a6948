"""The odometry poses of the last moments, to place each scan with the pose of its instant.

A LaserScan describes the instant of its header stamp; REP-105 places it in odom with the
odom → base_link transform *of that instant* (what tf2 looks up at the scan's stamp). Placing
it with the latest pose at receipt instead shifts every obstacle by the distance driven
between the stamp and the receipt, and that distance depends on how the executor ordered
the callbacks: on a loaded machine a scan can wait behind several odometry messages, so the
same static obstacle lands a few cm apart from scan to scan and the tracker reads it as
moving. :class:`PoseHistory` keeps the last poses with their header stamps and answers the
pose at a stamp: exact when an odometry message has that stamp (the package's range sensor
stamps each scan with the odometry it cast from), linear between the two poses around it
otherwise (yaw along the shorter arc). A scan the executor handled before the odometry of its
instant (stamped up to :data:`MAX_EXTRAPOLATION_S` after the newest pose) gets the newest
pose carried on at its velocity over the last :data:`VELOCITY_BASELINE_S`; a stamp further
out or before the kept span (another clock) gets the newest pose, the only one left to
trust. Work per call is bounded by the history's length.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

#: Poses kept: 1.3 s of 50 Hz odometry, 0.64 s of the simulator's 100 Hz, beyond the 0.5 s
#: after which the pipeline drops a scan as stale by default (``scan_timeout_s``).
POSE_HISTORY_LENGTH = 64

#: Longest time [s] a pose is carried on past the newest odometry: a few odometry periods
#: of executor delay (linear motion over 0.1 s errs by a·t²/2 = 2.5 mm at 0.5 m/s²); a stamp
#: further ahead is not one of those delays but another clock.
MAX_EXTRAPOLATION_S = 0.1

#: Shortest time [s] over which that velocity is taken (two odometry messages a fraction of
#: a millisecond apart would turn their rounding into a velocity), or over the whole history
#: when it is shorter.
VELOCITY_BASELINE_S = 0.02

Pose = tuple[float, float, float]          # (x, y, yaw) in odom [m, m, rad]


class _StampedPose(NamedTuple):
    """One odometry pose and its header stamp [ns]."""

    stamp_ns: int
    pose: Pose


class PoseHistory:
    """The latest ``length`` odometry poses by header stamp, oldest first."""

    def __init__(self, length: int = POSE_HISTORY_LENGTH) -> None:
        self._poses: deque[_StampedPose] = deque(maxlen=length)

    def __len__(self) -> int:
        return len(self._poses)

    def add(self, stamp_ns: int, pose: Pose) -> None:
        """Keep ``pose`` stamped ``stamp_ns``; a stamp before the newest (a clock or a bag
        that started over) forgets the older poses, the same stamp replaces its pose."""
        if self._poses and stamp_ns <= self._poses[-1].stamp_ns:
            if stamp_ns < self._poses[-1].stamp_ns:
                self._poses.clear()
            else:
                self._poses.pop()
        self._poses.append(_StampedPose(stamp_ns, pose))

    def at(self, stamp_ns: int) -> Pose | None:
        """The pose at ``stamp_ns``: interpolated within the kept span, extrapolated just
        past it, else the newest pose (None if none is kept)."""
        poses = self._poses
        if not poses:
            return None
        newest = poses[-1]
        ahead_s = (stamp_ns - newest.stamp_ns) * 1e-9
        if 0.0 < ahead_s <= MAX_EXTRAPOLATION_S and len(poses) > 1:
            k = len(poses) - 2
            while k > 0 and newest.stamp_ns - poses[k].stamp_ns < VELOCITY_BASELINE_S * 1e9:
                k -= 1
            return _between(poses[k], newest, stamp_ns)
        if not poses[0].stamp_ns <= stamp_ns < newest.stamp_ns:
            return newest.pose
        k = len(poses) - 2                     # the scan's instant is usually near the end
        while poses[k].stamp_ns > stamp_ns:
            k -= 1
        return _between(poses[k], poses[k + 1], stamp_ns)


def _between(older: _StampedPose, newer: _StampedPose, stamp_ns: int) -> Pose:
    """The pose at ``stamp_ns`` on the line through two stamped poses: interpolated between
    them, extrapolated beyond the newer (yaw along the shorter arc, wrapped to [-π, π])."""
    if stamp_ns == older.stamp_ns:
        return older.pose
    w = (stamp_ns - older.stamp_ns) / (newer.stamp_ns - older.stamp_ns)
    (x0, y0, yaw0), (x1, y1, yaw1) = older.pose, newer.pose
    turn = math.remainder(yaw1 - yaw0, math.tau)
    yaw = math.remainder(yaw0 + w * turn, math.tau)
    return x0 + w * (x1 - x0), y0 + w * (y1 - y0), yaw
