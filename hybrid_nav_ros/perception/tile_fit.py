"""Line and circle fits of runs of lidar returns, every run in one compiled pass (R3).

A *tile* is a contiguous run of returns (a cluster, or a piece of one after a split). For
each tile :func:`fit_tiles` gives what the classification of perception.scan reads:

* **Line**: the total-least-squares line through the mean m, direction ½·arg Σw²
  (w = p − m), its RMS residual √((Σ|w|² − |Σw²|)/2n) (the smaller eigenvalue of the scatter
  matrix) and its largest residual max |Im((p − m)·conj(direction))|.
* **Circle**: Kåsa's algebraic fit in centred coordinates (solve Σ w wᵀ z = ½ Σ w|w|², centre
  m + z), refined by ``iterations`` Gauss–Newton steps on the geometric error
  Σ(|p − c| − r)², then the residuals evaluated exactly at the final centre: r = mean |p − c|,
  the largest | |p − c| − r | and their RMS. Good when the centre is finite, r ≤ r_max and the
  centre lies behind the returns, Re((c − m)·conj(m)) > 0 (the surface bulges toward the
  sensor at the origin).

Gauss–Newton with r eliminated: with u_i = (p_i − c)/|p_i − c| and ū their mean, the
residual f_i = |p_i − c| − r̄ has the Jacobian ū − u_i in c, so the step solves
(Σ u uᵀ − n ū ūᵀ) δ = Σ u_i f_i = Σ p_i − n c − r̄ Σ u_i. In complex numbers the matrix acts as
δ ↦ ½(a δ + B δ̄), a = n(1 − |ū|²), B = Σ u_i² − n ū², whence δ = 2(a g − B ḡ)/(a² − |B|²),
Levenberg-damped by ``damping``·n². A tile without an algebraic circle (collinear returns:
NaN centre) starts from 2m, a point behind its mean.

Points are complex numbers (x + iy) in the laser frame. Each tile's figures depend on its
own returns only (the splits and merges of perception.scan refit just the tiles they make).
"""

from __future__ import annotations

import cmath
import math

import numpy as np

from ..compiled import kernel

#: Columns of the complex output of :func:`fit_tiles`.
MEAN, DIRECTION, CENTRE = range(3)
#: Columns of the real output of :func:`fit_tiles` (GOOD: 1.0 or 0.0).
LINE_MISFIT, LINE_RMS, RADIUS, CIRCLE_MISFIT, CIRCLE_RMS, GOOD = range(6)


@kernel
def fit_tiles(points: np.ndarray, starts: np.ndarray, sizes: np.ndarray, r_max: float,
              iterations: int, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Line and circle fits of the tiles ``points[starts[k]:starts[k] + sizes[k]]``.

    Returns a complex (tiles, 3) array (columns MEAN, DIRECTION, CENTRE) and a real
    (tiles, 6) array (LINE_MISFIT, LINE_RMS, RADIUS, CIRCLE_MISFIT, CIRCLE_RMS, GOOD).
    """
    tiles = starts.shape[0]
    shapes = np.empty((tiles, 3), dtype=np.complex128)
    figures = np.empty((tiles, 6))
    for k in range(tiles):
        run = points[starts[k]:starts[k] + sizes[k]]
        mean, direction, centre, line_rms = _algebraic(run)
        for _ in range(iterations):
            centre = _gauss_newton_step(run, centre, damping)
        radius, misfit, rms = _circle_residuals(run, centre)
        good = (cmath.isfinite(centre) and radius <= r_max
                and ((centre - mean) * mean.conjugate()).real > 0.0)
        shapes[k, MEAN], shapes[k, DIRECTION], shapes[k, CENTRE] = mean, direction, centre
        figures[k, LINE_MISFIT] = _line_misfit(run, mean, direction)
        figures[k, LINE_RMS], figures[k, RADIUS] = line_rms, radius
        figures[k, CIRCLE_MISFIT], figures[k, CIRCLE_RMS] = misfit, rms
        figures[k, GOOD] = 1.0 if good else 0.0
    return shapes, figures


@kernel
def _algebraic(run: np.ndarray) -> tuple[complex, complex, complex, float]:
    """Mean, line direction, Kåsa centre (2·mean when the returns are collinear) and line
    RMS residual of one tile, from its centred moments Σw², Σ|w|², Σ w|w|²."""
    n = run.shape[0]
    mean = run.sum() / n
    s2, m2, t = 0j, 0.0, 0j
    for i in range(n):
        w = run[i] - mean
        ww = w.real * w.real + w.imag * w.imag
        s2 += w * w
        m2 += ww
        t += w * ww
    size2 = abs(s2)
    line_rms = math.sqrt(max(m2 - size2, 0.0) / (2.0 * n))
    direction = cmath.sqrt(s2 / size2) if size2 > 0.0 else 1.0 + 0j
    det = m2 * m2 - size2 * size2          # 4·det Σ w wᵀ: 0 for collinear points
    if det > 1e-12 * m2 * m2:
        return mean, direction, mean + (m2 * t - s2 * t.conjugate()) / det, line_rms
    return mean, direction, 2.0 * mean, line_rms


@kernel
def _gauss_newton_step(run: np.ndarray, centre: complex, damping: float) -> complex:
    """One damped Gauss–Newton step on Σ(|p − c| − r̄)² (module docstring)."""
    n = run.shape[0]
    total, unit_sum, unit_square, dist_sum = 0j, 0j, 0j, 0.0
    for i in range(n):
        offset = run[i] - centre
        dist = abs(offset)
        unit = offset / dist
        total += run[i]
        unit_sum += unit
        unit_square += unit * unit
        dist_sum += dist
    r = dist_sum / n
    g = total - n * centre - r * unit_sum
    a = n - (unit_sum.real * unit_sum.real + unit_sum.imag * unit_sum.imag) / n
    b = unit_square - unit_sum * unit_sum / n
    den = a * a - (b.real * b.real + b.imag * b.imag) + damping * n * n
    return centre + 2.0 * (a * g - b * g.conjugate()) / den


@kernel
def _circle_residuals(run: np.ndarray, centre: complex) -> tuple[float, float, float]:
    """r̄ = mean |p − c|, the largest | |p − c| − r̄ | and the RMS of |p − c| − r̄."""
    n = run.shape[0]
    dist_sum, square_sum, highest, lowest = 0.0, 0.0, -math.inf, math.inf
    for i in range(n):
        dist = abs(run[i] - centre)
        dist_sum += dist
        square_sum += dist * dist
        highest = max(highest, dist)
        lowest = min(lowest, dist)
    r = dist_sum / n
    return r, max(highest - r, r - lowest), math.sqrt(max(square_sum / n - r * r, 0.0))


@kernel
def _line_misfit(run: np.ndarray, mean: complex, direction: complex) -> float:
    """Largest distance of a return from the line through ``mean`` along ``direction``."""
    worst, across = 0.0, direction.conjugate()
    for i in range(run.shape[0]):
        worst = max(worst, abs(((run[i] - mean) * across).imag))
    return worst


#: Flags of :func:`refute_seen_through`'s ``edge`` array: the return starts / ends its cluster.
FIRST_OF_CLUSTER, LAST_OF_CLUSTER = 1, 2


@kernel
def refute_seen_through(shapes: np.ndarray, figures: np.ndarray, starts: np.ndarray,
                        sizes: np.ndarray, ranges: np.ndarray, beam: np.ndarray,
                        edge: np.ndarray, angle_min: float, increment: float, wraps: bool,
                        range_min: float, tolerance: float) -> None:
    """Mark a good circle not good (``figures[k, GOOD]`` = 0, in place) when a beam beside
    its tile passes through it, deeper than ``tolerance``, and sees farther than where it
    would enter the disk: free space where the disk would be, so no disk is there.

    A flat face with one return of the next surface (a box's far corner, the wall behind a
    box) fits a circle of 1 m within the tolerance, yet the beams beside it see through that
    circle by 0.3–0.6 m; the beams beside a real disk graze it at most (its silhouette lies
    between the last return and the next beam), and a beam stopped nearer (an occluder)
    refutes nothing. The beam beside a tile's end return is looked at only when that return
    ends its cluster on that side (``edge`` flags per return, ``beam`` its beam number in
    ``ranges``): inside a cluster it is a return of the same surface. A NaN beam says
    nothing; past the end of a scan that is not a full circle (``wraps``) there is none;
    −inf is a return at ``range_min``.
    """
    count = ranges.shape[0]
    for k in range(starts.shape[0]):
        if figures[k, GOOD] == 0.0:
            continue
        centre, radius = shapes[k, CENTRE], figures[k, RADIUS]
        for end in range(2):
            i = starts[k] if end == 0 else starts[k] + sizes[k] - 1
            if not edge[i] & (FIRST_OF_CLUSTER if end == 0 else LAST_OF_CLUSTER):
                continue
            b = beam[i] + (-1 if end == 0 else 1)
            if b < 0 or b >= count:
                if not wraps:
                    continue
                b %= count
            seen = ranges[b]
            if math.isnan(seen):
                continue
            if seen == -math.inf:
                seen = range_min
            angle = angle_min + b * increment
            local = centre * complex(math.cos(angle), -math.sin(angle))   # the ray's frame
            depth = radius - abs(local.imag)
            if depth > tolerance and local.real > 0.0 and seen > local.real - math.sqrt(
                    depth * (2.0 * radius - depth)) + tolerance:
                figures[k, GOOD] = 0.0
                break
