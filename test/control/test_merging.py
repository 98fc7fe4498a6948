"""Overlapping inflated obstacles become one capsule (control/merging.py)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.geometry import (Obstacles, segment_distances, segment_gap,
                                             segment_segment_distances, surface_gaps)
from hybrid_nav_ros.control.merging import (MERGE_DEPTH_M, _covers,
                                            _overlapping_pairs, merge_overlapping,
                                            nearest_of_overlapping, touching_pairs)


def test_separated_obstacles_are_returned_unchanged():
    disks = Obstacles.from_points([(0.0, 0.0), (2.0, 0.0)], 0.5)
    assert merge_overlapping(disks) is disks


def test_two_overlapping_legs_become_one_capsule_across_them():
    legs = Obstacles([[1.6, 0.45], [1.6, -0.35]], [0.48, 0.48], ids=(7, 3))
    merged = merge_overlapping(legs)
    assert len(merged) == 1 and merged.ids == (3,)
    np.testing.assert_allclose(sorted(merged.segment_starts[0][1:] + merged.segment_ends[0][1:]),
                               [0.1], atol=1e-9)
    assert merged.radii[0] == pytest.approx(0.48)
    assert abs(merged.half_axes[0][1]) == pytest.approx(0.4)


def test_a_row_of_three_legs_becomes_one_capsule_in_place_with_the_smallest_id():
    """A group's cover takes the place of its first member, the other rows keep their order."""
    scene = Obstacles([[5.0, 5.0], [1.6, 0.45], [1.6, -0.35], [1.6, -1.15], [-5.0, 0.0]],
                      [0.3, 0.48, 0.48, 0.48, 0.3], ids=(1, 8, 4, 6, 2))
    merged = merge_overlapping(scene)
    assert merged.ids == (1, 4, 2)
    np.testing.assert_array_equal(merged.centres[[0, 2]], scene.centres[[0, 4]])
    np.testing.assert_allclose(merged.centres[1], [1.6, -0.35], atol=1e-12)
    np.testing.assert_allclose(np.abs(merged.half_axes[1]), [0.0, 0.8], atol=1e-12)
    assert merged.radii[1] == pytest.approx(0.48)


def test_a_loose_group_is_left_alone():
    """Two parallel walls joined through a box between them: one cover would swallow the
    corridor, so nothing merges."""
    corridor = Obstacles.from_segments([[0, 0.75], [0, -0.75], [2, -0.5]],
                                       [[5, 0.75], [5, -0.75], [2, 0.5]], [0.23, 0.23, 0.23])
    assert merge_overlapping(corridor) is corridor


def test_the_two_sides_of_a_box_are_not_merged_into_a_tilted_cover():
    """A box's bottom side and the start of its front face (seen edge-on), grown for a
    unicycle: the cover along the L's diagonal passed the radius ratio but reached 0.16 m past
    the side into the 0.9 m gap between two boxes; it is 8 cm wider than the sides, so loose."""
    sides = Obstacles.from_segments([[3.784, 0.450], [3.023, 0.448]],
                                    [[3.023, 0.448], [2.993, 0.621]], [0.38, 0.38])
    assert merge_overlapping(sides) is sides


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.2, 0.5)),
                min_size=2, max_size=5), st.integers(0, 10_000))
def test_the_cover_contains_every_merged_member(disks, seed):
    obstacles = Obstacles([d[:2] for d in disks], [d[2] for d in disks])
    merged = merge_overlapping(obstacles)
    rng = np.random.default_rng(seed)
    for (x, y, r) in disks:
        angles = rng.uniform(0, 2 * np.pi, 20)
        radii = r * np.sqrt(rng.uniform(0, 1, 20))
        for p in np.column_stack((x + radii * np.cos(angles), y + radii * np.sin(angles))):
            assert merged.distances(p).min() <= 1e-9
    # the touching pairs handed on with both objects are those a fresh search finds
    for kept in (obstacles, merged):
        np.testing.assert_array_equal(touching_pairs(kept), _overlapping_pairs(kept, 0.0))


def test_overlapping_obstacles_are_represented_by_the_nearest():
    """A box face against a wall: the two capsules overlap, D1b could never separate them, so
    the automaton gets the member nearest to the robot only, with its own id."""
    scene = Obstacles.from_segments([[-1, 0.75], [3, 0.1], [-1, -0.75]],
                                    [[3, 0.75], [3, 0.7], [8, -0.75]], [0.23, 0.23, 0.23],
                                    ids=(4, 9, 2))
    near_face = nearest_of_overlapping(scene, (2.7, 0.2), 0.5)
    assert near_face.ids == (9, 2)
    near_wall = nearest_of_overlapping(scene, (2.3, 0.45), 0.5)
    assert near_wall.ids == (4, 2)
    np.testing.assert_allclose(near_wall.segment_starts[0], [-1, 0.75])
    # the face 1.77 m away is beyond the reach 0.5: nothing is grouped, all kept as they are
    assert nearest_of_overlapping(scene, (1.0, 0.3), 0.5) is scene


def test_nothing_overlapping_is_returned_unchanged_by_the_nearest_rule():
    disks = Obstacles.from_points([(0.0, 0.0), (2.0, 0.0)], 0.5)
    assert nearest_of_overlapping(disks, (1.0, 1.0), 0.5) is disks


def _random_capsules(rng: np.random.Generator, n: int) -> Obstacles:
    """n capsules (about half of them disks) crowded into a 2.4 m square, so many overlap."""
    segment = rng.random((n, 1)) < 0.5
    return Obstacles(rng.uniform(-1.2, 1.2, (n, 2)), rng.uniform(0.1, 0.5, n),
                     tuple(range(n)), rng.uniform(-0.6, 0.6, (n, 2)) * segment)


def _numpy_pairs(obstacles: Obstacles, depth: float) -> list[list[int]]:
    """The overlapping pairs by the definition, in numpy over all n(n − 1)/2 pairs."""
    c, h, r = obstacles.centres, obstacles.half_axes, obstacles.radii
    i, j = np.triu_indices(len(r), k=1)
    reach = np.hypot(h[:, 0], h[:, 1]) + r
    candidate = np.hypot(c[i, 0] - c[j, 0], c[i, 1] - c[j, 1]) < reach[i] + reach[j]
    i, j = i[candidate], j[candidate]
    a, b = obstacles.segment_starts, obstacles.segment_ends
    gap = segment_segment_distances(a[i], b[i], a[j], b[j])
    overlap = gap < r[i] + r[j] - depth
    return np.stack((i[overlap], j[overlap]), axis=1).tolist()


def test_the_compiled_pair_search_finds_the_numpy_pairs_exactly():
    """The compiled search runs the same tests in the same arithmetic as numpy over every
    pair, so it finds the same pairs (the scene records must not depend on the code path)."""
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(300):
        obstacles = _random_capsules(rng, int(rng.integers(2, 25)))
        for depth in (0.0, MERGE_DEPTH_M):
            pairs = _overlapping_pairs(obstacles, depth).tolist()
            assert pairs == _numpy_pairs(obstacles, depth)
            found += len(pairs)
    assert found > 300                                   # the crowd does overlap


def _numpy_covers(ends: np.ndarray, radii: np.ndarray) -> tuple:
    """The covering capsules of the module docstring in numpy: groups' end points (k, n, 2)
    and their capsule radii (k, n)."""
    gaps = ends[:, :, None, :] - ends[:, None, :, :]
    far = np.einsum('gijk,gijk->gij', gaps, gaps).reshape(len(ends), -1)
    i, j = np.unravel_index(far.argmax(axis=1), gaps.shape[1:3])
    rows = np.arange(len(ends))
    axis = ends[rows, i] - ends[rows, j]
    norm = np.hypot(axis[:, 0], axis[:, 1])[:, None]
    u = np.where(norm > 0.0, axis / np.where(norm > 0.0, norm, 1.0), [1.0, 0.0])
    rel = ends - ends.mean(axis=1)[:, None, :]
    along = np.einsum('gnk,gk->gn', rel, u)
    across = np.abs(np.einsum('gnk,gk->gn', rel, np.stack((-u[:, 1], u[:, 0]), axis=1)))
    lo, hi = along.min(axis=1), along.max(axis=1)
    centres = ends.mean(axis=1) + (0.5 * (lo + hi))[:, None] * u
    return centres, (across + radii).max(axis=1), (0.5 * (hi - lo))[:, None] * u


def test_the_compiled_covers_equal_the_numpy_covers():
    rng = np.random.default_rng(13)
    for members in range(1, 7):
        obstacles = _random_capsules(rng, 12)
        groups = np.array([rng.choice(12, members, replace=False) for _ in range(20)])
        a, b, r = obstacles.segment_starts, obstacles.segment_ends, obstacles.radii
        got = _covers(obstacles.centres, obstacles.half_axes, r, groups)
        expected = _numpy_covers(np.concatenate((a[groups], b[groups]), axis=1),
                                 np.concatenate((r[groups], r[groups]), axis=1))
        for value, reference in zip(got, expected):
            np.testing.assert_allclose(value, reference, rtol=0.0, atol=1e-12)


def test_the_compiled_segment_gap_is_the_numpy_distance_to_the_bit():
    rng = np.random.default_rng(12)
    p, a = rng.uniform(-1, 1, (2000, 2)), rng.uniform(-1, 1, (2000, 2))
    q = p + rng.uniform(-1, 1, (2000, 2)) * (rng.random((2000, 1)) < 0.7)   # some points
    b = a + rng.uniform(-1, 1, (2000, 2)) * (rng.random((2000, 1)) < 0.7)
    b[:100] = a[:100] + 2.0 * (q[:100] - p[:100])                            # some parallel
    expected = segment_segment_distances(p, q, a, b)
    got = [segment_gap(*pair) for pair in np.hstack((p, q, a, b)).tolist()]
    assert got == expected.tolist()
    assert 0.0 in got


def test_the_compiled_surface_gaps_are_the_numpy_distances_to_the_bit():
    rng = np.random.default_rng(14)
    for n in (3, 40):
        obstacles = _random_capsules(rng, n)
        x = tuple(rng.uniform(-1.5, 1.5, 2).tolist())
        expected = segment_distances(x, obstacles.segment_starts, obstacles.segment_ends)
        got = surface_gaps(*x, obstacles.centres, obstacles.half_axes)
        assert got.tolist() == expected.tolist()


def test_the_nearest_rule_keeps_the_nearest_member_of_each_linked_group():
    """Brute force: the groups of touching pairs within reach, each down to its nearest."""
    rng = np.random.default_rng(15)
    dropped = 0
    for _ in range(200):
        obstacles = _random_capsules(rng, int(rng.integers(2, 12)))
        x, reach = tuple(rng.uniform(-1.5, 1.5, 2).tolist()), 0.6
        clearance = obstacles.distances(x)
        group = list(range(len(obstacles)))
        for i, j in _numpy_pairs(obstacles, 0.0):
            if clearance[i] <= reach and clearance[j] <= reach:
                old, new = group[i], group[j]
                group = [new if g == old else g for g in group]
        kept = [k for k in range(len(obstacles))
                if k == min((m for m in range(len(obstacles)) if group[m] == group[k]),
                            key=lambda m: clearance[m])]
        assert nearest_of_overlapping(obstacles, x, reach).ids == tuple(kept)
        dropped += len(obstacles) - len(kept)
    assert dropped > 50
