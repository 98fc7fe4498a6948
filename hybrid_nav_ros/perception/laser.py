"""The static laser mount (no tf2 here), shared by the fake range sensor and the scan reader.

One parameter set for the laser → base_link transform, so the sensor that casts the scan and
the controller that reads it describe the mount with the same names, units and ranges.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from typing import Sequence

from ..control.params import param_field


@dataclass(frozen=True)
class LaserMount:
    """Pose of the laser frame in base_link (REP-103: x forward, y left, yaw CCW)."""

    laser_x_m: float = param_field(
        0.0, 'm', 'x of the laser frame in base_link (static mount, no tf2)', dynamic=False)
    laser_y_m: float = param_field(
        0.0, 'm', 'y of the laser frame in base_link (static mount, no tf2)', dynamic=False)
    laser_yaw_rad: float = param_field(
        0.0, 'rad', 'yaw of the laser frame in base_link (static mount, no tf2)',
        low=-math.pi, high=math.pi, dynamic=False)

    @property
    def laser_offset(self) -> complex:
        """Position of the laser in base_link as x + iy."""
        return complex(self.laser_x_m, self.laser_y_m)

    def laser_in_odom(self, pose: Sequence[float]) -> tuple[complex, float]:
        """Laser position (x + iy) and yaw in odom for the robot pose (x, y, yaw)."""
        heading = cmath.exp(1j * float(pose[2]))
        position = complex(float(pose[0]), float(pose[1])) + heading * self.laser_offset
        return position, float(pose[2]) + self.laser_yaw_rad
