"""Random worlds for the Monte Carlo benchmark and property-based tests.

Two families, in the units of the given parameters (``R = b_o + c_0`` is the detection
radius):

* ``'a2'``: the standing assumptions of controller.md §2 hold. **A1**: the target lies farther than
  ``R + ε`` from every centre; **A2**: centres are pairwise at least ``ρ = 2.1·R > 2R``
  apart, so at most one obstacle is ever detected and the reduction never runs. The start
  is outside every detection disk too (``|x_0 − o_i| > R + ε``).
* ``'hard'``: A1 still holds, A2 is violated on purpose. One to three clusters of two or
  three obstacles sit near the start–target segment, with the disks of a cluster separated
  by narrow gaps of ``2δ`` to ``2c_0``, i.e. centre spacing below ``2R``. Reaching the target
  is then best effort (controller.md §5.4); BLOCKED is possible when a gap is below ``2c_min``.

In both families the obstacles are drawn near the straight start–target segment (so that
they matter), disks are pairwise disjoint (paper eq. 4) and the target direction is uniform.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import HybridNavError
from ..control.geometry import Obstacles
from ..control.params import ControllerParams
from .worlds import World

FAMILIES = ('a2', 'hard')
#: A2 spacing ρ as a multiple of 2R (controller.md §2 needs ρ > 2(b_o + c_0)).
A2_SPACING = 1.05
#: Start–target distance as multiples of R.
LENGTH_RANGE = (5.0, 10.0)
#: Horizon: this many times the straight-line travel time, plus a fixed allowance.
HORIZON_FACTOR = 4.0
HORIZON_EXTRA_S = 10.0
_MAX_DRAWS = 2000


def random_world(rng: np.random.Generator, params: ControllerParams, family: str = 'a2',
                 name: str | None = None) -> World:
    """One random world of ``family`` ('a2' or 'hard') for controller ``params``.

    The world's obstacles all have radius ``params.obstacle_radius``; its ``params`` are
    ``params`` unchanged. Deterministic for a given generator state.
    """
    if family not in FAMILIES:
        raise HybridNavError(f'random world: unknown family {family!r}, choose one of '
                             f'{", ".join(FAMILIES)}')
    bo = params.obstacle_radius
    detect = bo + params.c0
    length = rng.uniform(*LENGTH_RANGE) * detect
    heading = rng.uniform(-math.pi, math.pi)
    start = np.zeros(2)
    target = length * np.array([math.cos(heading), math.sin(heading)])
    if family == 'a2':
        centres = _a2_centres(rng, params, start, target)
    else:
        centres = _hard_centres(rng, params, start, target)
    obstacles = Obstacles.from_points(centres, bo)
    horizon = HORIZON_FACTOR * length / params.v_max + HORIZON_EXTRA_S
    return World(name or f'random_{family}', (0.0, 0.0), (float(target[0]), float(target[1])),
                 obstacles, params, profile='random', description=f'random {family} world',
                 max_time_s=horizon, source='<random>')


def satisfies_a1(world: World) -> bool:
    """A1: the target is farther than b_o + c_0 + ε from every obstacle centre."""
    p = world.params
    return _min_distance(world.target, world.obstacles) > p.obstacle_radius + p.c0 + p.epsilon


def satisfies_a2(world: World) -> bool:
    """A2: every pair of centres is more than 2(b_o + c_0) apart."""
    p = world.params
    return _min_pair_distance(world.obstacles) > 2.0 * (p.obstacle_radius + p.c0)


def disks_disjoint(world: World) -> bool:
    """Paper eq. (4): the disks do not intersect."""
    return _min_pair_distance(world.obstacles) > 2.0 * world.params.obstacle_radius


def _min_distance(p, obstacles: Obstacles) -> float:
    if not len(obstacles):
        return math.inf
    return float(np.hypot(*(obstacles.centres - np.asarray(p)).T).min())


def _min_pair_distance(obstacles: Obstacles) -> float:
    c = obstacles.centres
    if len(c) < 2:
        return math.inf
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    return float(d[np.triu_indices(len(c), k=1)].min())


def _along_segment(rng: np.random.Generator, start: np.ndarray, target: np.ndarray,
                   lateral: float) -> np.ndarray:
    """A point at a uniform fraction of the segment, shifted sideways by at most ``lateral``."""
    axis = target - start
    normal = np.array([-axis[1], axis[0]]) / np.hypot(*axis)
    return start + rng.uniform(0.15, 0.85) * axis + rng.uniform(-lateral, lateral) * normal


def _clear_of_endpoints(p: np.ndarray, start: np.ndarray, target: np.ndarray,
                        params: ControllerParams) -> bool:
    """A1 for the target and the same margin for the start."""
    keep = params.obstacle_radius + params.c0 + params.epsilon
    return math.dist(p, start) > keep and math.dist(p, target) > keep


def _a2_centres(rng: np.random.Generator, params: ControllerParams, start: np.ndarray,
                target: np.ndarray) -> np.ndarray:
    """1–4 centres near the segment, pairwise ≥ ρ = A2_SPACING·2R apart."""
    detect = params.obstacle_radius + params.c0
    spacing = A2_SPACING * 2.0 * detect
    wanted = int(rng.integers(1, 5))
    centres: list[np.ndarray] = []
    for _ in range(_MAX_DRAWS):
        if len(centres) == wanted:
            break
        p = _along_segment(rng, start, target, detect)
        if _clear_of_endpoints(p, start, target, params) and \
                all(math.dist(p, c) >= spacing for c in centres):
            centres.append(p)
    if not centres:
        raise HybridNavError('random world: could not place an obstacle (world too short)')
    return np.array(centres)


def _hard_centres(rng: np.random.Generator, params: ControllerParams, start: np.ndarray,
                  target: np.ndarray) -> np.ndarray:
    """1–3 clusters of 2–3 disks; each new disk sits at a gap in [2δ, 2c_0) from a disk of
    its cluster, so every cluster violates A2; all gaps in the world are at least 2δ."""
    bo, detect = params.obstacle_radius, params.obstacle_radius + params.c0
    wanted = int(rng.integers(1, 4))
    centres: list[np.ndarray] = []
    placed = 0
    for _ in range(_MAX_DRAWS):
        if placed == wanted:
            break
        members = [_along_segment(rng, start, target, 0.5 * detect)]
        for _ in range(int(rng.integers(1, 3))):
            gap = rng.uniform(2.0 * params.delta, 2.0 * params.c0)
            angle = rng.uniform(-math.pi, math.pi)
            anchor = members[int(rng.integers(len(members)))]
            direction = np.array([math.cos(angle), math.sin(angle)])
            members.append(anchor + (2.0 * bo + gap) * direction)
        pool = centres + members
        if all(_clear_of_endpoints(p, start, target, params) for p in members) and \
                _min_pair_distance(Obstacles.from_points(pool, bo)) >= \
                2.0 * (bo + params.delta) * (1.0 - 1e-9):
            centres = pool
            placed += 1
    if not centres:
        raise HybridNavError('random world: could not place a cluster (world too short)')
    return np.array(centres)
