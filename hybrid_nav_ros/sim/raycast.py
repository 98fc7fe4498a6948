"""Fake range sensor: exact ray casting against the PHYSICAL shapes (REP-117 special values).

Used by the range-sensor node to publish a ``sensor_msgs/LaserScan`` (and the ground-truth
obstacle centres in range) from the simulated robot pose, so that the controller's real
perception path (:mod:`..perception.scan`) runs in simulation. The beams hit the physical
surfaces a real lidar sees (circles of their own radius, walls, boxes; moving circles where
they are at the scan time), never the obstacles grown by the robot radius and margin
(REAL_WORLD R1). Solid shapes are solid: a sensor inside a circle or a polygon reads 0 on
every beam, i.e. "too close" (−inf).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from ..errors import HybridNavError, ParameterError
from ..control.geometry import Obstacles
from ..perception.laser import LaserMount
from ..control.params import check_fields, param_field
from .shapes import Circle, ShapeSet

FULL_TURN = 2.0 * math.pi
#: REP-117 values a dropped beam may read: NaN = invalid reading, +inf = no return.
DROPOUT_VALUES = {'nan': math.nan, 'inf': math.inf}


@dataclass(frozen=True)
class RangeSensorParams(LaserMount):
    """Fake lidar: beam layout, limits, noise, dropouts, rate and mount (read-only = hardware).

    The mount fields come from :class:`~..perception.laser.LaserMount`, as in
    :class:`~..perception.scan.ScanParams`, so sensor and controller describe the laser with
    the same parameters.
    """

    beams: int = param_field(360, '1', 'number of beams of one scan', low=2, dynamic=False)
    fov_rad: float = param_field(
        FULL_TURN, 'rad', 'field of view centred on the laser x axis; 2*pi = full circle',
        low=0.0, high=FULL_TURN, low_open=True, dynamic=False)
    range_min_m: float = param_field(
        0.12, 'm', 'closest measurable range; nearer hits read -inf (REP-117 "too close")',
        low=0.0, dynamic=False)
    range_max_m: float = param_field(
        3.5, 'm', 'farthest measurable range; beyond it a beam reads +inf (no return)',
        low=0.0, low_open=True, dynamic=False)
    range_noise_sigma_m: float = param_field(
        0.0, 'm', 'standard deviation of the Gaussian noise added to every hit', low=0.0)
    dropout_probability: float = param_field(
        0.0, '1', 'probability that a beam is lost (reads dropout_value)', low=0.0, high=1.0)
    dropout_value: str = param_field(
        'nan', '', "what a lost beam reads: 'nan' (invalid reading) or 'inf' (no return), "
        'REP-117')
    scan_rate_hz: float = param_field(
        10.0, 'Hz', 'scans per second', low=0.0, low_open=True, high=100.0, dynamic=False)
    obstacle_noise_sigma_m: float = param_field(
        0.0, 'm', 'standard deviation of the Gaussian noise on published ground-truth centres',
        low=0.0)

    def __post_init__(self) -> None:
        if isinstance(self.beams, bool) or not isinstance(self.beams, int):
            raise ParameterError('beams', 'expected an integer', self.beams)
        check_fields(self)
        if self.dropout_value not in DROPOUT_VALUES:
            raise ParameterError('dropout_value', f'must be one of {sorted(DROPOUT_VALUES)}',
                                 self.dropout_value)
        if not self.range_min_m < self.range_max_m:
            raise ParameterError('range_min_m', f'needs range_min_m < range_max_m = '
                                 f'{self.range_max_m:g}', self.range_min_m)

    @property
    def full_circle(self) -> bool:
        """True when the field of view is the whole turn."""
        return self.fov_rad >= FULL_TURN - 1e-9

    @property
    def angle_min(self) -> float:
        """Angle of beam 0 in the laser frame: −π on a full circle, else −fov/2."""
        return -math.pi if self.full_circle else -0.5 * self.fov_rad

    @property
    def angle_increment(self) -> float:
        """fov/beams on a full circle (no duplicated beam), else fov/(beams−1) (both edges)."""
        return self.fov_rad / (self.beams if self.full_circle else self.beams - 1)

    @property
    def angle_max(self) -> float:
        """Angle of the last beam, angle_min + (beams−1)·angle_increment (LaserScan field)."""
        return self.angle_min + (self.beams - 1) * self.angle_increment


class SimulatedScan(NamedTuple):
    """One scan's LaserScan fields: beam i at ``angle_min + i*angle_increment``."""

    angle_min: float
    angle_increment: float
    ranges: np.ndarray

    @property
    def angle_max(self) -> float:
        """Angle of the last beam (the LaserScan ``angle_max`` field)."""
        return self.angle_min + (len(self.ranges) - 1) * self.angle_increment


def cast_scan(pose: Sequence[float], shapes: ShapeSet | Obstacles, params: RangeSensorParams,
              rng: np.random.Generator) -> SimulatedScan:
    """Ranges (float32) from the laser at robot ``pose`` (x, y, yaw in odom) to the shapes.

    ``shapes`` are the physical shapes (e.g. ``World.shapes_at(t)``); plain
    :class:`~..control.geometry.Obstacles` disks are cast as physical circles of their radii.
    Exact first intersection of every beam with every shape; then Gaussian range noise on the
    hits; then REP-117 encoding: below ``range_min_m`` → −inf, beyond ``range_max_m`` or no hit
    → +inf; then each beam is independently lost with ``dropout_probability`` and reads
    ``dropout_value``. Raises :class:`HybridNavError` for a non-finite pose or obstacles.
    """
    physical = as_shape_set(shapes)
    origin, heading = _sensor_pose(pose, params)
    angles = heading + params.angle_min + params.angle_increment * np.arange(params.beams)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    dist = physical.ray_ranges((origin.real, origin.imag), directions)
    hit = np.isfinite(dist)
    if params.range_noise_sigma_m > 0.0:
        dist[hit] += rng.normal(0.0, params.range_noise_sigma_m, np.count_nonzero(hit))
    ranges = np.where(dist < params.range_min_m, -math.inf, dist)
    ranges[ranges > params.range_max_m] = math.inf
    if params.dropout_probability > 0.0:
        lost = rng.random(params.beams) < params.dropout_probability
        ranges[lost] = DROPOUT_VALUES[params.dropout_value]
    return SimulatedScan(params.angle_min, params.angle_increment, ranges.astype(np.float32))


def as_shape_set(shapes: ShapeSet | Obstacles) -> ShapeSet:
    """``shapes`` itself, or obstacle disks as physical circles (capsules are refused)."""
    if isinstance(shapes, ShapeSet):
        return shapes
    if not shapes.is_finite():
        raise HybridNavError('range sensor: obstacle centres and radii must be finite')
    if shapes.has_segments():
        raise HybridNavError('range sensor: capsules have no physical shape; cast the '
                             "world's physical shapes (World.shapes_at)")
    try:
        return ShapeSet([Circle((float(c[0]), float(c[1])), float(r))
                         for c, r in zip(shapes.centres, shapes.radii)])
    except HybridNavError as exc:
        raise HybridNavError(f'range sensor: {exc}') from None


def visible_centres(pose: Sequence[float], obstacles: Obstacles, params: RangeSensorParams,
                    rng: np.random.Generator) -> Obstacles:
    """Ground-truth (inflated) disks whose surface is within ``range_max_m`` of the laser.

    Capsules of positive length (walls, box sides) are left out: a ``PoseArray`` of centres
    cannot describe them. Occlusion is ignored (the list stands for an ideal obstacle
    detector). Ids and radii are kept; centres get Gaussian noise of
    ``obstacle_noise_sigma_m`` per axis.
    """
    if not obstacles.is_finite():
        raise HybridNavError('range sensor: obstacle centres and radii must be finite')
    origin, _ = _sensor_pose(pose, params)
    gap = np.hypot(obstacles.centres[:, 0] - origin.real, obstacles.centres[:, 1] - origin.imag)
    disks = ~np.any(obstacles.half_axes, axis=1)
    near = (gap - obstacles.radii <= params.range_max_m) & disks
    centres = obstacles.centres[near]
    if params.obstacle_noise_sigma_m > 0.0:
        centres = centres + rng.normal(0.0, params.obstacle_noise_sigma_m, centres.shape)
    ids = [i for i, keep in zip(obstacles.ids, near) if keep]
    return Obstacles(centres, obstacles.radii[near], tuple(ids))


def _sensor_pose(pose: Sequence[float], params: RangeSensorParams) -> tuple[complex, float]:
    """Laser position (x + iy) and heading in odom; rejects a non-finite pose."""
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise HybridNavError(f'range sensor: pose must be three finite numbers, got {pose!r}')
    return params.laser_in_odom(pose)
