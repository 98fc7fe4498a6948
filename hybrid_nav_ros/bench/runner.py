"""One benchmark run as data, its metrics, and a process pool that runs many of them.

A :class:`RunSpec` names a world (shipped, or random by family/profile/seed), a controller
from :data:`~..baselines.CONTROLLERS`, the measurement noise and the seed. Workers
rebuild the world from the spec, so only small picklable records cross process borders.

Metrics per run (:class:`RunRecord`): outcome (reached, collided, blocked, stuck, timeout),
time to goal, path length, the exact shortest path among the disks (into the goal-tolerance
disk) and the ratio of the two, minimum clearance, jumps by kind, and q switches (for
baselines with a per-obstacle side choice: the count of its flips, controller.md §6.2/§6.4).

*Stuck* is decided by :class:`StallGuard`: a run whose measured position, averaged over
1 s blocks, has stayed within ``STALL_FRACTION·b_o`` for ``STALL_WINDOW_S`` is stopped
early. Equilibria of APF, vortex and CBF-QP (controller.md §6.5) would otherwise burn the whole
horizon; the hybrid never triggers it unless it really stands still.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import sys
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Sequence

import numpy as np

from ..baselines import make_controller
from ..control.automaton import JUMP_KINDS, HybridState, Mode, TickResult
from ..control.geometry import Obstacles
from ..control.params import ControllerParams, profile
from ..planning.shortest_path import shortest_path_length
from ..sim.closed_loop import simulate
from ..sim.random_worlds import random_world
from ..sim.worlds import World, load_world

STALL_WINDOW_S = 10.0
STALL_FRACTION = 0.05
#: Keep every n-th trajectory sample in records that ask for the path (plots only).
PATH_STRIDE = 5


@dataclass(frozen=True)
class RunSpec:
    """What to run. ``world`` is a shipped name, or ``random:<family>:<profile>:<seed>``.

    ``overrides`` change controller parameters; ``unchecked`` builds them without the
    validation rules (the hysteresis study needs μ − λ = 1, which the rules forbid).
    """

    world: str
    controller: str
    noise: float = 0.0
    seed: int = 0
    overrides: tuple[tuple[str, float], ...] = ()
    unchecked: bool = False
    keep_path: bool = False
    tag: str = ''


@dataclass
class RunRecord:
    """Metrics of one run (JSON-friendly)."""

    world: str
    controller: str
    noise: float
    seed: int
    tag: str
    reached: bool
    collided: bool
    blocked: bool
    stuck: bool
    timeout: bool
    time_s: float
    path_length_m: float
    shortest_m: float
    ratio: float
    min_clearance_m: float
    jumps: dict[str, int]
    q_switches: int
    escapes: int
    overrides: dict[str, float] = field(default_factory=dict)
    path: list[tuple[float, float]] = field(default_factory=list)

    @property
    def outcome(self) -> str:
        """One word: reached, collided, blocked, stuck or timeout."""
        for name in ('reached', 'collided', 'blocked', 'stuck'):
            if getattr(self, name):
                return name
        return 'timeout'


class StallGuard:
    """Wraps a controller; answers BLOCKED once the robot has not moved for a window."""

    def __init__(self, inner: Any, params: ControllerParams) -> None:
        self.inner = inner
        self.limit = STALL_FRACTION * params.obstacle_radius
        self.stalled = False
        self._block: list[tuple[float, float]] = []
        self._block_start = 0.0
        self._means: list[np.ndarray] = []

    def tick(self, x: Sequence[float], obstacles: Obstacles, t: float = 0.0) -> TickResult:
        """The inner tick, unless the block means say the robot stands still."""
        if self._stalled(x, t):
            self.stalled = True
            return TickResult((0.0, 0.0), Mode.BLOCKED, HybridState(q=self._q()))
        return self.inner.tick(x, obstacles, t)

    def _q(self) -> int:
        state = getattr(self.inner, 'state', None)
        return state.q if state is not None else 1

    def _stalled(self, x: Sequence[float], t: float) -> bool:
        self._block.append((float(x[0]), float(x[1])))
        if t - self._block_start < 1.0:
            return False
        self._means.append(np.mean(self._block, axis=0))
        self._block, self._block_start = [], t
        window = int(STALL_WINDOW_S)
        if len(self._means) <= window:
            return False
        recent = np.array(self._means[-window - 1:])
        return float(np.hypot(*(recent - recent[-1]).T).max()) < self.limit


def build_world(spec: RunSpec) -> World:
    """The world of a spec, with the spec's parameter overrides applied."""
    world = _base_world(spec.world)
    if not spec.overrides:
        return world
    values = {**world.params.to_dict(), **dict(spec.overrides)}
    params = ControllerParams.unchecked(**values) if spec.unchecked \
        else world.params.replace(**dict(spec.overrides))
    return dataclasses.replace(world, params=params)


@lru_cache(maxsize=64)
def _base_world(name: str) -> World:
    if name.startswith('random:'):
        _, family, profile_name, seed = name.split(':')
        rng = np.random.default_rng(int(seed))
        return random_world(rng, profile(profile_name), family, name=name)
    return load_world(name)


@lru_cache(maxsize=64)
def _shortest(name: str) -> float:
    """Shortest path to the goal-tolerance disk: runs stop within tol_goal of the target.

    The last piece of the exact path is a straight segment into the target longer than
    tol_goal (A1), so the shortest way into the disk is the path length minus tol_goal.
    """
    world = _base_world(name)
    length = shortest_path_length(world.start, world.target, world.obstacles)
    return length - world.params.goal_tolerance


def run_one(spec: RunSpec) -> RunRecord:
    """Simulate one spec and measure it."""
    world = build_world(spec)
    inner = make_controller(spec.controller, world.params, world.target)
    guard = StallGuard(inner, world.params)
    res = simulate(world, guard, noise_sigma=spec.noise, seed=spec.seed,
                   name=spec.controller)
    shortest = _shortest(spec.world)
    stuck = guard.stalled
    blocked = res.blocked and not stuck
    switches = getattr(inner, 'side_switches', res.q_switches)
    path = res.trajectory.x[::PATH_STRIDE] + res.trajectory.x[-1:] if spec.keep_path else []
    return RunRecord(
        world=spec.world, controller=spec.controller, noise=spec.noise, seed=spec.seed,
        tag=spec.tag, reached=res.reached, collided=res.collided, blocked=blocked,
        stuck=stuck, timeout=not (res.reached or res.collided or blocked or stuck),
        time_s=res.time_s, path_length_m=res.path_length_m, shortest_m=shortest,
        ratio=res.path_length_m / shortest if res.reached and shortest > 0 else math.nan,
        min_clearance_m=res.min_clearance_m,
        jumps={k: res.jumps.get(k, 0) for k in JUMP_KINDS}, q_switches=int(switches),
        escapes=res.escapes, overrides=dict(spec.overrides), path=path)


def run_many(specs: Sequence[RunSpec], label: str, workers: int | None = None
             ) -> list[RunRecord]:
    """Run specs on a process pool (all cores by default), progress on stderr, in order."""
    workers = workers or os.cpu_count() or 1
    total = len(specs)
    out: list[RunRecord | None] = [None] * total
    started = time.monotonic()
    progress = _Progress(label, total, started)
    if workers == 1 or total < 4:
        for k, spec in enumerate(specs):
            out[k] = run_one(spec)
            progress.step()
    else:
        with pool_context().Pool(workers) as pool:
            chunk = max(1, min(16, total // (workers * 8)))
            for k, record in pool.imap_unordered(_indexed, enumerate(specs), chunksize=chunk):
                out[k] = record
                progress.step()
    progress.done()
    return [r for r in out if r is not None]


def pool_context() -> multiprocessing.context.BaseContext:
    """The start method of the worker pools: never ``fork``.

    A forked worker inherits every lock of the parent in whatever state another thread left
    it; after rclpy or DDS threads exist (the ROS tests, bench/latency.py) a fork-context
    worker once sat on the task-queue lock forever and ignored SIGTERM. ``forkserver`` forks
    workers from a clean single-threaded server process with this module preloaded (fast
    start), ``spawn`` where there is no forkserver.
    """
    if 'forkserver' not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context('spawn')
    ctx = multiprocessing.get_context('forkserver')
    ctx.set_forkserver_preload([__name__])
    return ctx


def _indexed(item: tuple[int, RunSpec]) -> tuple[int, RunRecord]:
    return item[0], run_one(item[1])


class _Progress:
    """``label: 120/1000 (12%) 8.1 s, eta 59 s`` on stderr, at most every half second."""

    def __init__(self, label: str, total: int, started: float) -> None:
        self.label, self.total, self.started = label, total, started
        self.count = 0
        self._last = 0.0

    def step(self) -> None:
        self.count += 1
        now = time.monotonic()
        if now - self._last >= 0.5 or self.count == self.total:
            self._last = now
            elapsed = now - self.started
            eta = elapsed / self.count * (self.total - self.count)
            sys.stderr.write(f'\r{self.label}: {self.count}/{self.total} '
                             f'({100 * self.count // max(1, self.total)}%) {elapsed:.1f} s, '
                             f'eta {eta:.0f} s   ')
            sys.stderr.flush()

    def done(self) -> None:
        sys.stderr.write(f'\r{self.label}: {self.total} runs in '
                         f'{time.monotonic() - self.started:.1f} s{" " * 20}\n')
        sys.stderr.flush()
