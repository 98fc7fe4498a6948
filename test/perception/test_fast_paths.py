"""The shortcuts taken for speed give the results of the work they skip.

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
from hybrid_nav_ros.perception.scan import ScanParams
from hybrid_nav_ros.perception.tracker import _cost_floor, _shape_distance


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
