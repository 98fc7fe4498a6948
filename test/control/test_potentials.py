"""Barrier B (eq. 9), B' (eq. 13) and the attraction V_o (eq. 6–7): closed forms, stability."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.potentials import (attraction, attraction_gradient, barrier,
                                               barrier_derivative)


def test_barrier_matches_closed_form():
    for y in np.linspace(0.01, 0.99, 99):
        assert barrier(y) == pytest.approx((y - 1) ** 2 * math.log(1 / y), rel=1e-12)
        assert barrier_derivative(y) == pytest.approx(
            2 * (y - 1) * math.log(1 / y) - (y - 1) ** 2 / y, rel=1e-12)


def test_derivative_matches_finite_differences():
    h = 1e-7
    for y in np.linspace(0.05, 1.5, 60):
        fd = (barrier(y + h) - barrier(y - h)) / (2 * h)
        assert barrier_derivative(y) == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_continuous_and_flat_at_one():
    """B(1) = B'(1) = 0 and both tend to 0 from below: V_q is C¹ across y = 1."""
    assert barrier(1.0) == 0.0 and barrier_derivative(1.0) == 0.0
    for eps in (1e-3, 1e-6, 1e-9):
        assert abs(barrier(1 - eps)) < 2 * eps ** 3
        assert abs(barrier_derivative(1 - eps)) < 4 * eps ** 2
    assert barrier(1.2) == 0.0 and barrier_derivative(1.7) == 0.0


def test_near_one_is_accurate_without_cancellation():
    """Stable form: at w = 1e-8 the naive ln(1/y) loses digits; ours keeps ~w³."""
    w = 1e-8
    assert barrier(1 - w) == pytest.approx(w ** 3, rel=1e-6)


def test_finite_on_zero_to_two_and_infinite_outside():
    ys = np.concatenate([np.logspace(-320, 0, 400), np.linspace(0.0, 2.0, 2001)[1:]])
    for y in map(float, ys):
        if y <= 0:
            continue
        assert math.isfinite(barrier(y)), y
        assert math.isfinite(barrier_derivative(y)), y
    assert barrier(0.0) == math.inf and barrier(-1.0) == math.inf
    assert barrier_derivative(1e-12) < barrier_derivative(1e-6) < 0


def test_attraction_and_huber_cap():
    x, t = (3.0, 4.0), (0.0, 0.0)
    assert attraction(x, t) == pytest.approx(12.5)
    assert attraction_gradient(x, t) == pytest.approx((3.0, 4.0))
    assert attraction(x, t, cap=1.0) == pytest.approx(5.0 - 0.5)
    assert attraction_gradient(x, t, cap=1.0) == pytest.approx((0.6, 0.8))
    assert attraction_gradient((0.3, 0.4), t, cap=1.0) == pytest.approx((0.3, 0.4))
