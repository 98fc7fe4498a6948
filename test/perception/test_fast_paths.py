"""The shortcuts taken for speed give the results of the work they skip.

* Tracker: a cheap lower bound of the association cost skips the exact shape distance of far
  pairs (perception.tracker._cost_floor); it must never exceed the exact cost.
"""

import numpy as np
import pytest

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
