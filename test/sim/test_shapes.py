"""Physical shapes (REAL_WORLD R1): distances, ray casts, sweeps, inflation, moving circles."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.geometry import segment_segment_distances
from hybrid_nav_ros.errors import HybridNavError
from hybrid_nav_ros.sim.pointmass import PointMassSim
from hybrid_nav_ros.sim.raycast import RangeSensorParams, cast_scan
from hybrid_nav_ros.sim.shapes import Circle, MovingCircle, Polygon, Scene, Segment, ShapeSet

RHO = 0.23
BOX = Polygon([(2.0, -0.5), (3.0, -0.5), (3.0, 0.5), (2.0, 0.5)])


def scan_of(shapes, pose=(0.0, 0.0, 0.0), **params):
    return cast_scan(pose, ShapeSet(shapes), RangeSensorParams(range_max_m=12.0, **params),
                     np.random.default_rng(0))


def beam_at(scan, angle):
    return int(round((angle - scan.angle_min) / scan.angle_increment))


def boundary_samples(shape, n=4000):
    """Points densely on the boundary of a static shape (brute-force reference)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    if isinstance(shape, Circle):
        a = 2.0 * math.pi * s[:, 0]
        return np.array(shape.centre) + shape.radius * np.column_stack([np.cos(a), np.sin(a)])
    edges = [(shape.a, shape.b)] if isinstance(shape, Segment) else shape.edges
    return np.vstack([np.array(a) + s * (np.array(b) - np.array(a)) for a, b in edges])


# -- the fake sensor sees physical surfaces ---------------------------------------------------
@pytest.mark.parametrize('r, d', [(0.05, 1.0), (0.3, 2.0), (0.8, 3.5)])
def test_circle_of_radius_r_at_distance_d_reads_d_minus_r_on_its_centre_beam(r, d):
    scan = scan_of([Circle((0.0, d), r)], pose=(0.0, 0.0, math.pi / 2))
    assert scan.ranges[beam_at(scan, 0.0)] == pytest.approx(d - r, abs=1e-6)
    assert scan.ranges[beam_at(scan, -math.pi)] == math.inf


def test_segment_reads_the_distance_along_each_beam_and_its_ends():
    wall = Segment((2.0, -1.0), (2.0, 1.0))
    scan = scan_of([wall])
    angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    inside = np.abs(np.tan(angles)) < 0.49
    inside &= np.cos(angles) > 0.0
    assert np.allclose(scan.ranges[inside], 2.0 / np.cos(angles[inside]), atol=1e-5)
    outside = (np.abs(np.tan(angles)) > 0.51) | (np.cos(angles) < 0.0)
    assert np.all(np.isinf(scan.ranges[outside]))
    # From behind the wall it is hit as well (thickness 0, both faces).
    back = scan_of([wall], pose=(3.0, 0.0, math.pi))
    assert back.ranges[beam_at(back, 0.0)] == pytest.approx(1.0, abs=1e-6)


def test_segment_seen_edge_on_reads_its_near_end():
    along = ShapeSet([Segment((1.5, 0.0), (3.0, 0.0))])
    t = along.ray_ranges((0.0, 0.0), np.array([[1.0, 0.0], [-1.0, 0.0]]))
    assert t.tolist() == [1.5, math.inf]
    on = along.ray_ranges((2.0, 0.0), np.array([[1.0, 0.0]]))
    assert on.tolist() == [0.0]


def test_polygon_faces_and_inside():
    scan = scan_of([BOX])
    assert scan.ranges[beam_at(scan, 0.0)] == pytest.approx(2.0, abs=1e-6)
    corner = math.atan2(0.5, 2.0)
    just_in = corner - 0.5 * scan.angle_increment
    assert scan.ranges[beam_at(scan, just_in)] == pytest.approx(
        2.0 / math.cos(scan.angle_min + scan.angle_increment * beam_at(scan, just_in)),
        abs=1e-5)
    below = scan_of([BOX], pose=(2.5, -2.0, math.pi / 2))        # bottom face from below
    assert below.ranges[beam_at(below, 0.0)] == pytest.approx(1.5, abs=1e-6)
    inside = scan_of([BOX], pose=(2.5, 0.0, 0.0))
    assert np.all(inside.ranges == -math.inf)                      # REP-117: too close


def test_nearest_of_several_shapes_wins_and_noise_applies_to_hits():
    shapes = [Circle((4.0, 0.0), 0.5), Segment((2.0, -1.0), (2.0, 1.0)), BOX]
    scan = scan_of(shapes)
    assert scan.ranges[beam_at(scan, 0.0)] == pytest.approx(2.0, abs=1e-6)
    noisy = scan_of(shapes, range_noise_sigma_m=0.01)
    hits = np.isfinite(scan.ranges)
    assert np.isfinite(noisy.ranges).sum() == hits.sum()
    assert 0.003 < np.std(noisy.ranges[hits] - scan.ranges[hits]) < 0.03


# -- distances: physical vs inflated --------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.floats(-2.0, 6.0), st.floats(-3.0, 3.0))
def test_inflated_obstacle_distance_is_shape_distance_minus_rho(px, py):
    """Ground truth: every capsule of the inflation is exactly ρ farther in than its shape."""
    shapes = ShapeSet([Circle((1.0, 1.0), 0.4), Segment((3.5, -1.0), (4.5, 1.5)), BOX])
    physical = shapes.physical_distances((px, py))
    if physical[2] <= 0.0:          # the polygon's edge capsules leave its interior uncovered
        return
    inflated = shapes.inflated_obstacles(RHO)
    d = inflated.distances((px, py))
    assert d[0] == pytest.approx(physical[0] - RHO, abs=1e-12)
    assert d[1] == pytest.approx(physical[1] - RHO, abs=1e-12)
    assert d[2:].min() == pytest.approx(physical[2] - RHO, abs=1e-12)
    assert shapes.inflated_clearance((px, py), RHO) == pytest.approx(
        physical.min() - RHO, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(-2.0, 6.0), st.floats(-3.0, 3.0))
def test_physical_distance_matches_a_sampled_boundary(px, py):
    for shape in (Circle((1.0, 1.0), 0.4), Segment((3.5, -1.0), (4.5, 1.5)), BOX):
        d = ShapeSet([shape]).physical_distances((px, py))[0]
        brute = np.hypot(*(boundary_samples(shape) - (px, py)).T).min()
        assert abs(d) == pytest.approx(brute, abs=2e-3)


def test_polygon_distance_is_negative_inside_and_orientation_is_normalised():
    cw = Polygon(list(reversed(BOX.vertices)))
    assert cw.vertices[0] in BOX.vertices and ShapeSet([cw]).physical_distances(
        (2.5, 0.0))[0] == pytest.approx(-0.5)
    assert ShapeSet([BOX]).physical_distances((2.9, 0.1))[0] == pytest.approx(-0.1)
    for bad in ([(0, 0), (1, 0)], [(0, 0), (1, 0), (2, 0)],
                [(0, 0), (2, 0), (1, 0.2), (2, 1), (0, 1)]):
        with pytest.raises(HybridNavError, match='polygon'):
            Polygon(bad)


def test_inflation_gives_disks_capsules_and_edge_capsules():
    shapes = ShapeSet([Circle((1.0, 0.0), 0.1), Segment((2.0, -1.0), (2.0, 1.0)), BOX])
    obs = shapes.inflated_obstacles(RHO, first_id=5)
    assert obs.ids == tuple(range(5, 11))
    assert obs.radii.tolist() == pytest.approx([0.1 + RHO] + [RHO] * 5)
    assert obs.half_axes[0].tolist() == [0.0, 0.0]
    assert obs.segment_starts[1].tolist() == [2.0, -1.0]
    assert obs.segment_ends[1].tolist() == [2.0, 1.0]
    assert {tuple(p) for p in obs.segment_starts[2:]} == set(BOX.vertices)


# -- exact contact over a step -------------------------------------------------------------------
def test_step_that_grazes_a_circle_between_samples_is_a_contact():
    scene = Scene([Circle((1.0, 0.0), 0.1)])
    # Both ends are 1 m away; the middle passes 0.3 m from the centre: inside r + ρ = 0.33.
    assert scene.sweep_clearance((0.0, 0.3), (2.0, 0.3), 0.0, 0.1, RHO) == pytest.approx(
        0.3 - 0.33)
    sim = PointMassSim((0.0, 0.3), scene, 1.0, cmd_timeout_s=10.0, inflation=RHO)
    sim.set_command((2.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    result = sim.step()
    assert result.new_collision and sim.collisions == 1
    assert sim.min_clearance_m == pytest.approx(-0.03)


def test_step_through_a_wall_and_across_a_box_corner():
    wall = Scene([Segment((1.0, -1.0), (1.0, 1.0))])
    assert wall.sweep_clearance((0.5, 0.0), (1.5, 0.0), 0.0, 0.1) == 0.0
    assert wall.sweep_clearance((0.5, 0.0), (1.5, 0.0), 0.0, 0.1, RHO) == -RHO
    assert wall.sweep_clearance((0.5, 1.2), (1.5, 1.2), 0.0, 0.1) == pytest.approx(0.2)
    box = ShapeSet([BOX])
    # Cuts the corner (3, 0.5): both ends outside; at (2.9, 0.4) it is 0.1 m from both faces.
    depth = box.sweep_clearance((2.6, 0.7), (3.2, 0.1))
    assert depth == pytest.approx(-0.1)
    assert box.sweep_clearance((3.5, -1.0), (3.5, 1.0)) == pytest.approx(0.5)
    # A step wholly inside crosses no edge: still the depth (0.5 m at the box centre).
    assert box.sweep_clearance((2.4, 0.0), (2.6, 0.0)) == pytest.approx(-0.5)
    two = ShapeSet([BOX, Polygon([(5.0, 0.0), (6.0, 0.0), (5.5, 1.0)])])
    assert two.sweep_clearance((5.5, 0.2), (5.5, 0.3)) == pytest.approx(-0.3)
    assert two.sweep_clearance((4.0, 0.0), (4.5, 0.0)) == pytest.approx(0.5)


def test_segment_segment_distances():
    a = np.array([[0.0, 1.0], [0.0, -1.0], [2.0, 0.0], [3.0, 0.0]])
    b = np.array([[1.0, 1.0], [0.0, 1.0], [2.0, 0.0], [4.0, 0.0]])
    d = segment_segment_distances(np.array([0.5, 0.0]), np.array([1.5, 0.0]), a, b)
    assert d.tolist() == pytest.approx([1.0, 0.5, 0.5, 1.5])


# -- moving circles ---------------------------------------------------------------------------
def test_moving_circle_constant_velocity_and_waypoints():
    walker = MovingCircle(0.25, ((3.0, -2.0),), velocity=(0.0, 0.5))
    assert walker.at(4.0) == Circle((3.0, 0.0), 0.25)
    pacing = MovingCircle(0.25, ((0.0, -2.0), (0.0, 2.0)), speed=0.5)
    assert [pacing.centre_at(t) for t in (0.0, 2.0, 8.0, 10.0, 16.0)] == \
        [(0.0, -2.0), (0.0, -1.0), (0.0, 2.0), (0.0, 1.0), (0.0, -2.0)]
    loop = MovingCircle(0.1, ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), speed=1.0, loop=True)
    total = 2.0 + math.sqrt(2.0)
    assert loop.centre_at(1.5) == pytest.approx((1.0, 0.5))
    assert loop.centre_at(total + 0.5) == pytest.approx((0.5, 0.0))
    with pytest.raises(HybridNavError, match='speed'):
        MovingCircle(0.2, ((0, 0), (1, 0)), speed=0.0)
    with pytest.raises(HybridNavError, match='waypoints'):
        MovingCircle(0.2, ((0, 0),), speed=1.0)


def test_scene_moves_circles_and_sweeps_relative_motion():
    scene = Scene([Circle((5.0, 5.0), 0.2),
                   MovingCircle(0.25, ((3.0, -2.0),), velocity=(0.0, 0.5))])
    assert not scene.is_static
    at4 = scene.at(4.0)
    assert at4.shapes[1] == Circle((3.0, 0.0), 0.25)
    assert at4.inflated_obstacles(RHO).centres[1].tolist() == [3.0, 0.0]
    # A robot standing still at (3, 0): the walker runs into it during [3.9, 4.1].
    assert scene.sweep_clearance((3.0, 0.0), (3.0, 0.0), 3.9, 4.1) == pytest.approx(-0.25)
    assert scene.sweep_clearance((3.0, 0.0), (3.0, 0.0), 0.0, 0.1) == pytest.approx(
        2.0 - 0.05 - 0.25)
    scan = scan_of(list(at4.shapes), pose=(1.0, 0.0, 0.0))
    assert scan.ranges[beam_at(scan, 0.0)] == pytest.approx(2.0 - 0.25, abs=1e-6)
