"""Wedge geometry (controller.md §3.3–3.4): signed distance d̃_q, its gradient, margin δ."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.geometry import (ObstacleFrame, Obstacles, wedge_boundary,
                                             wedge_distance, wedge_distance_local)
from hybrid_nav_ros.errors import HybridNavError

R_S = 0.6          # robot profile: b_o + δ = 0.5 + 0.1
BO, DELTA = 0.5, 0.1
coord = st.floats(-3.0, 3.0, allow_nan=False)


def polyline_distance(p: np.ndarray, line: np.ndarray) -> float:
    """Exact distance from p to a polyline (brute force over its segments)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    s = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.einsum('ij,ij->i', ab, ab), 0, 1)
    return float(np.min(np.hypot(*(a + s[:, None] * ab - p).T)))


def in_dilated_cone(y: np.ndarray, q: int, cone_samples: np.ndarray) -> bool:
    """Brute-force membership of H_q = C0_q ⊕ r_s B: some sampled cone point within r_s."""
    pts = cone_samples * np.array([1.0, 1.0 if q == 1 else -1.0])
    return bool(np.min(np.hypot(*(pts - y).T)) <= R_S)


@pytest.fixture(scope='module')
def cone_samples() -> np.ndarray:
    """Dense samples of C0_1 = {y2 >= |y1|} within the test window."""
    g = np.linspace(-5, 5, 801)
    yy1, yy2 = np.meshgrid(g, np.linspace(0, 5, 401))
    mask = yy2 >= np.abs(yy1)
    return np.column_stack([yy1[mask], yy2[mask]])


@pytest.mark.parametrize('q', [1, 2])
def test_gradient_matches_finite_differences(q):
    rng = np.random.default_rng(1)
    frame = ObstacleFrame.toward((1.0, 2.0), (4.0, 3.0))
    h = 1e-6
    checked = 0
    for x in rng.uniform(-2, 4, size=(400, 2)):
        d, g = wedge_distance(x, frame, q, R_S)
        y = frame.to_local(x)
        z1, z2 = y[0], (1 if q == 1 else -1) * y[1]
        if min(abs(abs(z1) - abs(z2)), abs(z1)) < 1e-3:     # skip branch borders (kinks)
            continue
        fd = [(wedge_distance(x + e, frame, q, R_S)[0] - wedge_distance(x - e, frame, q, R_S)[0])
              / (2 * h) for e in (np.array([h, 0]), np.array([0, h]))]
        assert fd == pytest.approx(g, abs=1e-6)
        assert math.hypot(*g) == pytest.approx(1.0, abs=1e-12)
        checked += 1
    assert checked > 300


@pytest.mark.parametrize('q', [1, 2])
def test_signed_distance_matches_brute_force(q, cone_samples):
    frame = ObstacleFrame.toward((0.0, 0.0), (5.0, 0.0))      # local = world
    boundary = wedge_boundary(frame, q, R_S, arm_length=8.0, n_arc=4000)
    rng = np.random.default_rng(2)
    for y in rng.uniform(-2.5, 2.5, size=(300, 2)):
        d, _ = wedge_distance_local(y, q, R_S)
        assert abs(d) == pytest.approx(polyline_distance(y, boundary), abs=2e-6)
        if abs(d) > 0.02:                                     # sampling resolution ~ 0.009
            assert (d < 0) == in_dilated_cone(y, q, cone_samples)


@settings(max_examples=300, deadline=None)
@given(coord, coord, st.sampled_from([1, 2]))
def test_allowed_set_keeps_delta_from_the_ball(y1, y2, q):
    """Every point of W_q (d̃_q >= 0) is at least δ from the ball ℓ + b_o B (§3.3)."""
    d, g = wedge_distance_local((y1, y2), q, R_S)
    if d >= 0.0:
        assert math.hypot(y1, y2) - BO >= DELTA - 1e-12
    assert math.hypot(*g) == pytest.approx(1.0)


def test_arms_are_the_papers_lines_with_rounded_tip():
    """q = 1 arms: y2 = ±y1 − √2 r_s (b_1 = −√2 r_s); the tip arc is at |y| = r_s."""
    assert wedge_distance_local((3.0, 3.0 - math.sqrt(2) * R_S), 1, R_S)[0] == \
        pytest.approx(0.0, abs=1e-12)
    assert wedge_distance_local((-3.0, 3.0 - math.sqrt(2) * R_S), 1, R_S)[0] == \
        pytest.approx(0.0, abs=1e-12)
    assert wedge_distance_local((0.0, -R_S), 1, R_S)[0] == pytest.approx(0.0, abs=1e-12)
    assert wedge_distance_local((0.0, R_S), 2, R_S)[0] == pytest.approx(0.0, abs=1e-12)
    # mirror images across the obstacle-target line
    assert wedge_distance_local((0.3, 0.7), 1, R_S)[0] == \
        pytest.approx(wedge_distance_local((0.3, -0.7), 2, R_S)[0])


def test_frame_points_e1_at_target():
    frame = ObstacleFrame.toward((1.0, 1.0), (1.0, 3.0))
    assert frame.e1 == pytest.approx((0.0, 1.0))
    assert frame.e2 == pytest.approx((-1.0, 0.0))
    assert frame.to_local((1.0, 2.0)) == pytest.approx((1.0, 0.0))
    assert frame.to_world_point(frame.to_local((0.2, -0.4))) == pytest.approx((0.2, -0.4))


def test_obstacles_validation_and_clearance():
    obs = Obstacles.from_points([(0, 0), (3, 0)], 0.5)
    assert obs.ids == (0, 1)
    assert obs.clearance((1.0, 0.0)) == pytest.approx(0.5)
    assert obs.clearance((0.2, 0.0)) == pytest.approx(-0.3)
    with pytest.raises(ValueError, match='equal lengths'):
        Obstacles(np.zeros((2, 2)), np.zeros(3))
    with pytest.raises(ValueError, match='unique'):
        Obstacles(np.zeros((2, 2)), np.ones(2), (4, 4))


@pytest.mark.parametrize('y', [(5e-324, 5e-324), (-5e-324, 5e-324), (1e-310, 3e-310)])
@pytest.mark.parametrize('q', [1, 2])
def test_gradient_is_unit_even_for_subnormal_offsets(y, q):
    """Found by hypothesis: hypot of subnormals rounds, which bent the apex normal."""
    d, g = wedge_distance_local(y, q, R_S)
    assert d == pytest.approx(-R_S) and math.hypot(*g) == pytest.approx(1.0, abs=1e-12)


def test_capsule_obstacles_measure_distance_to_their_segment():
    caps = Obstacles.from_segments([[0.0, -1.0], [3.0, 0.0]], [[0.0, 1.0], [3.0, 0.0]],
                                   [0.2, 0.5], ids=(7, 9))
    assert caps.has_segments()
    np.testing.assert_allclose(caps.centres, [[0.0, 0.0], [3.0, 0.0]])
    np.testing.assert_allclose(caps.half_axes, [[0.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(caps.segment_starts, [[0.0, -1.0], [3.0, 0.0]])
    # beside the wall, beyond its end, and inside the disk
    np.testing.assert_allclose(caps.distances((1.0, 0.5)), [1.0 - 0.2, 2.0615528 - 0.5],
                               rtol=1e-6)
    np.testing.assert_allclose(caps.distances((0.0, 2.0)), [1.0 - 0.2, math.hypot(3, 2) - 0.5])
    assert caps.clearance((3.1, 0.0)) == pytest.approx(-0.4)


def test_disks_have_zero_half_axes_and_the_disk_clearance():
    disks = Obstacles.from_points([(0.0, 0.0), (2.0, 0.0)], 0.5)
    assert not disks.has_segments()
    np.testing.assert_array_equal(disks.half_axes, np.zeros((2, 2)))
    assert disks.clearance((1.0, 0.0)) == pytest.approx(0.5)
    np.testing.assert_allclose(disks.distances((1.0, 0.0)), [0.5, 0.5])


def test_obstacles_reject_mismatched_or_non_finite_half_axes():
    with pytest.raises(HybridNavError, match='half_axes'):
        Obstacles([[0.0, 0.0]], [0.5], half_axes=np.zeros((2, 2)))
    assert not Obstacles([[0.0, 0.0]], [0.5], half_axes=[[math.inf, 0.0]]).is_finite()
