"""Lidar scan → obstacle capsules: circles and wall segments of the physical surface (R3).

Pipeline of :func:`extract_obstacles`, for one ``sensor_msgs/LaserScan``:

1. Validity per REP-117 (controller.md §8.4): a beam is a return iff
   ``range_min <= r <= range_max`` (NaN never is); ``-inf`` ("too close to measure") counts as a
   return at ``range_min``; ``+inf`` (no return) is free space. Beam ``i`` lies at
   ``angle_min + i*angle_increment`` for ``i < len(ranges)``: the ray count is the truth,
   ``angle_max`` is never read (producers disagree on it).
2. Clustering: consecutive returns whose points are at most ``cluster_gap_m`` per beam step
   apart form one cluster. Invalid beams (NaN, finite below range_min) between them never break
   it; up to ``max_dropout_beams`` no-return beams (+inf, beyond range_max) do not either: a
   real lidar drops single beams on dark or shiny surfaces, and a dropout must not split an arc
   into fragments (:func:`_clusters`). On a full-circle scan the last and first beams are
   neighbours too. Clusters of fewer than ``min_cluster_points`` returns are dropped.
3. Shapes (:func:`_fit_shapes`): each cluster is a *circle* or one or more *segments* of the
   physical surface the lidar sees, decided by the test of :func:`_classify`, with split and
   merge for clusters that neither explains (two touching disks, a box corner).
4. Laser frame → ``base_link`` (static offset, no tf2) → ``odom`` (robot pose), and the
   inflation ρ = robot radius + margin: a circle of fitted radius r_i becomes the disk
   ``{c_i} ⊕ (r_i + ρ)·B̄``, a segment S_i the capsule ``S_i ⊕ ρ·B̄``
   (:class:`~..control.geometry.Obstacles`, REAL_WORLD R1).

Safe by construction: every circle passes through the returns it was fitted to (its radius is
fitted, never configured) and every segment lies on them, so the capsule always contains the
seen surface grown by ρ, whatever the parameters; there is no radius setting that could put a
centre deeper than the surface.

Points are complex numbers (x + iy). At a few hundred returns numpy's per-call overhead, not
the per-point work, sets the cost, so the fits of all tiles are one compiled pass
(:mod:`.tiles`), the other per-point steps one numpy call for all clusters, and the
per-cluster logic (a handful) is on Python scalars. Work per scan is bounded: the first fit
covers every return once, each of the :data:`MAX_SPLIT_ROUNDS` split rounds fits only the
pieces it cuts, each merge pass fits only its candidate pairs (:func:`_fit_circles`), so no
return is fitted more than 1 + MAX_SPLIT_ROUNDS times before the merges.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .laser import LaserMount
from .lidar_fit import (STAT_CIRCLES, STAT_CLUSTERS, STAT_FITTED_RETURNS, STAT_NAN_BEAMS,
                        STAT_SEGMENTS, FitSettings, beam_directions, packed_settings, perceive)
from ..control.geometry import Obstacles
from ..control.params import check_fields, param_field
from ..errors import HybridNavError, ParameterError

FULL_TURN = 2.0 * math.pi
#: Gauss–Newton steps of the circle fit after the algebraic (Kåsa) start; the residuals are
#: then evaluated at the final centre. Measured against the converged fit with σ = 1 cm on
#: partial arcs (1440 beams): one step leaves < 0.2 mm for r ≥ 0.3 m, 3 mm at r = 0.1 m and
#: 13 mm on 5 cm legs (a 2nd step: 3 mm), within the radius tolerances; each step is one
#: more compiled pass over the returns.
FIT_ITERATIONS = 1
#: Levenberg damping of the 2×2 Gauss–Newton system, relative to the squared point count.
FIT_DAMPING = 1e-9
#: Rounds of splitting (iterative end-point fit): a cluster becomes at most 2**MAX_SPLIT_ROUNDS
#: pieces, which bounds the cost on clutter.
MAX_SPLIT_ROUNDS = 5


class ScanError(HybridNavError):
    """A scan message that cannot be interpreted (non-finite angles, inverted limits, bad pose)."""


@dataclass(frozen=True)
class ScanParams(LaserMount):
    """Perception parameters of the controller: clustering, shape fit, laser mount, tracking.

    ``dynamic=False`` fields describe the hardware and are read-only ROS parameters; the others
    may be tuned live. The inflation ρ is not a field: the pipeline takes it from the
    controller's robot radius + margin, so the two can never disagree.
    """

    min_cluster_points: int = param_field(
        3, '1', 'smallest number of consecutive returns that makes an obstacle cluster',
        low=1, high=64)
    cluster_gap_m: float = param_field(
        0.15, 'm', 'largest distance between consecutive returns of one cluster, per beam '
        'step (returns with k beams between them may be (k+1) times as far apart)',
        low=0.0, low_open=True, high=5.0)
    max_dropout_beams: int = param_field(
        2, '1', 'no-return beams (+inf, beyond range_max) between two returns that do not '
        'break their cluster (lidar dropouts inside an arc); NaN beams never break one',
        low=0, high=16)
    r_min_m: float = param_field(
        0.02, 'm', 'smallest radius of a fitted circle: thinner objects (legs, posts) are '
        'grown to it', low=0.0, low_open=True, high=1.0)
    r_max_m: float = param_field(
        1.5, 'm', 'largest radius of a fitted circle: a cluster whose circle fit is larger '
        '(curved walls) is covered by segments', low=0.0, low_open=True, high=10.0)
    circle_residual_m: float = param_field(
        0.05, 'm', 'a circle explains a cluster iff every return is within this of it; '
        "about 5x the lidar's range noise sigma", low=0.0, low_open=True, high=1.0)
    line_residual_m: float = param_field(
        0.05, 'm', 'a cluster is flat (a segment) iff every return is within this of its '
        "least-squares line; about 5x the lidar's range noise sigma", low=0.0, low_open=True,
        high=1.0)
    min_segment_length_m: float = param_field(
        0.3, 'm', 'a flat cluster shorter than this is a small circle (a leg, a post) whose '
        'radius the arc does not determine; at most 2*r_max_m', low=0.0, high=20.0)
    merge_angle_rad: float = param_field(
        0.1, 'rad', 'segments whose directions differ by at most this, that lie on one line '
        '(within line_residual_m) and whose capsules overlap, are merged into one',
        low=0.0, high=0.5 * math.pi)
    association_radius_m: float = param_field(
        0.0, 'm', 'a detection continues a track iff the distance between their shapes is '
        'within this; 0 = 0.5*b_o (docs/controller.md §5.2)', low=0.0, high=5.0)
    max_nan_fraction: float = param_field(
        0.5, '1', 'sensor failure when more than this fraction of the beams is NaN; '
        '1 disables the check', low=0.0, high=1.0)
    max_missed_scans: int = param_field(
        5, '1', 'a track not seen for more than this many consecutive updates is dropped; '
        'until then it is still reported at its last position', low=0, high=100)
    track_gain: float = param_field(
        0.5, '1', 'alpha of the alpha-beta track filter: gain of a track centre and radius '
        'toward each new detection (docs/controller.md §5.2: centres re-estimated only after '
        'filtering); 1 = raw detections', low=0.0, high=1.0, low_open=True)
    velocity_gain: float = param_field(
        0.15, '1', 'beta of the alpha-beta track filter: gain of the velocity estimate '
        '(about alpha^2/(2-alpha)); 0 = no velocity estimate', low=0.0, high=1.0)
    max_detections: int = param_field(
        128, '1', 'detections per tracker update; beyond this many the farthest from the '
        'robot are ignored (bounds the tracking work)', low=1)

    def __post_init__(self) -> None:
        for name in ('min_cluster_points', 'max_dropout_beams', 'max_missed_scans',
                     'max_detections'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(name, 'expected an integer', value)
        check_fields(self)
        if not self.r_min_m < self.r_max_m:
            raise ParameterError('r_min_m', f'needs r_min_m < r_max_m = {self.r_max_m:g}',
                                 self.r_min_m)
        if not self.min_segment_length_m <= 2.0 * self.r_max_m:
            raise ParameterError(
                'min_segment_length_m', f'needs min_segment_length_m <= 2*r_max_m = '
                f'{2.0 * self.r_max_m:g}: a shorter flat cluster becomes a circle through its '
                'end points, which needs a radius of at least half its length',
                self.min_segment_length_m)

    def check_inflation(self, inflation: float) -> None:
        """Reject tolerances that could leave a return outside its capsule (R1).

        A fitted shape may pass up to ``circle_residual_m`` / ``line_residual_m`` inside a
        return it explains, and its capsule extends ρ beyond it: with a tolerance ≥ ρ the
        controller could keep less than nothing from a seen surface. Raises
        :class:`ParameterError` naming the field; ρ = 0 (inflation applied elsewhere, e.g.
        the shipped sensor's pre-grown disks) is not checked.
        """
        if not inflation > 0.0:
            return
        for name in ('circle_residual_m', 'line_residual_m'):
            if not getattr(self, name) < inflation:
                raise ParameterError(
                    name, f'must be below the inflation rho = robot radius + margin = '
                    f'{inflation:g} m: a return may lie this far outside its fitted shape',
                    getattr(self, name))

    def association_radius(self, obstacle_radius: float) -> float:
        """Gate of the tracker: ``association_radius_m``, or 0.5·b_o when it is 0."""
        if self.association_radius_m > 0.0:
            return self.association_radius_m
        return 0.5 * obstacle_radius


@dataclass(frozen=True)
class ScanResult:
    """Obstacles found in one scan, and the figures a node reports in diagnostics.

    ``obstacles`` are capsules in odom: circles (half axis 0, radius r_i + ρ) and segments
    (radius ρ), ids 0..k−1 in scan order (the tracker gives the lasting ids). ``failure`` is
    empty for a usable scan, otherwise the reason the scan must be treated as a sensor failure
    (the controller then stops): an empty ``ranges`` array, or a NaN fraction above
    ``max_nan_fraction``; shapes are still computed from the remaining beams of a failed scan,
    for display only. ``clusters`` counts the kept clusters before splitting; ``circles`` and
    ``segments`` the shapes. ``returns`` (n, 2) are every return in odom (REP-117: finite
    ranges in [range_min, range_max], −inf placed at range_min on its beam, the nearest it can
    be: the conservative choice), the raw points the collision gate keeps clear of.
    """

    obstacles: Obstacles = field(default_factory=Obstacles)
    beams: int = 0
    valid_beams: int = 0
    clusters: int = 0
    nan_fraction: float = 0.0
    failure: str = ''
    circles: int = 0
    segments: int = 0
    returns: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def ok(self) -> bool:
        """True when the scan may be used for control."""
        return not self.failure

    @property
    def centres(self) -> np.ndarray:
        """Centres (k, 2) of the shapes (a segment's midpoint), odom frame."""
        return self.obstacles.centres


def extract_obstacles(ranges: Sequence[float] | np.ndarray, angle_min: float,
                      angle_increment: float, range_min: float, range_max: float,
                      pose: Sequence[float], params: ScanParams, *,
                      inflation: float) -> ScanResult:
    """Capsules (odom frame) of the physical surfaces in a scan, grown by ``inflation`` (ρ).

    ``pose`` is the robot pose (x, y, yaw) in odom at the scan's stamp; ``inflation`` is
    ρ = robot radius + safety margin [m] (≥ 0), added to every fitted radius. A scan with fewer
    returns than ``min_cluster_points`` (or only +inf) simply has no obstacles; an empty or
    mostly-NaN scan comes back with :attr:`ScanResult.failure` set. Raises :class:`ScanError`
    for a malformed header, pose or inflation, or residual tolerances not below ρ
    (:meth:`ScanParams.check_inflation`); never returns non-finite shapes.
    """
    r = np.asarray(ranges, dtype=float).ravel()
    beams = len(r)
    _check_header(beams, angle_min, angle_increment, range_min, range_max, pose, inflation)
    if inflation > 0.0 and not (params.circle_residual_m < inflation
                                and params.line_residual_m < inflation):
        try:
            params.check_inflation(inflation)
        except ParameterError as err:
            raise ScanError(str(err)) from None
    if not beams:
        return ScanResult(failure='empty scan: no beams')
    position, yaw = params.laser_in_odom(pose)
    returns, centres, halves, radii, stats = perceive(
        r, beam_directions(float(angle_min), float(angle_increment), beams), float(range_min),
        float(range_max), float(angle_min), float(angle_increment),
        _covers_full_circle(beams, angle_increment), position, cmath.exp(1j * yaw),
        _settings(params, float(inflation)))
    nan_fraction = stats[STAT_NAN_BEAMS] / beams
    failure = ''
    if nan_fraction > params.max_nan_fraction:
        failure = (f'sensor failure: {nan_fraction:.0%} of {beams} beams are NaN '
                   f'(max_nan_fraction = {params.max_nan_fraction:g})')
    obstacles = Obstacles.trusted(centres, radii, tuple(range(len(radii))), halves)
    return ScanResult(obstacles, beams, stats[STAT_FITTED_RETURNS],
                      stats[STAT_CLUSTERS], nan_fraction, failure,
                      stats[STAT_CIRCLES], stats[STAT_SEGMENTS], returns)


def _settings(params: ScanParams, inflation: float) -> np.ndarray:
    """The kernels' view of the parameters, packed; kept with the (immutable) params object
    per inflation, as Obstacles.memo keeps per-scan figures: they change only when set live,
    and hashing the dataclass for a cache lookup costs more than the rest of the call."""
    kept = params.__dict__.setdefault('_packed_settings', {})
    packed = kept.get(inflation)
    if packed is None:
        packed = kept[inflation] = _packed(params, inflation)
    return packed


def _packed(params: ScanParams, inflation: float) -> np.ndarray:
    """:func:`_settings` computed."""
    return packed_settings(FitSettings(
        params.r_min_m, params.r_max_m, params.circle_residual_m, params.line_residual_m,
        params.min_segment_length_m, params.min_cluster_points, params.merge_angle_rad,
        MAX_SPLIT_ROUNDS, FIT_ITERATIONS, FIT_DAMPING, inflation, params.cluster_gap_m,
        params.max_dropout_beams))


def _check_header(beams: int, angle_min: float, angle_increment: float, range_min: float,
                  range_max: float, pose: Sequence[float], inflation: float) -> None:
    """Reject scans whose beams cannot be placed or whose limits make no sense."""
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment)):
        raise ScanError(f'scan angles must be finite (angle_min={angle_min!r}, '
                        f'angle_increment={angle_increment!r})')
    if beams > 1 and angle_increment == 0.0:
        raise ScanError(f'angle_increment is 0 for a scan of {beams} beams')
    if not (math.isfinite(range_min) and math.isfinite(range_max)
            and 0.0 <= range_min <= range_max):
        raise ScanError(f'needs finite 0 <= range_min <= range_max (got range_min={range_min!r},'
                        f' range_max={range_max!r})')
    if len(pose) != 3 or not all(map(math.isfinite, pose)):
        raise ScanError(f'robot pose must be three finite numbers (x, y, yaw), got {pose!r}')
    if not (math.isfinite(inflation) and inflation >= 0.0):
        raise ScanError(f'inflation (robot radius + margin) must be finite and >= 0, '
                        f'got {inflation!r}')


def _covers_full_circle(beams: int, angle_increment: float) -> bool:
    """True when the beams go all the way round (last beam next to the first).

    Half an increment of slack absorbs float32 angle fields and both ray-count conventions
    (``beams·inc = 2π`` or one duplicated beam).
    """
    return beams * abs(angle_increment) >= FULL_TURN - 0.5 * abs(angle_increment)
