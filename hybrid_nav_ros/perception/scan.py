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
import operator
from dataclasses import dataclass, field, fields
from typing import Sequence

import numpy as np

from .laser import LaserMount
from .returns import INVALID_AROUND, NAN_BEAMS, TOO_CLOSE_BEAMS, beam_directions, scan_returns
from .tiles import (CIRCLE, FIRST_OF_CLUSTER, LAST_OF_CLUSTER, SEGMENT, SMALL, classify_tile,
                    fit_tiles, refute_seen_through, split_tiles)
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
#: Largest sin of half the angular width used for the silhouette radius (keeps it finite).
MAX_SILHOUETTE_SIN = 0.95
#: Least sin of the angle at which two pieces meet to count as a box's corner (45°): pieces
#: of one disk seen from afar (a flat piece beside three returns) meet at a shallower angle.
CORNER_SIN = math.sin(math.pi / 4)
ROUND = {CIRCLE, SMALL}
#: Fewest returns whose circle residual can confirm a fitted radius: a circle has three
#: parameters, so it passes through any three returns exactly (RMS 0). Three nearly
#: collinear returns (a box side seen edge-on) gave exact circles of 0.8–1.1 m, closing the gap
#: beside the box; a CIRCLE of fewer returns is therefore kept only up to the radius a SMALL
#: circle of the same returns would get (:func:`_circle`), else it is that small circle.
RESOLVING_RETURNS = 4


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


@dataclass
class _Shapes:
    """Shapes in the laser frame, in scan order: circles (centre, radius) and segments (a, b)."""

    circles: list[tuple[int, complex, float]] = field(default_factory=list)
    segments: list[tuple[int, complex, complex]] = field(default_factory=list)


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
    points, beam_index, too_close, breaks, counts = scan_returns(
        r, beam_directions(float(angle_min), float(angle_increment), beams), float(range_min),
        float(range_max), params.cluster_gap_m, params.max_dropout_beams)
    nan_fraction = counts.item(NAN_BEAMS) / beams
    failure = ''
    if nan_fraction > params.max_nan_fraction:
        failure = (f'sensor failure: {nan_fraction:.0%} of {beams} beams are NaN '
                   f'(max_nan_fraction = {params.max_nan_fraction:g})')
    position, yaw = params.laser_in_odom(pose)
    returns = (position + cmath.exp(1j * yaw) * points).view(float).reshape(-1, 2)
    wraps = _covers_full_circle(beams, angle_increment)
    order, starts, sizes = _clusters(points, beam_index, beams, breaks.tolist(),
                                     counts.item(INVALID_AROUND), wraps, params)
    if order is not None:
        points, beam_index, too_close = points[order], beam_index[order], too_close[order]
    least = params.min_cluster_points
    clusters = len([n for n in sizes if n >= least])
    shapes = _Shapes()
    if clusters:
        keep = np.repeat(np.array(sizes) >= least, sizes) if clusters < len(sizes) else None
        if counts.item(TOO_CLOSE_BEAMS):
            keep = _fit_returns(too_close.view(bool), sizes, least, keep)
        if keep is not None:                 # keep the tiling contiguous
            sizes = [n for n in np.add.reduceat(keep, np.array(starts)).tolist() if n]
            points, beam_index, starts = points[keep], beam_index[keep], [0] * len(sizes)
            for k in range(1, len(sizes)):
                starts[k] = starts[k - 1] + sizes[k - 1]
        edge = np.zeros(len(points), dtype=np.uint8)
        edge[starts] = FIRST_OF_CLUSTER
        edge[[s + n - 1 for s, n in zip(starts, sizes)]] |= LAST_OF_CLUSTER
        sight = _Sight(r, beam_index, edge, float(angle_min), float(angle_increment), wraps,
                       float(range_min))
        shapes = _fit_shapes(points, starts, sizes, abs(float(angle_increment)), params,
                             float(inflation), sight)
    obstacles = _laser_to_odom(shapes, pose, params, float(inflation))
    return ScanResult(obstacles, beams, len(beam_index), clusters, nan_fraction, failure,
                      len(shapes.circles), len(shapes.segments), returns)


def _fit_returns(too_close: np.ndarray, sizes: list[int], least: int,
                 keep: np.ndarray | None) -> np.ndarray:
    """Which returns the shapes are fitted to, when some are −inf (too close to measure).

    A −inf return only says that the surface is nearer than range_min; placed at range_min,
    a run of them is an arc around the sensor that no physical shape has (measured on
    paper_3 at close range: 90 of them turned two disks into circles of 1–1.3 m and flat
    segments). So a cluster's −inf returns are left out of its fit when it has at least
    ``least`` other returns (the fit of the real surface extends into that direction);
    a cluster of nothing but −inf returns keeps them. Returns the mask of kept returns
    (combined with ``keep``, the mask of kept clusters, if given).
    """
    real = ~too_close
    real_count = np.add.reduceat(real, np.concatenate(((0,), np.cumsum(sizes)[:-1])))
    mask = real | np.repeat(real_count < least, sizes)
    return mask if keep is None else mask & keep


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


def _clusters(points: np.ndarray, beam_index: np.ndarray, beams: int, breaks: list[int],
              invalid_around: int, wraps: bool,
              params: ScanParams) -> tuple[np.ndarray | None, list[int], list[int]]:
    """Cluster the returns (in beam order); return every cluster, kept or not.

    Return k is beam ``beam_index[k]`` of ``beams``; ``breaks`` are the returns that do not
    continue the one before (:func:`.returns.scan_returns`: consecutive returns ``steps``
    beams apart are linked iff at most ``max_dropout_beams`` of the beams between them are
    no-returns, +inf or beyond range_max, and their points are at most ``cluster_gap_m·steps``
    apart; invalid beams never break a link: NaN says nothing about its direction, REP-117
    "invalid reading"). A short no-return run is a dropout when the returns on either side
    are that close: were it a real opening, it would be at most ``cluster_gap_m·steps`` wide,
    and joining across it only adds obstacle. On a full circle (``wraps``) the last return is
    followed by the first, with ``invalid_around`` invalid beams between them. Returns the
    order of the returns cluster after cluster (None when that is beam order, i.e. unless the
    first cluster continues the last one round the circle), each cluster's start in it and
    its size.
    """
    count = len(points)
    if count < params.min_cluster_points:
        return None, [], []
    order = None
    # on a full circle the last and the first return are linked like any other pair
    if breaks and wraps and _links_around(points, beam_index, beams, invalid_around, params):
        # the first cluster continues the last one: move it behind the last
        order = np.arange(breaks[0], breaks[0] + count)
        order[count - breaks[0]:] -= count
        starts = [b - breaks[0] for b in breaks]
    else:
        starts = [0] + breaks
    sizes = [end - start for start, end in zip(starts, starts[1:] + [count])]
    return order, starts, sizes


def _links_around(points: np.ndarray, beam_index: np.ndarray, beams: int,
                  invalid_around: int, params: ScanParams) -> bool:
    """True when the last return of a full-circle scan is linked to the first (the rule of
    :func:`_clusters` across the seam)."""
    step = beam_index.item(0) + beams - beam_index.item(-1)
    return (step - 1 - invalid_around <= params.max_dropout_beams
            and abs(points.item(-1) - points.item(0)) <= params.cluster_gap_m * step)


# -- shapes ---------------------------------------------------------------------------------------
@dataclass
class _Fit:
    """Per tile (a contiguous run of returns): its circle and line fits, as Python lists."""

    starts: list[int]
    sizes: list[int]
    first: list[complex]            # first and last return
    last: list[complex]
    mean: list[complex]
    direction: list[complex]        # unit direction of the least-squares line
    line_misfit: list[float]        # largest distance of a return from that line
    line_rms: list[float]           # RMS distance from that line
    centre: list[complex]           # circle (NaN centre: no circle)
    radius: list[float]
    circle_misfit: list[float]      # largest | |p − c| − r |
    circle_rms: list[float]         # RMS of |p − c| − r
    good: list[bool]                # circle finite, r <= r_max_m, centre behind the returns


#: The columns (one list per field) of a :class:`_Fit`, in field order.
FIT_COLUMNS = operator.attrgetter(*(f.name for f in fields(_Fit)))


@dataclass
class _Sight:
    """What the beams beside each tile saw: the free-space test of a circle (R3,
    :func:`.tiles.refute_seen_through`).

    ``ranges`` holds every beam's range (+inf: no return, NaN: no information), ``beam`` the
    beam number of each return in the order of the fitted points, ``edge`` whether each
    return starts / ends its cluster (FIRST_OF_CLUSTER, LAST_OF_CLUSTER flags)."""

    ranges: np.ndarray
    beam: np.ndarray
    edge: np.ndarray
    angle_min: float
    increment: float
    wraps: bool
    range_min: float


def _fit_circles(points: np.ndarray, tiles: list[tuple[int, int]], params: ScanParams,
                 sight: _Sight | None) -> _Fit:
    """Circle and line fits of ``tiles`` (start, size: runs of ``points``, not necessarily
    all of them, possibly overlapping) in one compiled pass (:func:`.tiles.fit_tiles`:
    total-least-squares line, Kåsa's circle refined by :data:`FIT_ITERATIONS` Gauss–Newton
    steps, residuals at the final centre), with the circles the scan sees through marked
    not good (:func:`.tiles.refute_seen_through`), as the Python lists :func:`_classify`
    and the shape builders read.

    A tile's fit depends on its own returns only, so a split or a merge fits just the tiles
    it makes and keeps the fits of the others (:func:`_spliced`).
    """
    starts = [s for s, _ in tiles]
    sizes = [n for _, n in tiles]
    start_arr, size_arr = np.array(starts, dtype=np.int64), np.array(sizes, dtype=np.int64)
    shapes, figures = fit_tiles(points, start_arr, size_arr, params.r_max_m, FIT_ITERATIONS,
                                FIT_DAMPING)
    if sight is not None:
        refute_seen_through(shapes, figures, start_arr, size_arr, sight.ranges, sight.beam,
                            sight.edge, sight.angle_min, sight.increment, sight.wraps,
                            sight.range_min, params.circle_residual_m)
    return _fit_lists(points, starts, sizes, shapes, figures)


def _fit_lists(points: np.ndarray, starts: list[int], sizes: list[int], shapes: np.ndarray,
               figures: np.ndarray) -> _Fit:
    """The :class:`_Fit` (Python lists) of the compiled fits of tiles ``starts``/``sizes``."""
    mean, direction, centre = shapes.T.tolist()
    line_misfit, line_rms, radius, circle_misfit, circle_rms, good = figures.T.tolist()
    ends = points[starts + [s + n - 1 for s, n in zip(starts, sizes)]].tolist()
    count = len(starts)
    return _Fit(starts, sizes, ends[:count], ends[count:], mean, direction, line_misfit,
                line_rms, centre, radius, circle_misfit, circle_rms, [g > 0.0 for g in good])


def _spliced(old: _Fit, new: _Fit, order: list[int]) -> _Fit:
    """The fit whose tile j is tile ``order[j]`` of old's tiles followed by new's (both fits of
    tiles of one scan)."""
    rows = list(zip(*FIT_COLUMNS(old))) + list(zip(*FIT_COLUMNS(new)))   # one tuple per tile
    return _Fit(*map(list, zip(*map(rows.__getitem__, order))))


def _fit_shapes(points: np.ndarray, starts: list[int], sizes: list[int], increment: float,
                params: ScanParams, inflation: float, sight: _Sight) -> _Shapes:
    """Circles and segments (laser frame) of the clusters: split, classify, merge.

    Every tile (at first: every cluster) is classified by :func:`_classify`; a tile that is
    neither a circle nor flat is split in two (:func:`.tiles.cut_index`: at its most
    concave return, else iterative end-point fit), for at most :data:`MAX_SPLIT_ROUNDS`
    rounds (:func:`.tiles.split_tiles`, compiled). Then adjacent pieces of one cluster
    that one circle explains are merged back (:func:`_merge_circles`), adjacent segment
    pieces meet at their corner (:func:`_join_corners`) and collinear segments whose capsules
    overlap are merged (:func:`_merge_segments`), so a straight wall is one capsule.
    """
    tile_starts, tile_sizes, owners, tile_kinds, shapes, figures = split_tiles(
        points, np.array(starts, dtype=np.int64), np.array(sizes, dtype=np.int64),
        sight.ranges, sight.beam, sight.edge, sight.angle_min, sight.increment, sight.wraps,
        sight.range_min, params.r_max_m, params.circle_residual_m, params.line_residual_m,
        params.min_segment_length_m, params.min_cluster_points, MAX_SPLIT_ROUNDS,
        FIT_ITERATIONS, FIT_DAMPING)
    fit = _fit_lists(points, tile_starts.tolist(), tile_sizes.tolist(), shapes, figures)
    kinds, cluster = tile_kinds.tolist(), owners.tolist()
    if len(kinds) > len(starts) and ROUND & set(kinds):
        fit, kinds, cluster = _merge_circles(points, fit, kinds, cluster, params, sight)
    kinds = _corner_fragments(fit, kinds, cluster, params)
    shapes = _Shapes()
    segments: list[int] = []
    for k, kind in enumerate(kinds):
        if kind in ROUND:
            shapes.circles.append((fit.starts[k], *_circle(fit, k, kind, increment, params)))
        else:
            segments.append(k)
    if segments:
        shapes.segments = _merge_segments(
            fit, _join_corners(fit, segments, cluster, params), params, inflation)
    return shapes


def _corner_fragments(fit: _Fit, kinds: list[int], cluster: list[int],
                      params: ScanParams) -> list[int]:
    """``kinds`` with every flat round tile that meets a neighbouring SEGMENT of its cluster
    at a corner turned into a SEGMENT: the face of a box (or a wall) seen at a grazing angle.

    Seen edge-on, a face shows a few returns beside the corner: a flat run shorter than
    ``min_segment_length_m`` (SMALL), or one whose few returns a circle fits a little better
    than the line (CIRCLE of 4–8 returns, r ≈ 0.1–0.25 m; a CIRCLE of three returns stays:
    the silhouette edge of a disk seen from 2.5 m beside a flat piece of its arc looks the
    same, :func:`_fragment_kind`). As a circle its disk bulges sideways past the chord's ends
    into the free space beside the box (measured at the 0.9 m gap between two boxes: up to
    15 cm past the side, and more once merged with that side), where the robot is meant to
    pass. The corner test is :func:`_join_corners`' (the
    lines cross within 3·line_residual_m of the return where the tiles were cut), the corner
    must be convex (:func:`_convex`: two disks side by side meet at a concave junction) and
    the tile flat (every return within ``line_residual_m`` of its line), so round objects
    stay circles. The segment lies on its returns: the capsule still contains the seen
    surface grown by ρ.
    """
    out = list(kinds)
    for k in range(len(kinds) - 1):
        j = k + 1
        if cluster[j] != cluster[k] or SEGMENT not in (kinds[k], kinds[j]):
            continue
        fragment = j if kinds[k] == SEGMENT else k
        if not (_fragment_kind(fit, fragment, kinds[fragment])
                and _flat(fit, fragment, params)):
            continue
        left, right = _segment_ends(fit, k), _segment_ends(fit, j)
        corner = _crossing(*left, *right)
        if corner is not None and abs(corner - fit.first[j]) <= 3.0 * params.line_residual_m \
                and _convex(left, right):
            out[fragment] = SEGMENT
    return out


def _convex(left: tuple[complex, complex], right: tuple[complex, complex]) -> bool:
    """Do two consecutive pieces (laser frame, the sensor at 0) meet at a convex corner, the
    corner of a box seen from outside? Their lines cross at :data:`CORNER_SIN` or more (two
    pieces of one arc meet at a shallow angle), and each piece's far end lies beyond the
    other's line from the sensor (at a concave junction, two disks side by side or a room's
    inner corner, it lies on the sensor's side)."""
    u, v = left[1] - left[0], right[1] - right[0]
    if abs((u.conjugate() * v).imag) < CORNER_SIN * abs(u) * abs(v):
        return False

    def beyond(line: tuple[complex, complex], point: complex) -> bool:
        a, b = line
        side = ((b - a).conjugate() * (point - a)).imag
        sensor = ((b - a).conjugate() * -a).imag
        return side * sensor < 0.0

    return beyond(left, right[1]) and beyond(right, left[0])


def _fragment_kind(fit: _Fit, k: int, kind: int) -> bool:
    """May tile k be a face seen edge-on: SMALL, or a CIRCLE of at least RESOLVING_RETURNS
    returns (three returns fit any circle exactly, and a disk's silhouette edge gives them)."""
    return kind == SMALL or (kind == CIRCLE and fit.sizes[k] >= RESOLVING_RETURNS)


def _flat(fit: _Fit, k: int, params: ScanParams) -> bool:
    """Every return of tile k within ``line_residual_m`` of the tile's least-squares line."""
    return fit.line_misfit[k] <= params.line_residual_m


def _classify(fit: _Fit, k: int, params: ScanParams, splittable: bool) -> int:
    """CIRCLE, SMALL, SEGMENT or SPLIT for tile k (:func:`.tiles.classify_tile`)."""
    return classify_tile(fit.good[k], fit.circle_misfit[k], fit.line_misfit[k],
                         fit.line_rms[k], fit.circle_rms[k], fit.sizes[k],
                         abs(fit.last[k] - fit.first[k]), splittable,
                         params.circle_residual_m, params.line_residual_m,
                         params.min_segment_length_m, params.min_cluster_points)


def _merge_circles(points: np.ndarray, fit: _Fit, kinds: list[int], cluster: list[int],
                   params: ScanParams,
                   sight: _Sight | None = None) -> tuple[_Fit, list[int], list[int]]:
    """Merge adjacent pieces of one cluster that a single circle explains.

    The splits cut a disk wherever its returns are farthest from a chord, so one disk may end
    up in several pieces, and a piece near its silhouette edge may be nearly flat (a SEGMENT).
    Adjacent pairs of pieces of which at least one is round are fitted as one tile and stay
    joined iff that fit is round by :func:`_classify`: pairs (0, 1), (2, 3), … and, when none
    of those joins, pairs (1, 2), (3, 4), …; repeated while some join is accepted (each
    accepted join removes a piece, so it ends). Both sets of pairs are fitted in one call.
    """
    while True:
        count = len(kinds)
        candidates = [[k for k in range(offset, count - 1, 2)
                       if (kinds[k] in ROUND or kinds[k + 1] in ROUND)
                       and cluster[k] == cluster[k + 1]] for offset in (0, 1)]
        pairs = candidates[0] + candidates[1]
        if not pairs:
            return fit, kinds, cluster
        joined = _fit_circles(points, [(fit.starts[k], fit.sizes[k] + fit.sizes[k + 1])
                                       for k in pairs], params, sight)
        # splittable=True: a join is kept only when one circle explains it (SPLIT is not round)
        accepted = {}
        for j, k in enumerate(pairs):
            if j == len(candidates[0]) and accepted:
                break                                   # pairs (1, 2), … only when none joined
            if _classify(joined, j, params, True) in ROUND:
                accepted[k] = count + j
        if not accepted:
            return fit, kinds, cluster
        order, owners, k = [], [], 0
        while k < count:
            order.append(accepted.get(k, k))
            owners.append(cluster[k])
            k += 2 if k in accepted else 1
        fit, cluster = _spliced(fit, joined, order), owners
        kinds = [_classify(fit, j, params, False) for j in range(len(order))]


def _circle(fit: _Fit, k: int, kind: int, increment: float,
            params: ScanParams) -> tuple[complex, float]:
    """Centre and radius of the circle of tile k, clamped to [r_min_m, r_max_m].

    A CIRCLE keeps its fit; a radius below r_min_m is grown to it keeping the nearest point of
    the circle (the surface the sensor sees) in place, so the centre moves back. A CIRCLE of
    fewer than :data:`RESOLVING_RETURNS` returns keeps its fit only up to the SMALL radius
    below, else it is built as a SMALL tile (its exact fit is not confirmed by any residual).
    A SMALL tile (a short flat arc, :func:`_classify`) does not determine r: any radius whose
    sagitta over the chord L stays within the line tolerance ε fits, i.e. r ≥ L²/(8ε) + ε/2.
    We take the side that keeps more clearance, the LARGER of that bound and of the
    silhouette radius r = d·s/(1 − s), s = sin(α/2), of a disk seen at distance d across the
    tile's angular width α widened by one beam on each side (its true edges lie between the
    last return and the next beam), capped at r_max_m; the circle passes through the chord's
    end points and its centre lies behind them, so the seen surface stays where it was seen.
    """
    if kind == CIRCLE and fit.sizes[k] >= RESOLVING_RETURNS:
        return _grown(fit.centre[k], fit.radius[k], params.r_min_m)
    first, last, mean, d = fit.first[k], fit.last[k], fit.mean[k], fit.direction[k]
    a = mean + ((first - mean) * d.conjugate()).real * d       # chord ends on the line
    b = mean + ((last - mean) * d.conjugate()).real * d
    half = 0.5 * abs(b - a)
    tol = params.line_residual_m
    width = abs(cmath.phase(last * first.conjugate())) + 2.0 * increment
    s = min(math.sin(0.5 * width), MAX_SILHOUETTE_SIN)
    near = min(abs(first), abs(last), abs(mean))
    radius = max(half * half / (2.0 * tol) + 0.5 * tol, near * s / (1.0 - s), half)
    radius = min(max(radius, params.r_min_m), params.r_max_m)
    if kind == CIRCLE and fit.radius[k] <= radius:
        return _grown(fit.centre[k], fit.radius[k], params.r_min_m)
    mid = 0.5 * (a + b)
    normal = 1j * d if (1j * d * mid.conjugate()).real > 0.0 else -1j * d
    return mid + math.sqrt(max(radius * radius - half * half, 0.0)) * normal, radius


def _grown(centre: complex, radius: float, r_min: float) -> tuple[complex, float]:
    """A fitted circle, its radius grown to at least ``r_min`` keeping its point nearest the
    sensor (the seen surface) in place: the centre moves back along its bearing."""
    if radius >= r_min:
        return centre, radius
    return centre + (r_min - radius) * (centre / abs(centre)), r_min


def _segment_ends(fit: _Fit, k: int) -> tuple[complex, complex]:
    """End points of tile k's segment: its first and last return projected on its line."""
    mean, d = fit.mean[k], fit.direction[k]
    return (mean + ((fit.first[k] - mean) * d.conjugate()).real * d,
            mean + ((fit.last[k] - mean) * d.conjugate()).real * d)


def _join_corners(fit: _Fit, segments: list[int], cluster: list[int],
                  params: ScanParams) -> list[list]:
    """Segment pieces [tile, a, b]; consecutive pieces of one cluster meet at the crossing of
    their lines when it lies within 3·line_residual_m of the return where they were cut (a
    corner of a box or a room), else keep their own end points."""
    pieces = [[k, *_segment_ends(fit, k)] for k in segments]
    for left, right in zip(pieces, pieces[1:]):
        k, j = left[0], right[0]
        if j != k + 1 or cluster[j] != cluster[k]:
            continue
        corner = _crossing(left[1], left[2], right[1], right[2])
        if corner is not None and abs(corner - fit.first[j]) <= 3.0 * params.line_residual_m:
            left[2] = right[1] = corner
    return pieces


def _crossing(a: complex, b: complex, c: complex, d: complex) -> complex | None:
    """Intersection of the lines ab and cd (None when parallel)."""
    u, v = b - a, d - c
    den = (u.conjugate() * v).imag
    if abs(den) <= 1e-12 * abs(u) * abs(v):
        return None
    return a + u * ((c - a).conjugate() * v).imag / den


def _merge_segments(fit: _Fit, pieces: list[list], params: ScanParams,
                    inflation: float) -> list[tuple[int, complex, complex]]:
    """Merge collinear segments whose capsules overlap (R2: a straight wall is ONE capsule).

    Segments i, j merge when their directions differ by at most ``merge_angle_rad``, both end
    points of each lie within ``line_residual_m`` of the other's line, and the distance between
    the segments is at most 2ρ (their capsules S ⊕ ρ·B̄ overlap). Merging is transitive
    (union-find over the pairs). A merged segment lies on the line through the end points of
    its members fitted by least squares, between the extreme projections of those end points.
    """
    count = len(pieces)
    parent = list(range(count))
    for i in range(count):
        for j in range(i + 1, count):
            if _collinear(pieces[i][1:], pieces[j][1:], params, inflation):
                parent[_root(parent, j)] = _root(parent, i)
    groups: dict[int, list[list]] = {}
    for i, piece in enumerate(pieces):
        groups.setdefault(_root(parent, i), []).append(piece)
    out = []
    for members in groups.values():
        start = fit.starts[members[0][0]]
        if len(members) == 1:
            out.append((start, members[0][1], members[0][2]))
        else:
            out.append((start, *_span(members)))
    return out


def _root(parent: list[int], i: int) -> int:
    """Union-find root with path halving."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _collinear(s: list[complex], t: list[complex], params: ScanParams,
               inflation: float) -> bool:
    """The merge test of :func:`_merge_segments` for segments s = (a, b) and t = (c, d)."""
    u, v = s[1] - s[0], t[1] - t[0]
    if not (abs(u) > 0.0 and abs(v) > 0.0):
        return False
    angle = abs(math.asin(max(-1.0, min(1.0, (u.conjugate() * v).imag / (abs(u) * abs(v))))))
    if angle > params.merge_angle_rad:
        return False
    tol = params.line_residual_m
    if max(abs(((p - s[0]) * u.conjugate()).imag) / abs(u) for p in t) > tol \
            or max(abs(((p - t[0]) * v.conjugate()).imag) / abs(v) for p in s) > tol:
        return False
    return segment_gap(s[0], s[1], t[0], t[1]) <= 2.0 * inflation + 1e-9


def segment_gap(a: complex, b: complex, c: complex, d: complex) -> float:
    """Distance between the segments [a, b] and [c, d] (0 when they cross); points allowed."""
    if _crossing(a, b, c, d) is not None and _straddles(a, b, c, d) and _straddles(c, d, a, b):
        return 0.0
    return min(_point_segment(a, c, d), _point_segment(b, c, d),
               _point_segment(c, a, b), _point_segment(d, a, b))


def _straddles(a: complex, b: complex, c: complex, d: complex) -> bool:
    """True when c and d lie on different sides of (or on) the line ab."""
    u = b - a
    return ((c - a) * u.conjugate()).imag * ((d - a) * u.conjugate()).imag <= 0.0


def _point_segment(p: complex, a: complex, b: complex) -> float:
    """Distance from p to the segment [a, b]."""
    u = b - a
    length2 = (u * u.conjugate()).real
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((p - a) * u.conjugate()).real / length2))
    return abs(p - (a + t * u))


def _span(members: list[list]) -> tuple[complex, complex]:
    """The segment covering collinear members: least-squares line through their end points
    (weighted by length), from the smallest to the largest projection of those points."""
    ends = [p for m in members for p in m[1:]]
    weights = [abs(m[2] - m[1]) + 1e-9 for m in members for _ in (0, 1)]
    total = sum(weights)
    mean = sum(w * p for w, p in zip(weights, ends)) / total
    s2 = sum(w * (p - mean) ** 2 for w, p in zip(weights, ends))
    d = cmath.exp(0.5j * cmath.phase(s2)) if s2 else 1.0 + 0j
    along = [((p - mean) * d.conjugate()).real for p in ends]
    return mean + min(along) * d, mean + max(along) * d


def _laser_to_odom(shapes: _Shapes, pose: Sequence[float], params: ScanParams,
                   inflation: float) -> Obstacles:
    """Laser frame → base_link (static mount) → odom (robot pose), inflated by ρ: circles as
    disks of radius r + ρ, segments as capsules of radius ρ, in scan order; non-finite shapes
    (none are expected) are dropped. A handful of shapes: Python complex numbers."""
    position, yaw = params.laser_in_odom(pose)
    heading = cmath.exp(1j * yaw)
    if shapes.segments:
        items = sorted([(start, c, 0j, r + inflation) for start, c, r in shapes.circles]
                       + [(start, 0.5 * (a + b), 0.5 * (b - a), inflation)
                          for start, a, b in shapes.segments], key=lambda item: item[0])
        centres = [position + heading * c for _, c, _, _ in items]
        halves = [heading * h for _, _, h, _ in items]
        radii = [r for _, _, _, r in items]
    else:
        centres = [position + heading * c for _, c, _ in shapes.circles]
        halves = []
        radii = [r + inflation for _, _, r in shapes.circles]
    if not cmath.isfinite(sum(centres) + sum(halves)):     # NaN and ±inf propagate
        keep = [k for k, c in enumerate(centres)
                if cmath.isfinite(c) and (not halves or cmath.isfinite(halves[k]))]
        centres, radii = [centres[k] for k in keep], [radii[k] for k in keep]
        halves = [halves[k] for k in keep] if halves else []
    return Obstacles.trusted(np.array(centres, dtype=complex).view(float).reshape(-1, 2),
                             np.array(radii, dtype=float), tuple(range(len(radii))),
                             np.array(halves, dtype=complex).view(float).reshape(-1, 2)
                             if shapes.segments else None)
