"""Lidar scan → obstacle centres with stable ids (SPEC §3.1, §5.2 "Obstacle identity", §9 item 7).

Pipeline of :func:`extract_obstacles`, for one ``sensor_msgs/LaserScan``:

1. Validity per REP-117 (CONVENTIONS §2.4): a beam is a return iff
   ``range_min <= r <= range_max`` (NaN never is); ``-inf`` ("too close to measure") counts as a
   return at ``range_min``, which is conservative; ``+inf`` (no return) is free space. Beam ``i``
   lies at ``angle_min + i*angle_increment`` for ``i < len(ranges)``: the ray count is the
   truth, ``angle_max`` is never read (producers disagree on it).
2. Clustering: consecutive returns whose points are at most ``cluster_gap_m`` (per beam
   step) apart form one cluster; a no-return beam (+inf, beyond range_max) between them
   breaks it, a NaN beam does not (see :func:`_clusters`). On a scan that covers the full
   circle the last and first beams are neighbours too (wrap-around). Clusters with fewer
   than ``min_cluster_points`` points are dropped.
3. Centre of each cluster: least-squares fit of a disk of KNOWN radius R,
   ``min_c Σ (|p_i − c| − R)²``, by Gauss–Newton from the mean of the points pushed back by R
   along the mean bearing; the centre is kept on the far side of the points (mirror guard).
   A cluster that one disk does not explain (a return more than ``split_residual_m`` off the
   fitted circle: e.g. disks whose surfaces are closer than ``cluster_gap_m``) is cut at its
   most concave point and the parts are fitted again; neighbouring parts with nearly the same
   centre are merged back (split and merge, see :func:`_disk_centres`).
4. Laser frame → ``base_link`` (static offset, no tf2) → ``odom`` (robot pose).

:class:`ObstacleTracker` turns per-scan centres (or externally supplied ones, e.g. a
``PoseArray``) into :class:`~..control.geometry.Obstacles` whose ids stay fixed while an
obstacle is seen, so the controller's frozen ℓ (jump G1a) keeps its identity.

Points are complex numbers (x + iy): a rotation is one multiplication, which keeps the hot path
short. At a few hundred returns numpy's per-call overhead, not the per-point work, sets the
cost, so every per-point step is one numpy call for all clusters at once and the per-cluster
algebra (a handful of clusters) is done on Python complex numbers, as is the tracker's
association. Measured on the shared 2-core development machine along the four-obstacle bench
path (median of the best of 15 passes): a 360-beam extraction takes about 50 µs (more than
half of it the disk fit's three Gauss–Newton steps; 1440 beams: about 65 µs), a tracker
update about 8 µs; a scan whose clusters are cut costs one fit and one concavity pass more
per round of cuts (about 2.2x overall for a cluster of three disks).
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .laser import LaserMount
from ..control.params import check_fields, param_field
from ..errors import HybridNavError, ParameterError

FULL_TURN = 2.0 * math.pi
#: Gauss–Newton iterations of the fixed-radius fit. From the pushed-back mean the error shrinks
#: quadratically: measured on arcs of R = 0.5 m seen from 0.7–3.4 m with 2–5 cm range noise, 3
#: steps end within 0.1 mm of the converged fit (4 steps: 10 µm), far below the noise.
FIT_ITERATIONS = 3
#: Levenberg-style damping, relative to n², of the determinant of the 2×2 normal matrix.
FIT_DAMPING = 1e-9
#: Default of ``ScanParams.split_residual_m`` [m]: 5 σ of 2 cm range noise. Measured along the
#: paper_3 path (disks 8 mm apart): one-disk clusters leave at most 3.0 cm noise-free and 7.7 cm
#: with σ = 2 cm (−inf returns counted both ways); clusters of two merged disks leave 19-26 cm.
SPLIT_RESIDUAL_M = 0.1
#: Rounds of splitting: a cluster becomes at most 2**MAX_SPLIT_ROUNDS disks (bounds the cost on
#: walls and other non-disk objects, which are then covered by a chain of disks).
MAX_SPLIT_ROUNDS = 4
#: Length of the chord that measures concavity in :func:`_cut_indices`, in fit radii.
CUT_CHORD_RADII = 1.0
#: Neighbouring parts of a cut cluster whose centres are nearer than this many fit radii are
#: one disk (two distinct disks of radius R have centres about 2R apart).
MERGE_RADII = 0.5


class ScanError(HybridNavError):
    """A scan message that cannot be interpreted (non-finite angles, inverted limits, bad pose)."""


@dataclass(frozen=True)
class ScanParams(LaserMount):
    """Perception parameters of the controller: clustering, disk fit, laser mount, tracking.

    ``dynamic=False`` fields describe the hardware and are read-only ROS parameters; the others
    may be tuned live.
    """

    min_cluster_points: int = param_field(
        3, '1', 'smallest number of consecutive returns that makes an obstacle cluster',
        low=1, high=64)
    cluster_gap_m: float = param_field(
        0.15, 'm', 'largest distance between consecutive returns of one cluster, per beam '
        'step (returns with k NaN beams between them may be (k+1) times as far apart)',
        low=0.0, low_open=True, high=5.0)
    fit_radius_m: float = param_field(
        0.0, 'm', 'radius of the disk the lidar sees, used by the centre fit; 0 = the '
        "controller's b_o (right for the fake sensor). On a real robot set the physical "
        'obstacle radius: b_o also contains the robot radius and margins', low=0.0, high=10.0)
    split_residual_m: float = param_field(
        SPLIT_RESIDUAL_M, 'm', 'a cluster whose fitted circle misses one of its returns by more '
        'than this is taken for several disks and split in two (recursively); about 5x the '
        "lidar's range noise sigma (default: sigma <= 2 cm); 0 disables splitting", low=0.0,
        high=1.0)
    association_radius_m: float = param_field(
        0.0, 'm', 'a detection continues a track iff it lies within this distance of it; '
        '0 = 0.5*b_o (SPEC §5.2)', low=0.0, high=5.0)
    max_nan_fraction: float = param_field(
        0.5, '1', 'sensor failure when more than this fraction of the beams is NaN; '
        '1 disables the check', low=0.0, high=1.0)
    max_missed_scans: int = param_field(
        5, '1', 'a track not seen for more than this many consecutive updates is dropped; '
        'until then it is still reported at its last position', low=0, high=100)
    track_gain: float = param_field(
        0.5, '1', 'low-pass gain of a track centre toward each new detection (SPEC §5.2 allows '
        're-estimating centres only after filtering); 1 = raw detections',
        low=0.0, high=1.0, low_open=True)

    def __post_init__(self) -> None:
        for name in ('min_cluster_points', 'max_missed_scans'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(name, 'expected an integer', value)
        check_fields(self)

    def fit_radius(self, obstacle_radius: float) -> float:
        """R of the centre fit: ``fit_radius_m``, or b_o when it is 0."""
        return self.fit_radius_m if self.fit_radius_m > 0.0 else obstacle_radius

    def association_radius(self, obstacle_radius: float) -> float:
        """Gate of the tracker: ``association_radius_m``, or 0.5·b_o when it is 0."""
        if self.association_radius_m > 0.0:
            return self.association_radius_m
        return 0.5 * obstacle_radius


@dataclass(frozen=True)
class ScanResult:
    """Obstacle centres found in one scan, and the figures a node reports in diagnostics.

    ``failure`` is empty for a usable scan, otherwise the reason the scan must be treated as a
    sensor failure (the controller then stops): an empty ``ranges`` array, or a NaN fraction
    above ``max_nan_fraction``. Centres are still computed from the remaining beams of a
    failed scan, for display only. ``clusters`` counts the kept clusters before splitting: a
    cluster of several nearly touching disks gives one centre per disk.
    """

    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    beams: int = 0
    valid_beams: int = 0
    clusters: int = 0
    nan_fraction: float = 0.0
    failure: str = ''

    @property
    def ok(self) -> bool:
        """True when the scan may be used for control."""
        return not self.failure


def extract_obstacles(ranges: Sequence[float] | np.ndarray, angle_min: float,
                      angle_increment: float, range_min: float, range_max: float,
                      pose: Sequence[float], radius: float, params: ScanParams) -> ScanResult:
    """Centres (odom frame) of the disks of radius ``params.fit_radius(radius)`` in a scan.

    ``pose`` is the robot pose (x, y, yaw) in odom at the scan's stamp; ``radius`` is the
    controller's b_o. A scan with fewer returns than ``min_cluster_points`` (or only +inf)
    simply has no obstacles; an empty or mostly-NaN scan comes back with
    :attr:`ScanResult.failure` set (see there). Raises :class:`ScanError` for a malformed
    header or pose; never returns non-finite centres.
    """
    r = np.asarray(ranges, dtype=float).ravel()
    beams = len(r)
    _check_header(beams, angle_min, angle_increment, range_min, range_max, pose, radius)
    if not beams:
        return ScanResult(failure='empty scan: no beams')
    nan_fraction, too_close, invalid = 0.0, None, None
    if not r.min() >= range_min:            # some beam is NaN, −inf or below range_min
        nan_fraction = np.count_nonzero(np.isnan(r)) / beams
        too_close = r == -math.inf
        if np.count_nonzero(too_close):
            r = np.where(too_close, range_min, r)       # −inf: a return at range_min
        else:
            too_close = None
        invalid = (~(r >= range_min)).nonzero()[0]     # NaN, or finite below range_min
    failure = ''
    if nan_fraction > params.max_nan_fraction:
        failure = (f'sensor failure: {nan_fraction:.0%} of {beams} beams are NaN '
                   f'(max_nan_fraction = {params.max_nan_fraction:g})')
    beam_index = ((r >= range_min) & (r <= range_max)).nonzero()[0]
    points = r[beam_index] * _beam_directions(float(angle_min), float(angle_increment),
                                              beams)[beam_index]
    order, starts, sizes = _clusters(points, beam_index, beams, invalid,
                                     _covers_full_circle(beams, angle_increment), params)
    if order is not None:
        points = points[order]
    if too_close is not None:
        too_close = too_close[beam_index if order is None else beam_index[order]]
    centres, clusters = _disk_centres(points, too_close, starts, sizes,
                                      params.fit_radius(radius), params)
    return ScanResult(_laser_to_odom(centres, pose, params), beams, len(beam_index), clusters,
                      nan_fraction, failure)


def _check_header(beams: int, angle_min: float, angle_increment: float, range_min: float,
                  range_max: float, pose: Sequence[float], radius: float) -> None:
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
    if not (math.isfinite(radius) and radius > 0.0):
        raise ScanError(f'obstacle radius must be finite and > 0, got {radius!r}')


@functools.lru_cache(maxsize=8)
def _beam_directions(angle_min: float, angle_increment: float, beams: int) -> np.ndarray:
    """Unit vectors e^{iθ_i} of the beams, θ_i = angle_min + i·angle_increment (cached)."""
    directions = np.exp(1j * (angle_min + angle_increment * np.arange(beams)))
    directions.setflags(write=False)
    return directions


def _covers_full_circle(beams: int, angle_increment: float) -> bool:
    """True when the beams go all the way round (last beam next to the first).

    Half an increment of slack absorbs float32 angle fields and both ray-count conventions
    (``beams·inc = 2π`` or one duplicated beam).
    """
    return beams * abs(angle_increment) >= FULL_TURN - 0.5 * abs(angle_increment)


def _clusters(points: np.ndarray, beam_index: np.ndarray, beams: int,
              invalid: np.ndarray | None, wraps: bool,
              params: ScanParams) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """Cluster the returns (in beam order); return every cluster, kept or not.

    Return k is beam ``beam_index[k]`` of ``beams``; ``invalid`` are the beams that are
    neither a return nor a no-return (NaN, or finite below range_min; None: there are none);
    on a full circle (``wraps``) the last return is followed by the first. Consecutive returns
    are linked iff no no-return beam (+inf, beyond range_max) lies between them, i.e. every
    beam between them is invalid, and their points are at most ``cluster_gap_m`` per beam
    step apart. Invalid beams in between do not break a link: NaN says nothing about its
    direction (REP-117 "invalid reading"), and breaking on it would split every arc hit by a
    dropout into short fragments that fit badly (measured with 10 % dropouts: 3-10 point
    fragments gave extra centres up to 0.7 m off). Returns the order of the returns cluster
    after cluster (None when that is beam order, i.e. unless the first cluster continues the
    last one round the circle), each cluster's start in it and its size. Clusters below
    ``min_cluster_points`` are returned too: they tile the returns with the others, which
    keeps every per-return step one numpy call, and :func:`_disk_centres` drops their
    centres. Few clusters per scan: their bounds are Python lists until the end.
    """
    count = len(points)
    if count < params.min_cluster_points:
        return None, np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    gap = params.cluster_gap_m
    steps = beam_index[1:] - beam_index[:-1]
    invalid_between, invalid_around = _invalid_between(beam_index, invalid)
    # linked iff all the steps − 1 beams between are invalid, and the points are close; where
    # the first holds, steps = invalid_between + 1 (a scalar when the scan has no invalid beam)
    allowed = invalid_between + 1
    broken = (steps != allowed) | (np.abs(points[1:] - points[:-1]) > gap * allowed)
    breaks = [k + 1 for k in broken.nonzero()[0].tolist()]
    order = None
    # on a full circle the last and the first return are linked like any other pair
    if breaks and wraps and _links_around(points, beam_index, beams, invalid_around, gap):
        # the first cluster continues the last one: move it behind the last
        order = np.arange(breaks[0], breaks[0] + count)
        order[count - breaks[0]:] -= count
        starts = [b - breaks[0] for b in breaks]
    else:
        starts = [0] + breaks
    sizes = [end - start for start, end in zip(starts, starts[1:] + [count])]
    return order, np.array(starts, dtype=int), np.array(sizes, dtype=int)


def _invalid_between(beam_index: np.ndarray,
                     invalid: np.ndarray | None) -> tuple[np.ndarray | int, int]:
    """Invalid beams between consecutive returns, and between the last and (round the
    circle) the first return; 0 when the scan has none (the usual case)."""
    if invalid is None or not len(invalid):
        return 0, 0
    before = invalid.searchsorted(beam_index)
    return before[1:] - before[:-1], before.item(0) + len(invalid) - before.item(-1)


def _links_around(points: np.ndarray, beam_index: np.ndarray, beams: int,
                  invalid_around: int, gap: float) -> bool:
    """True when the last return of a full-circle scan is linked to the first: only invalid
    beams between them (``invalid_around`` of them), at most ``cluster_gap_m`` per beam step
    apart."""
    step = beam_index.item(0) + beams - beam_index.item(-1)
    return (step == invalid_around + 1
            and abs(points.item(-1) - points.item(0)) <= gap * step)


def _disk_centres(points: np.ndarray, too_close: np.ndarray | None, starts: np.ndarray,
                  sizes: np.ndarray, radius: float,
                  params: ScanParams) -> tuple[list[complex], int]:
    """Disk centres of the clusters of ``min_cluster_points`` or more returns, and how many
    such clusters there are (before any cut). Smaller clusters are fitted with the others (at
    no extra numpy call) and dropped here."""
    least = params.min_cluster_points
    clusters = int(np.count_nonzero(sizes >= least))
    if not clusters:
        return [], 0
    centres, sizes = _segment_centres(points, too_close, starts, sizes, radius, params)
    return [c for c, n in zip(centres, sizes) if n >= least], clusters


def _segment_centres(points: np.ndarray, too_close: np.ndarray | None, starts: np.ndarray,
                     sizes: np.ndarray, radius: float,
                     params: ScanParams) -> tuple[list[complex], list[int]]:
    """Disk centres of the clusters, cutting clusters that one disk cannot explain, and the
    number of returns behind each centre.

    Why: disks closer than ``cluster_gap_m`` (paper_3: 8 mm apart) form one cluster, and one
    disk fitted to two lies between them, about b_o off. Rule (split and merge): every
    segment (at first: every cluster) gets the fixed-radius fit of :func:`_fit_disk_centres`;
    a segment whose misfit (:func:`_misfits`) exceeds ``split_residual_m`` and that has at
    least 2·``min_cluster_points`` points is cut in two at its most concave point
    (:func:`_cut_indices`; both parts keep ``min_cluster_points`` or more), and the parts are
    fitted and checked again, for at most :data:`MAX_SPLIT_ROUNDS` rounds. Finally
    neighbouring parts of one cluster whose centres are within :data:`MERGE_RADII`·R are one
    disk cut in the wrong place (or a false split from noise) and are merged back
    (:func:`_merge_parts`). ``too_close`` marks the −inf returns (None: there are none).
    """
    centres, residuals = _fit_disk_centres(points, starts, sizes, radius)
    if params.split_residual_m <= 0.0:
        return centres, sizes.tolist()
    misfit = _misfits(residuals, too_close)
    if not np.count_nonzero(misfit > params.split_residual_m):  # usual: every return fits
        return centres, sizes.tolist()
    split = _to_split(misfit, starts, sizes, params)
    if not split.any():
        return centres, sizes.tolist()
    is_cut = np.zeros(len(starts), dtype=bool)
    reach = _chord_reach(points, 0.5 * CUT_CHORD_RADII * radius)
    for _ in range(MAX_SPLIT_ROUNDS):
        cuts = _cut_indices(points, reach, starts, sizes, split, params.min_cluster_points)
        order = np.argsort(np.concatenate((starts, cuts)), kind='stable')
        starts = np.concatenate((starts, cuts))[order]
        is_cut = np.concatenate((is_cut, np.ones(len(cuts), dtype=bool)))[order]
        sizes = np.diff(np.append(starts, len(points)))
        centres, residuals = _fit_disk_centres(points, starts, sizes, radius)
        split = _to_split(_misfits(residuals, too_close), starts, sizes, params)
        if not split.any():
            break
    merged, merged_sizes = _merge_parts(np.array(centres), sizes, is_cut, MERGE_RADII * radius)
    return merged.tolist(), merged_sizes.tolist()


def _to_split(misfit: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
              params: ScanParams) -> np.ndarray:
    """Segments one disk does not explain (largest per-return ``misfit`` above
    ``split_residual_m``) and that are long enough to give two clusters."""
    return ((np.maximum.reduceat(misfit, starts) > params.split_residual_m)
            & (sizes >= 2 * params.min_cluster_points))


def _misfits(residuals: np.ndarray, too_close: np.ndarray | None) -> np.ndarray:
    """Per return, its distance from its segment's fitted circle.

    ``residuals`` are |p − c| − R of the fit. A too-close return (−inf, placed at range_min;
    marked in ``too_close``, None if there are none) only says the surface is nearer than
    it, so it counts only when it lies outside the circle, ``max(|p − c| − R, 0)``; every
    other return counts ``||p − c| − R|``.
    """
    misfit = np.abs(residuals)
    if too_close is not None:
        misfit[too_close] = np.maximum(residuals[too_close], 0.0)
    return misfit


def _chord_reach(points: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    """For each point, the indices of the points about ``half`` before and after it.

    Distances run along the points, measured sideways (|p|·sin Δθ per step), so that range
    noise does not stretch them; segment bounds are applied by :func:`_cut_indices`.
    """
    step = np.abs((points[1:] * points[:-1].conj()).imag) / np.maximum(
        np.abs(points[:-1]), np.finfo(float).tiny)
    along = np.concatenate(((0.0,), np.cumsum(step)))
    return (np.searchsorted(along, along - half, side='right') - 1,
            np.searchsorted(along, along + half, side='left'))


def _cut_indices(points: np.ndarray, reach: tuple[np.ndarray, np.ndarray], starts: np.ndarray,
                 sizes: np.ndarray, split: np.ndarray, min_points: int) -> np.ndarray:
    """Where to cut each ``split`` segment: at its most concave point (the index of the first
    point of the second part).

    Seen from the sensor a disk bulges toward it, and where two disks meet the surface turns
    away from it. The concavity at point i is its signed distance beyond the chord between
    the points ``reach`` before and after it (:func:`_chord_reach`, R/2 to either side,
    :data:`CUT_CHORD_RADII`; clipped to the segment), positive away from the sensor. A chord
    of about R spans enough surface that range noise of 1-2 cm does not hide the corner
    (measured on the paper_3 path: the cut lands within 5 cm of the true junction in 100 %
    of the clusters with σ = 1 cm and 91 % with 2 cm, against 16 % for a chord of 4 beams).
    Cuts keep ``min_points`` points on either side.
    """
    ends = starts + sizes
    segment = np.repeat(np.arange(len(starts)), sizes)
    first, last = starts[segment], ends[segment] - 1
    before = points[np.maximum(reach[0], first)]
    chord = points[np.minimum(reach[1], last)] - before
    offset = (chord.conjugate() * (points - before)).imag
    sensor_side = (chord.conjugate() * -before).imag
    with np.errstate(divide='ignore', invalid='ignore'):
        concavity = -offset * np.sign(sensor_side) / np.abs(chord)
    concavity[~np.isfinite(concavity)] = np.finfo(float).min     # a zero chord: worst place
    index = np.arange(len(points))
    concavity[(index - first < min_points) | (last + 1 - index < min_points)] = -math.inf
    return np.array([start + int(np.argmax(concavity[start:end]))
                     for start, end in zip(starts[split].tolist(), ends[split].tolist())],
                    dtype=int)


def _merge_parts(centres: np.ndarray, sizes: np.ndarray, is_cut: np.ndarray,
                 distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge each part into its predecessor when a cut separates them and their centres are
    less than ``distance`` apart: the size-weighted mean of a run of such parts, and the
    summed sizes."""
    joins = is_cut[1:] & (np.abs(np.diff(centres)) < distance)
    if not joins.any():
        return centres, sizes
    group = np.cumsum(np.concatenate(((True,), ~joins))) - 1
    weight = np.bincount(group, weights=sizes)
    return (np.bincount(group, weights=sizes * centres.real)
            + 1j * np.bincount(group, weights=sizes * centres.imag)) / weight, weight


def _fit_disk_centres(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray,
                      radius: float) -> tuple[list[complex], np.ndarray]:
    """Least-squares centres of disks of known radius R, one per contiguous cluster, and the
    residuals |p_i − c| − R of the points.

    Minimises Σ_i (|p_i − c| − R)² per cluster by Gauss–Newton. With u_i = (p_i − c)/|p_i − c|
    the step solves (Σ u_i u_iᵀ) δ = g, g = Σ u_i (|p_i − c| − R). In complex numbers
    Σ u uᵀ δ = ½(n δ + S δ̄) with S = Σ u_i², whose solution is
    δ = 2(n g − S ḡ) / (n² − |S|²) (a damping term keeps the denominator positive when all
    u_i are parallel). Initial guess: the cluster mean pushed back by R along its bearing
    from the sensor; after the fit a centre on the sensor's side of the points (the mirror
    solution) is reflected to the far side.

    The sums over the points are numpy (one call per sum for all clusters), the per-cluster
    algebra is on Python complex numbers (a scan has a handful of clusters).

    The residuals are those of the last Gauss–Newton step, i.e. at the centre before it: they
    differ from the residuals at the returned centre by at most the length of that step
    (≲ 1 mm on a single disk, see :data:`FIT_ITERATIONS`), and cost nothing extra.
    """
    counts = sizes.tolist()
    totals = np.add.reduceat(points, starts).tolist()
    means = [total / n for total, n in zip(totals, counts)]
    bearings = [m / abs(m) if m else complex(math.nan, math.nan) for m in means]
    centres = [m + radius * b for m, b in zip(means, bearings)]
    damped_n2 = [(1.0 + FIT_DAMPING) * n * n for n in counts]
    for _ in range(FIT_ITERATIONS):
        offset = points - np.array(centres).repeat(sizes)
        dist = np.abs(offset)
        unit = offset / dist
        units = np.add.reduceat(unit, starts).tolist()
        squares = np.add.reduceat(unit * unit, starts).tolist()
        # g = Σ u_i (|p_i − c| − R) = Σ (p_i − c) − R Σ u_i, as u_i |p_i − c| = p_i − c; the
        # Gauss–Newton step is δ = 2(n g − S ḡ) / ((1 + damping) n² − |S|²)
        gradients = [total - n * c - radius * u
                     for total, n, c, u in zip(totals, counts, centres, units)]
        centres = [c + 2.0 * (n * g - s * g.conjugate()) / (n2 - abs(s) ** 2)
                   for c, n, n2, g, s in zip(centres, counts, damped_n2, gradients, squares)]
    return [_far_side(c, m, b) for c, m, b in zip(centres, means, bearings)], dist - radius


def _far_side(centre: complex, mean: complex, bearing: complex) -> complex:
    """Mirror guard: a centre nearer to the sensor than its points is reflected behind them."""
    along = ((centre - mean) * bearing.conjugate()).real
    return centre - 2.0 * along * bearing if along < 0.0 else centre


def _laser_to_odom(centres: list[complex], pose: Sequence[float],
                   params: ScanParams) -> np.ndarray:
    """Laser frame → base_link (static mount) → odom (robot pose): the finite centres as a
    (k, 2) array. Complex numbers; a handful of centres, so Python scalars."""
    position, yaw = params.laser_in_odom(pose)
    heading = cmath.exp(1j * yaw)
    world = [position + heading * c for c in centres]
    finite = [w for w in world if cmath.isfinite(w)]
    return np.array(finite, dtype=complex).view(float).reshape(-1, 2)
