"""The benchmark suites: which runs make up each one, and their summary statistics.

1. ``scenarios``: every shipped world, every controller, noise levels per profile, K seeds.
2. ``montecarlo``: N random worlds of the 'a2' family and N of the 'hard' family.
3. ``hysteresis``: q switches and time to goal vs h = μ − λ and noise, on-axis scenario.
4. ``compute``: per-tick cost (see :mod:`.compute`).
5. ``latency``: ROS odom→cmd_vel latency (see :mod:`.latency`).

Noise-free runs are deterministic, so σ = 0 is run once per (world, controller) whatever K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .runner import RunRecord, RunSpec, run_many
from ..baselines import CONTROLLERS
from ..sim.worlds import default_worlds_dir, load_world

#: Measurement-noise levels σ [m] per profile (suite 1), stated in the report.
NOISE_LEVELS = {'paper': (0.0, 0.01, 0.03), 'robot': (0.0, 0.02, 0.05)}
#: Monte Carlo: profile of the random worlds and the measurement noise.
MC_PROFILE = 'robot'
MC_NOISE = 0.01
#: Hysteresis study (controller.md §5.3): h values, noise levels, the on-axis world, and λ.
HYSTERESIS_H = (1.0, 1.01, 1.1, 1.3)
HYSTERESIS_NOISE = (0.0, 0.01, 0.02, 0.03)
HYSTERESIS_WORLD = 'paper_1_single'
HYSTERESIS_LAMBDA = 0.1
#: Worlds of the quick (CI smoke) scenario suite.
QUICK_WORLDS = ('paper_1_single', 'paper_4_reduction')


@dataclass
class Stats:
    """Aggregate of a group of runs."""

    runs: int
    reached: float
    collided: float
    blocked: float
    stuck: float
    timeout: float
    ratio_median: float
    ratio_p90: float
    ratio_worst: float
    time_mean: float
    clearance_min: float
    q_switches_mean: float
    jumps_mean: dict[str, float]


def summarize(records: Sequence[RunRecord]) -> Stats:
    """Rates (fractions), ratio median/p90/worst over reached runs, means and the worst
    clearance."""
    n = len(records)

    def rate(name: str) -> float:
        return sum(getattr(r, name) for r in records) / n if n else math.nan

    ratios = np.array([r.ratio for r in records if r.reached])
    times = [r.time_s for r in records if r.reached]
    kinds = records[0].jumps if records else {}
    return Stats(
        runs=n, reached=rate('reached'), collided=rate('collided'), blocked=rate('blocked'),
        stuck=rate('stuck'), timeout=rate('timeout'),
        ratio_median=float(np.median(ratios)) if len(ratios) else math.nan,
        ratio_p90=float(np.percentile(ratios, 90)) if len(ratios) else math.nan,
        ratio_worst=float(ratios.max()) if len(ratios) else math.nan,
        time_mean=float(np.mean(times)) if times else math.nan,
        clearance_min=min((r.min_clearance_m for r in records), default=math.nan),
        q_switches_mean=float(np.mean([r.q_switches for r in records])) if n else math.nan,
        jumps_mean={k: float(np.mean([r.jumps[k] for r in records])) for k in kinds})


def group(records: Sequence[RunRecord], *keys: str) -> dict[tuple, list[RunRecord]]:
    """Records grouped by the given attribute names, in first-seen order."""
    out: dict[tuple, list[RunRecord]] = {}
    for r in records:
        out.setdefault(tuple(getattr(r, k) for k in keys), []).append(r)
    return out


def shipped_worlds() -> list[str]:
    """Names of the shipped worlds of the profiles in NOISE_LEVELS, paper profile first."""
    names = [p.stem for p in default_worlds_dir().glob('*.yaml')]
    profiles = {n: load_world(n).profile for n in names}
    order = list(NOISE_LEVELS)
    return sorted((n for n in names if profiles[n] in NOISE_LEVELS),
                  key=lambda n: (order.index(profiles[n]), n))


def scenario_specs(seeds: int, quick: bool) -> list[RunSpec]:
    """Suite 1: world × controller × σ; σ = 0 once, σ > 0 with ``seeds`` seeds."""
    worlds = list(QUICK_WORLDS) if quick else shipped_worlds()
    specs = []
    for world in worlds:
        levels = NOISE_LEVELS[load_world(world).profile]
        for controller in CONTROLLERS:
            for sigma in levels:
                for seed in (range(1) if sigma == 0.0 else range(seeds)):
                    specs.append(RunSpec(world, controller, sigma, seed,
                                         keep_path=sigma == 0.0, tag='scenarios'))
    return specs


def montecarlo_specs(n: int, seed: int) -> list[RunSpec]:
    """Suite 2: n worlds per family (world seeds ``seed``..``seed+n-1``) × controller."""
    specs = []
    for family in ('a2', 'hard'):
        for k in range(n):
            world = f'random:{family}:{MC_PROFILE}:{seed + k}'
            for controller in CONTROLLERS:
                specs.append(RunSpec(world, controller, MC_NOISE, seed + k, tag=family))
    return specs


def hysteresis_specs(seeds: int) -> list[RunSpec]:
    """Suite 3: the hybrid with μ = h + λ for each h, each noise level, ``seeds`` seeds.

    h = 1 breaks the rule λ < μ − 1 on purpose, so those parameters are built unchecked.
    """
    specs = []
    for h in HYSTERESIS_H:
        mu = h + HYSTERESIS_LAMBDA
        overrides = (('mu', mu), ('lam', HYSTERESIS_LAMBDA))
        for sigma in HYSTERESIS_NOISE:
            for seed in (range(1) if sigma == 0.0 else range(seeds)):
                specs.append(RunSpec(HYSTERESIS_WORLD, 'hybrid', sigma, seed, overrides,
                                     unchecked=h <= 1.0, tag=f'h={h:g}'))
    return specs


def run_scenarios(seeds: int, quick: bool, workers: int | None = None) -> list[RunRecord]:
    """Suite 1 records."""
    return run_many(scenario_specs(seeds, quick), 'scenarios', workers)


def run_montecarlo(n: int, seed: int, workers: int | None = None) -> list[RunRecord]:
    """Suite 2 records (tag = family)."""
    return run_many(montecarlo_specs(n, seed), 'montecarlo', workers)


def run_hysteresis(seeds: int, workers: int | None = None) -> list[RunRecord]:
    """Suite 3 records (tag = 'h=<value>')."""
    return run_many(hysteresis_specs(seeds), 'hysteresis', workers)
