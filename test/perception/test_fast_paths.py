"""The shortcuts taken for speed give the results of the work they skip.

* Circle fit: residuals are re-evaluated after the Gauss–Newton step only for tiles whose
  decisions the one-step bounds leave open (perception.scan._gauss_newton); forcing the
  re-evaluation for every tile must give the same shapes (classification identical, radii and
  centres within the first-order radius error).
* Splits and merges: only the tiles they make are fitted, the other tiles keep their fits
  (perception.scan._fit_circles); a tile's figures must equal those of the same tile fitted
  among all tiles.
* Tracker: a cheap lower bound of the association cost skips the exact shape distance of far
  pairs (perception.tracker._cost_floor); it must never exceed the exact cost.
"""

import math

import numpy as np
import pytest

from hybrid_nav_ros.perception import scan as scan_module
from hybrid_nav_ros.perception.scan import ScanParams, extract_obstacles
from hybrid_nav_ros.perception.tracker import _cost_floor, _shape_distance

from .lidar import RANGE_MAX, RANGE_MIN, box, cast, circle, increment, segment

RHO = 0.23


def _scenes(rng):
    """Random scenes of disks (legs to pillars), walls and boxes seen from the origin, σ of
    5 mm or 1 cm."""
    for _ in range(60):
        shapes = []
        for _ in range(rng.integers(1, 5)):
            bearing, distance = rng.uniform(-math.pi, math.pi), rng.uniform(0.8, 3.5)
            centre = (distance * math.cos(bearing), distance * math.sin(bearing))
            kind = rng.integers(3)
            if kind == 0:
                shapes.append(circle(centre, rng.choice([rng.uniform(0.03, 0.15),
                                                         rng.uniform(0.15, 1.2)])))
            elif kind == 1:
                yaw = rng.uniform(0, math.pi)
                half = rng.uniform(0.2, 2.0) * complex(math.cos(yaw), math.sin(yaw))
                a, b = complex(*centre) - half, complex(*centre) + half
                shapes.append(segment((a.real, a.imag), (b.real, b.imag)))
            else:
                shapes += box(centre, rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0),
                              rng.uniform(0, math.pi))
        yield cast(shapes, beams=int(rng.choice([360, 720, 1440])),
                   sigma=float(rng.choice([0.005, 0.01])), rng=rng)


def _extract(ranges):
    return extract_obstacles(ranges, -math.pi, increment(len(ranges)), RANGE_MIN, RANGE_MAX,
                             (0.0, 0.0, 0.0), ScanParams(), inflation=RHO)


def test_skipped_residual_evaluation_changes_no_shape(monkeypatch):
    rng = np.random.default_rng(7)
    scans = list(_scenes(rng))
    fast = [_extract(r) for r in scans]
    monkeypatch.setattr(scan_module, '_clear', lambda *args: False)   # always re-evaluate
    exact = [_extract(r) for r in scans]
    for a, b in zip(fast, exact):
        assert (a.circles, a.segments) == (b.circles, b.segments)
        assert np.allclose(a.obstacles.radii, b.obstacles.radii, atol=1e-3)
        assert np.allclose(a.obstacles.centres, b.obstacles.centres, atol=1e-3)
        assert np.array_equal(a.obstacles.half_axes, b.obstacles.half_axes)


@pytest.mark.parametrize('kinds', ['segment-segment', 'disk-segment', 'segment-disk'])
def test_cost_floor_never_exceeds_the_association_cost(kinds):
    rng = np.random.default_rng(len(kinds))
    gate = 0.25
    for _ in range(3000):
        c1, c2 = complex(*rng.uniform(-3, 3, 2)), complex(*rng.uniform(-3, 3, 2))
        h1, h2 = complex(*rng.uniform(-2, 2, 2)), complex(*rng.uniform(-2, 2, 2))
        if kinds == 'disk-segment':
            h1 = 0j
        if kinds == 'segment-disk':
            h2 = 0j
        r1, r2 = rng.uniform(0.1, 1.0, 2)
        floor = _cost_floor(c1, h1, abs(h1), r1, c2, h2, abs(h2), r2, abs(c1 - c2), gate)
        cost = _shape_distance(c1, h1, r1, c2, h2, r2, gate)
        assert floor <= cost + 1e-12


def test_short_arcs_classified_as_with_exact_residuals(monkeypatch):
    # short noisy arcs (4-10 returns) are where the one-step bounds are loosest: the decisions
    # of _classify must still be those of residuals evaluated at the final centre
    rng = np.random.default_rng(3)
    params = ScanParams()
    tiles = []
    for _ in range(400):
        n, radius = int(rng.integers(4, 11)), rng.uniform(0.05, 0.6)
        centre = rng.uniform(1.0, 3.0) * np.exp(1j * rng.uniform(-math.pi, math.pi))
        facing = np.angle(-centre)
        angles = facing + rng.uniform(0.2, 1.2) * np.linspace(-1, 1, n) + rng.uniform(-0.6, 0.6)
        tiles.append(centre + radius * np.exp(1j * angles)
                     + rng.normal(0, rng.choice([0.003, 0.01]), n))
    points = np.concatenate(tiles)
    starts = np.cumsum([0] + [len(t) for t in tiles[:-1]]).tolist()
    sizes = [len(t) for t in tiles]

    def kinds():
        fit = scan_module._fit_tiles(points, starts, sizes, params)
        return fit, [(scan_module._classify(fit, k, params, True),
                      scan_module._classify(fit, k, params, False), fit.good[k])
                     for k in range(len(sizes))]

    fast, fast_kinds = kinds()
    monkeypatch.setattr(scan_module, '_clear', lambda *args: False)
    exact, exact_kinds = kinds()
    assert fast_kinds == exact_kinds
    skipped = sum(a != b for a, b in zip(fast.circle_rms, exact.circle_rms))
    assert skipped > 100                        # the shortcut was taken for most good arcs
    for k, (kind, _, good) in enumerate(exact_kinds):
        if kind == scan_module.CIRCLE:
            assert abs(fast.radius[k] - exact.radius[k]) <= 1e-3


def test_fit_of_some_tiles_equals_their_fit_among_all():
    # the splits and merges fit only the tiles they make and keep the others' fits
    # (perception.scan._fit_circles, _spliced): a tile's figures must not depend on the
    # tiles fitted beside it, for disjoint subsets and for overlapping pairs (merge candidates)
    rng = np.random.default_rng(11)
    params = ScanParams()
    tiles = []
    for _ in range(40):
        n, radius = int(rng.integers(3, 40)), rng.uniform(0.05, 2.0)
        centre = rng.uniform(1.0, 3.0) * np.exp(1j * rng.uniform(-math.pi, math.pi))
        angles = np.angle(-centre) + rng.uniform(0.1, 1.2) * np.linspace(-1, 1, n)
        tiles.append(centre + radius * np.exp(1j * angles) + rng.normal(0, 0.01, n))
    points = np.concatenate(tiles)
    sizes = [len(t) for t in tiles]
    starts = np.cumsum([0] + sizes[:-1]).tolist()
    every = scan_module._fit_circles(points, list(zip(starts, sizes)), params, None)
    rows = list(zip(*scan_module.FIT_COLUMNS(every)))
    for _ in range(20):
        chosen = sorted(rng.choice(len(sizes), int(rng.integers(1, 6)), replace=False).tolist())
        some = scan_module._fit_circles(points, [(starts[k], sizes[k]) for k in chosen],
                                        params, None)
        assert list(zip(*scan_module.FIT_COLUMNS(some))) == [rows[k] for k in chosen]
        pairs = [(starts[k], sizes[k] + sizes[k + 1]) for k in chosen if k + 1 < len(sizes)]
        pairs += [(starts[k + 1], sizes[k + 1] + sizes[k + 2]) for k in chosen
                  if k + 2 < len(sizes)]
        if pairs:
            joined = scan_module._fit_circles(points, pairs, params, None)
            alone = [scan_module._fit_circles(points, [pair], params, None) for pair in pairs]
            assert list(zip(*scan_module.FIT_COLUMNS(joined))) == [
                next(zip(*scan_module.FIT_COLUMNS(fit))) for fit in alone]
