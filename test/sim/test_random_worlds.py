"""Random worlds: the 'a2' family satisfies A1/A2, the 'hard' family violates A2 only."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.errors import HybridNavError
from hybrid_nav_ros.planning.shortest_path import shortest_path_length
from hybrid_nav_ros.sim.random_worlds import (disks_disjoint, random_world, satisfies_a1,
                                              satisfies_a2)


@pytest.mark.parametrize('profile_name', ['paper', 'robot'])
def test_a2_family_satisfies_a1_and_a2(profile_name):
    params = profile(profile_name)
    rng = np.random.default_rng(11)
    for _ in range(60):
        world = random_world(rng, params, 'a2')
        assert satisfies_a1(world) and satisfies_a2(world) and disks_disjoint(world)
        start_gap = np.hypot(*(world.obstacles.centres - world.start).T).min()
        assert start_gap > params.obstacle_radius + params.c0
        assert world.params is params


@pytest.mark.parametrize('profile_name', ['paper', 'robot'])
def test_hard_family_violates_a2_but_keeps_a1_and_disjoint_disks(profile_name):
    params = profile(profile_name)
    rng = np.random.default_rng(12)
    for _ in range(60):
        world = random_world(rng, params, 'hard')
        assert satisfies_a1(world) and disks_disjoint(world)
        assert not satisfies_a2(world)
        c = world.obstacles.centres
        gaps = np.hypot(*(c[:, None] - c[None]).transpose(2, 0, 1))[np.triu_indices(len(c), 1)]
        assert gaps.min() >= 2 * (params.obstacle_radius + params.delta) - 1e-9


def test_worlds_are_reproducible_and_obstacles_are_in_the_way():
    params = profile('paper')
    a = random_world(np.random.default_rng(5), params, 'a2')
    b = random_world(np.random.default_rng(5), params, 'a2')
    assert a.target == b.target
    np.testing.assert_array_equal(a.obstacles.centres, b.obstacles.centres)
    # Across many worlds, the obstacles usually lengthen the shortest path: they are near
    # the start-target segment, not scattered away from it.
    rng = np.random.default_rng(6)
    longer = 0
    for _ in range(40):
        w = random_world(rng, params, 'a2')
        straight = math.dist(w.start, w.target)
        longer += shortest_path_length(w.start, w.target, w.obstacles) > straight + 1e-6
    assert longer >= 20


def test_unknown_family_is_rejected():
    with pytest.raises(HybridNavError, match='family'):
        random_world(np.random.default_rng(0), profile('paper'), 'easy')
