"""Capsule wedge geometry (REAL_WORLD R2): H_q = S ⊕ C0_q ⊕ r_s·B̄, its exact signed distance
d̃_q and unit gradient, the bisector frame and the target's feasibility, checked against
brute force and against the disk formulas of controller.md §3.4."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.geometry import (CapsuleWedge, ObstacleFrame, capsule_extra_margin,
                                             capsule_extra_margin_toward, capsule_extra_margins,
                                             capsule_figures, capsule_frame,
                                             capsule_wedge_distance_local, cone_side,
                                             nearest_on_segment, segment_distances,
                                             wedge_distance_local)

R_S = 0.28
ARM = 60.0                     # truncation of the cone arms in the brute force (far away)
ANGLES = np.linspace(0.0, 2.0 * math.pi, 1440, endpoint=False)

coord = st.floats(-4.0, 4.0, allow_nan=False)
half = st.floats(-2.0, 2.0, allow_nan=False)


def brute_polygon(h, q: int) -> np.ndarray:
    """∂(S ⊕ C0_q ⊕ r_s·B̄), truncated far away, as the convex hull of sampled points.

    S ⊕ X = conv((a + X) ∪ (b + X)) for convex X, so the circles of radius r_s around the
    two end points and around the far points of both cone arms span the set (to the
    truncation). Independent of the closed form under test.
    """
    s = cone_side(q)
    circle = R_S * np.column_stack((np.cos(ANGLES), np.sin(ANGLES)))
    arms = ARM * np.array([[0.0, 0.0], [-1.0, s], [1.0, s]]) / math.sqrt(2.0)
    ends = np.array([[-h[0], -h[1]], [h[0], h[1]]])
    pts = (ends[:, None, None, :] + arms[None, :, None, :] + circle[None, None, :, :])
    return convex_hull(pts.reshape(-1, 2))


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain; counter-clockwise vertices."""
    pts = sorted(map(tuple, np.round(points, 12)))

    def half_hull(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half_hull(pts), half_hull(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def brute_signed_distance(poly: np.ndarray, y) -> tuple[float, np.ndarray]:
    """Signed distance to the convex polygon (negative inside) and the nearest boundary point."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum('ij,ij->i', y - a, ab) / np.einsum('ij,ij->i', ab, ab), 0.0, 1.0)
    near = a + t[:, None] * ab
    dist = np.hypot(*(y - near).T)
    k = int(dist.argmin())
    inside = np.all(ab[:, 0] * (y[1] - a[:, 1]) - ab[:, 1] * (y[0] - a[:, 0]) >= 0.0)
    return (-dist[k] if inside else dist[k]), near[k]


@settings(max_examples=150, deadline=None)
@given(y=st.tuples(coord, coord), h=st.tuples(half, half), q=st.sampled_from([1, 2]))
def test_capsule_distance_and_gradient_match_a_sampled_boundary(y, h, q):
    d, g = capsule_wedge_distance_local(y, h, q, R_S)
    brute, near = brute_signed_distance(brute_polygon(h, q), np.array(y))
    assert d == pytest.approx(brute, abs=5e-5)
    assert math.hypot(*g) == pytest.approx(1.0, abs=1e-9)     # subnormal half axes: 5e-12
    if brute > 0.01:                              # outside H_q: ∇d̃ = (y − P(y))/|y − P(y)|
        direction = (np.array(y) - near) / brute
        np.testing.assert_allclose(g, direction, atol=2e-3)


@settings(max_examples=150, deadline=None)
@given(y=st.tuples(coord, coord), h=st.tuples(half, half), q=st.sampled_from([1, 2]))
def test_capsule_gradient_is_the_derivative_outside_h_q(y, h, q):
    d, g = capsule_wedge_distance_local(y, h, q, R_S)
    assume(d > -R_S + 1e-3)                       # off S ⊕ C0_q: d̃ is C¹ there
    e = 1e-6
    fd = [(capsule_wedge_distance_local((y[0] + e * i, y[1] + e * j), h, q, R_S)[0]
           - capsule_wedge_distance_local((y[0] - e * i, y[1] - e * j), h, q, R_S)[0]) / (2 * e)
          for i, j in ((1, 0), (0, 1))]
    # C¹ but not C²: where a vertex region meets a face region the curvature jumps from
    # 1/dist to 0, so a central difference straddling it errs by up to e/dist.
    np.testing.assert_allclose(fd, g, atol=1e-6 + 2.0 * e / (d + R_S))


def branch_boundaries(h, q):
    """Points on the lines where the branch of the closed form changes (|h1| > |h2|).

    In z = (y1, s·y2), the rays leave the ends P (left) and R (right) at 45°; the vertex
    regions end on the rays' normals and on the segment's normals through P and R.
    """
    s = cone_side(q)
    ends = sorted([(-h[0], -s * h[1]), (h[0], s * h[1])])
    (px, pz), (rx, rz) = ends
    seg = np.array([rx - px, rz - pz]) / math.hypot(rx - px, rz - pz)
    normal = np.array([seg[1], -seg[0]])          # outward (below the segment)
    out = []
    for dist in (0.3, 1.0, 2.5):
        for base, n in (((px, pz), np.array([-1.0, -1.0]) / math.sqrt(2.0)),   # P: ray normal
                        ((px, pz), normal), ((rx, rz), normal),              # segment normals
                        ((rx, rz), np.array([1.0, -1.0]) / math.sqrt(2.0))):  # R: ray normal
            z = np.array(base) + (R_S + dist) * n
            out.append((z[0], s * z[1]))
    return out


@pytest.mark.parametrize('h', [(1.0, 0.3), (-2.0, 0.5), (1.5, -1.2), (0.7, 0.0)])
@pytest.mark.parametrize('q', [1, 2])
def test_gradient_is_continuous_across_the_branch_boundaries(h, q):
    for y in branch_boundaries(h, q):
        grads = []
        for t in (-1e-7, 1e-7):
            for direction in ((1.0, 0.0), (0.0, 1.0)):
                p = (y[0] + t * direction[0], y[1] + t * direction[1])
                grads.append(capsule_wedge_distance_local(p, h, q, R_S)[1])
        spread = np.ptp(np.array(grads), axis=0)
        assert spread.max() < 1e-6, (y, grads)
        e = 1e-6
        fd = [(capsule_wedge_distance_local((y[0] + e * i, y[1] + e * j), h, q, R_S)[0]
               - capsule_wedge_distance_local((y[0] - e * i, y[1] - e * j), h, q, R_S)[0])
              / (2 * e) for i, j in ((1, 0), (0, 1))]
        np.testing.assert_allclose(fd, grads[0], atol=1e-6)


def test_the_value_is_continuous_as_the_segment_turns_through_45_degrees():
    """The closed form switches shape at |h1| = |h2|; d̃ must not jump there."""
    rng = np.random.default_rng(4)
    for y in rng.uniform(-3.0, 3.0, (200, 2)):
        for q in (1, 2):
            for sign in (1.0, -1.0):
                below = capsule_wedge_distance_local(y, (1.0, sign * (1.0 - 1e-9)), q, R_S)[0]
                at = capsule_wedge_distance_local(y, (1.0, sign * 1.0), q, R_S)[0]
                assert below == pytest.approx(at, abs=1e-8)


def test_zero_length_is_the_disk_formula_to_rounding():
    rng = np.random.default_rng(11)
    for y in rng.uniform(-3.0, 3.0, (2000, 2)):
        for q in (1, 2):
            disk = wedge_distance_local(y, q, R_S)
            assert capsule_wedge_distance_local(y, (0.0, 0.0), q, R_S) == disk
            for tiny in ((1e-13, 0.0), (0.0, 1e-13), (1e-13, -5e-14)):
                d, g = capsule_wedge_distance_local(y, tiny, q, R_S)
                assert d == pytest.approx(disk[0], abs=1e-12)
                if abs(abs(y[0]) - abs(y[1])) > 1e-9:   # off the tie lines of the branches
                    np.testing.assert_allclose(g, disk[1], atol=1e-9)


def test_zero_length_frame_and_margin_are_the_disk_ones():
    rng = np.random.default_rng(12)
    for centre, target in zip(rng.uniform(-5, 5, (300, 2)), rng.uniform(-5, 5, (300, 2))):
        disk = ObstacleFrame.toward(centre, target)
        wedge = CapsuleWedge.build(centre, (0.0, 0.0), R_S, target)
        assert wedge.frame == disk and wedge.is_disk
        frame, _ = capsule_frame(centre, (1e-12, -1e-12), R_S, target)
        np.testing.assert_allclose(frame.e1, disk.e1, atol=1e-9)
        assert capsule_extra_margin(wedge.half_axis) == 0.0


def capsule_outline(centre, h, r_s, n=4000):
    """Points of ∂(S ⊕ r_s·B̄): the two end circles (their hull is the capsule)."""
    c = np.asarray(centre, dtype=float)
    ang = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    circle = r_s * np.column_stack((np.cos(ang), np.sin(ang)))
    return np.vstack((c - h + circle, c + h + circle))


@settings(max_examples=100, deadline=None)
@given(centre=st.tuples(coord, coord), h=st.tuples(half, half), target=st.tuples(coord, coord))
def test_frame_bisects_the_angular_interval_seen_from_the_target(centre, h, target):
    frame, width = capsule_frame(centre, h, R_S, target)
    pts = capsule_outline(centre, np.asarray(h), R_S)
    rel = pts - np.asarray(target)
    assume(np.hypot(*rel.T).min() > 0.05 and width < math.pi)
    toward = -np.asarray(frame.e1)                 # from the target toward the obstacle
    ang = np.arctan2(toward[0] * rel[:, 1] - toward[1] * rel[:, 0], rel @ toward)
    assert ang.max() == pytest.approx(-ang.min(), abs=2e-3)
    assert ang.max() - ang.min() == pytest.approx(width, abs=2e-3)
    assert math.hypot(*frame.e1) == pytest.approx(1.0)


@settings(max_examples=300, deadline=None)
@given(centre=st.tuples(coord, coord), h=st.tuples(half, half), target=st.tuples(coord, coord))
def test_target_outside_both_wedges_iff_the_interval_is_narrower_than_90_degrees(centre, h,
                                                                                 target):
    wedge = CapsuleWedge.build(centre, h, R_S, target)
    assume(abs(wedge.width - 0.5 * math.pi) > 1e-6)
    assert wedge.feasible == (wedge.width < 0.5 * math.pi)
    y = wedge.frame.to_local(target)
    inside = [capsule_wedge_distance_local(y, wedge.half_axis, q, R_S)[0] <= 0.0
              for q in (1, 2)]
    assert wedge.feasible == (not any(inside))


def test_disk_feasibility_is_the_distance_rule_of_spec():
    for dist in (0.3, 0.39, 0.397, 0.4, 0.6, 2.0):
        wedge = CapsuleWedge.build((0.0, 0.0), (0.0, 0.0), R_S, (dist, 0.0))
        assert wedge.feasible == (dist > math.sqrt(2.0) * R_S)


def test_wall_across_the_path_reaches_l_plus_sqrt2_rs_in_front():
    """H_1 ∩ H_2 of a wall of half-length L across e1 reaches L + √2 r_s in front (R2)."""
    for half_length in (0.5, 1.0, 2.0):
        wedge = CapsuleWedge.build((0.0, 0.0), (0.0, half_length), R_S, (5.0, 0.0))
        reach = half_length + math.sqrt(2.0) * R_S
        for q in (1, 2):
            assert wedge.distance((-reach, 0.0), q)[0] == pytest.approx(0.0, abs=1e-12)
            assert wedge.distance((-reach - 0.01, 0.0), q)[0] > 0.0
        assert capsule_extra_margin(wedge.half_axis) == pytest.approx(half_length)


@pytest.mark.parametrize('angle, expected', [(0.0, 1.0), (30.0, 0.5), (45.0, 0.0),
                                             (60.0, 0.0), (90.0, 0.0)])
def test_extra_margin_is_l_cos_2phi(angle, expected):
    a = math.radians(angle)
    h = (math.sin(a), math.cos(a))                  # φ = angle from e2, L = 1
    assert capsule_extra_margin(h) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize('h', [(0.0, 0.0), (0.0, 1.0), (1.2, 0.4), (-0.8, 0.6)])
@pytest.mark.parametrize('q', [1, 2])
def test_boundary_polyline_lies_on_the_wedge_boundary(h, q):
    wedge = CapsuleWedge.build((1.0, -0.5), h, R_S, (4.0, 1.0))
    world_h = wedge.frame.to_world_vector(wedge.half_axis)
    assert world_h == pytest.approx(h, abs=1e-12)
    for p in wedge.boundary(q, arm_length=3.0):
        assert wedge.distance(p, q)[0] == pytest.approx(0.0, abs=1e-9)


def test_end_passed_is_on_the_side_q_leaves_free():
    wedge = CapsuleWedge.build((0.0, 0.0), (0.0, 1.0), R_S, (3.0, 0.0))   # e1 = +x
    assert wedge.end_passed(1) == pytest.approx((0.0, -1.0))   # q = 1: cone up, pass below
    assert wedge.end_passed(2) == pytest.approx((0.0, 1.0))


@pytest.mark.parametrize('half_length', [0.5, 1.0, 2.0])
@pytest.mark.parametrize('phi', [0.0, 20.0, 45.0, 70.0, 90.0])
def test_the_barrier_is_zero_at_every_entry_point_with_the_capsule_margin(half_length, phi):
    """On dist(x, Ō) = c0_i the better wedge has d̃_q ≥ L_b0 = (ρ + c0)/√2 − r_s (R2)."""
    rho, c0 = R_S - 0.05, 0.45
    base = (rho + c0) / math.sqrt(2.0) - R_S
    a = math.radians(phi)
    h = (-half_length * math.sin(a), half_length * math.cos(a))       # φ from e2
    wedge = CapsuleWedge.build((0.0, 0.0), h, R_S, (20.0, 0.0))
    radius = rho + c0 + capsule_extra_margin(wedge.half_axis)
    ends = np.array([[-h[0], -h[1]], [h[0], h[1]]])
    worst = math.inf
    for t in np.linspace(0.0, 1.0, 41):
        p = ends[0] + t * (ends[1] - ends[0])
        for ang in np.linspace(0.0, 2.0 * math.pi, 120, endpoint=False):
            x = p + radius * np.array([math.cos(ang), math.sin(ang)])
            s = np.clip((x - ends[0]) @ (ends[1] - ends[0]) / (4 * half_length ** 2), 0, 1)
            if abs(np.hypot(*(x - ends[0] - s * (ends[1] - ends[0]))) - radius) < 1e-9:
                worst = min(worst, max(wedge.distance(x, q)[0] for q in (1, 2)))
    assert worst >= base - 1e-9


def _reference_frame(centre, h, r_s, target):
    """e1 and width of capsule_frame by its definition: the hull of the two end disks'
    angular intervals seen from the target, e1 opposite the bisector (numpy, angles)."""
    c, h, t = (np.asarray(v, dtype=float) for v in (centre, h, target))
    u = (c - t) / np.linalg.norm(c - t)
    lo, hi = math.inf, -math.inf
    for p in (c - h, c + h):
        v = p - t
        phi = math.atan2(u[0] * v[1] - u[1] * v[0], u @ v)
        alpha = math.asin(min(1.0, r_s / np.linalg.norm(v)))
        lo, hi = min(lo, phi - alpha), max(hi, phi + alpha)
    mid = 0.5 * (lo + hi)
    bisector = np.array([math.cos(mid) * u[0] - math.sin(mid) * u[1],
                         math.sin(mid) * u[0] + math.cos(mid) * u[1]])
    return -bisector, hi - lo


def test_the_compiled_capsule_frame_and_extra_margins_follow_the_definition():
    rng = np.random.default_rng(5)
    centres, halves = rng.uniform(-3, 3, (200, 2)), rng.uniform(-1, 1, (200, 2))
    halves[:20] = 0.0                                            # some disks
    radii, target = rng.uniform(0.1, 0.4, 200), (0.5, -0.2)
    delta = 0.05
    extras = capsule_extra_margins(centres, halves, radii - delta, delta, *target)
    checked = 0
    for c, h, r, extra in zip(centres, halves, (radii - delta) + delta, extras):
        assert extra == capsule_extra_margin_toward(c, h, r, target)
        frame, width = capsule_frame(c, h, r, target)
        nearest = nearest_on_segment(target, c - h, c + h)
        if not h.any() or math.dist(nearest, target) <= r:
            continue
        e1, expected = _reference_frame(c, h, r, target)
        np.testing.assert_allclose(frame.e1, e1, atol=1e-12)
        assert width == pytest.approx(expected, abs=1e-12)
        checked += 1
    assert checked > 100


def test_the_automatons_one_pass_figures_are_the_surface_gaps_and_the_extra_margins():
    """capsule_figures gives, bit for bit, dist(x, S_i) as segment_distances computes it and
    the extra margins of capsule_extra_margins (so the automaton decides alike whichever
    path its distances took)."""
    rng = np.random.default_rng(9)
    centres, halves = rng.uniform(-3, 3, (60, 2)), rng.uniform(-1, 1, (60, 2))
    halves[:10] = 0.0
    radii, delta, target, x = rng.uniform(0.1, 0.4, 60), 0.05, (0.5, -0.2), (1.1, 0.7)
    gaps, extras = capsule_figures(*x, centres, halves, radii, delta, *target)
    np.testing.assert_array_equal(gaps, segment_distances(np.array(x), centres - halves,
                                                          centres + halves))
    np.testing.assert_array_equal(extras, capsule_extra_margins(centres, halves, radii, delta,
                                                                *target))
    assert (extras[10:] > 0.0).any() and not extras[:10].any()
