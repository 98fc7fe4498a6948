"""Fake range sensor: exact ray casting against obstacle disks (REP-117 special values).

Used by the range-sensor node to publish a ``sensor_msgs/LaserScan`` (and the ground-truth
obstacle centres in range) from the simulated robot pose, so that the controller's real
perception path (:mod:`.scan`) runs in simulation. Disks are solid: a sensor inside a disk
reads 0 on every beam, i.e. "too close" (−inf).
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


def cast_scan(pose: Sequence[float], obstacles: Obstacles, params: RangeSensorParams,
              rng: np.random.Generator) -> SimulatedScan:
    """Ranges (float32) from the laser at robot ``pose`` (x, y, yaw in odom) to the disks.

    Exact first intersection of every beam with every disk; then Gaussian range noise on the
    hits; then REP-117 encoding: below ``range_min_m`` → −inf, beyond ``range_max_m`` or no hit
    → +inf; then each beam is independently lost with ``dropout_probability`` and reads
    ``dropout_value``. Raises :class:`HybridNavError` for a non-finite pose or obstacles.
    """
    origin, heading = _sensor_pose(pose, obstacles, params)
    angles = params.angle_min + params.angle_increment * np.arange(params.beams)
    dist = _first_hits(origin, np.exp(1j * (heading + angles)), obstacles)
    hit = np.isfinite(dist)
    if params.range_noise_sigma_m > 0.0:
        dist[hit] += rng.normal(0.0, params.range_noise_sigma_m, np.count_nonzero(hit))
    ranges = np.where(dist < params.range_min_m, -math.inf, dist)
    ranges[ranges > params.range_max_m] = math.inf
    if params.dropout_probability > 0.0:
        lost = rng.random(params.beams) < params.dropout_probability
        ranges[lost] = DROPOUT_VALUES[params.dropout_value]
    return SimulatedScan(params.angle_min, params.angle_increment, ranges.astype(np.float32))


def visible_centres(pose: Sequence[float], obstacles: Obstacles, params: RangeSensorParams,
                    rng: np.random.Generator) -> Obstacles:
    """Ground-truth obstacles whose surface is within ``range_max_m`` of the laser.

    Occlusion is ignored (the list stands for an ideal obstacle detector). Ids and radii are
    kept; centres get Gaussian noise of ``obstacle_noise_sigma_m`` per axis.
    """
    origin, _ = _sensor_pose(pose, obstacles, params)
    gap = np.hypot(obstacles.centres[:, 0] - origin.real, obstacles.centres[:, 1] - origin.imag)
    near = gap - obstacles.radii <= params.range_max_m
    centres = obstacles.centres[near]
    if params.obstacle_noise_sigma_m > 0.0:
        centres = centres + rng.normal(0.0, params.obstacle_noise_sigma_m, centres.shape)
    ids = [i for i, keep in zip(obstacles.ids, near) if keep]
    return Obstacles(centres, obstacles.radii[near], tuple(ids))


def _sensor_pose(pose: Sequence[float], obstacles: Obstacles,
                 params: RangeSensorParams) -> tuple[complex, float]:
    """Laser position (x + iy) and heading in odom; rejects non-finite input."""
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise HybridNavError(f'range sensor: pose must be three finite numbers, got {pose!r}')
    if not obstacles.is_finite():
        raise HybridNavError('range sensor: obstacle centres and radii must be finite')
    return params.laser_in_odom(pose)


def _first_hits(origin: complex, directions: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Distance along each unit direction to the nearest disk surface (+inf if none).

    For the ray s + t·d and a disk (o, ρ), with w = o − s: t = b − √(b² − (|w|² − ρ²)) where
    b = d·w; the ray hits iff the discriminant is ≥ 0 and b > 0. Inside a disk t = 0.
    """
    if not len(obstacles):
        return np.full(len(directions), math.inf)
    w = (obstacles.centres[:, 0] + 1j * obstacles.centres[:, 1]) - origin
    excess = np.abs(w) ** 2 - obstacles.radii ** 2
    b = (directions.conj()[:, None] * w[None, :]).real
    disc = b * b - excess
    hits = (disc >= 0.0) & (b > 0.0)
    t = np.where(hits, b - np.sqrt(np.where(hits, disc, 0.0)), math.inf)
    t[:, excess <= 0.0] = 0.0
    return t.min(axis=1)
