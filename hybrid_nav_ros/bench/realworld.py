"""Suite 7: the real-world scenes through the scan pipeline (the TurtleBot-scale benchmark).

Every run is :func:`~..sim.scan_loop.run_scan_loop`: the fake lidar casts the *physical*
shapes (σ = 1 cm range noise, 5 % of the beams lost as +inf), the controller node's pipeline
perceives, tracks, ticks and maps the command, and contact is checked between the body and the
physical shapes over every step. Scenes: the four TurtleBot worlds as physical circles, mixed
radii, a person crossing at 0.3 and 0.5 m/s (the lidar group); walls of 1, 2 and 4 m across
the path, head-on and at 30°, a corridor with a box, two boxes with a 0.9 m gap (the walls
group); two rooms joined by a door, a U-trap, an L-shape, a corridor with a turn (the rooms
group, also run by the hybrid following the planner's path: ``hybrid+plan``). Every
controller (the hybrid and the baselines) on both robot models.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .runner import pool_context
from ..baselines import CONTROLLERS
from ..control.unicycle_mapping import UnicycleParams
from ..sim.scan_loop import ScanLoopSettings, run_scan_loop
from ..sim.worlds import load_world

#: Scene group → shipped world names (config/worlds/).
GROUPS = {
    'lidar': ('tb_phys_1_single', 'tb_phys_2_two', 'tb_phys_3_four_down', 'tb_phys_4_reduction',
              'tb_mixed_radii', 'tb_person_crossing_03', 'tb_person_crossing_05'),
    'walls': ('tb_wall_1m', 'tb_wall_2m', 'tb_wall_4m', 'tb_wall_1m_30deg', 'tb_wall_2m_30deg',
              'tb_wall_4m_30deg', 'tb_corridor_box', 'tb_two_boxes_gap'),
    'rooms': ('tb_rooms_door_09_on', 'tb_rooms_door_09_off', 'tb_rooms_door_12_on',
              'tb_rooms_door_12_off', 'tb_u_trap', 'tb_l_shape', 'tb_corridor_turn'),
}
MODELS = ('holonomic', 'unicycle')
#: The hybrid following the planner's global plan (the rooms group runs it beside the rest).
WITH_PLAN = 'hybrid+plan'
#: The CI smoke test: one scene per group, two controllers, one seed.
QUICK_SCENES = ('tb_phys_2_two', 'tb_wall_2m')
QUICK_CONTROLLERS = ('hybrid', 'apf')


@dataclass(frozen=True)
class SceneSpec:
    """One run of the suite."""

    group: str
    world: str
    controller: str
    model: str
    seed: int


@dataclass
class SceneRecord:
    """What one run did (flat, for tables and the pool)."""

    group: str
    world: str
    controller: str
    model: str
    seed: int
    outcome: str
    time_s: float
    contacts: int
    min_body_clearance_m: float
    gate_interventions: int
    blocked_ticks: int
    stuck: bool
    recoveries: int = 0


def scene_specs(seeds: int, quick: bool, groups: Sequence[str] = tuple(GROUPS)
                ) -> list[SceneSpec]:
    """Every (scene, controller, model, seed) of the suite (or of its quick smoke test).

    The hybrid runs ``seeds`` seeds per cell; each baseline :func:`baseline_seeds` of them
    (a quarter: the suite's wall time on two cores is dominated by baselines that stall until
    the horizon, and their failures show on fewer seeds).
    """
    out = []
    for group in groups:
        worlds = [w for w in GROUPS[group] if not quick or w in QUICK_SCENES]
        controllers = QUICK_CONTROLLERS if quick else tuple(CONTROLLERS)
        if group == 'rooms':
            controllers = (*controllers, WITH_PLAN)
        for world in worlds:
            for controller in controllers:
                count = seeds if controller in ('hybrid', WITH_PLAN) else baseline_seeds(seeds)
                for model in MODELS:
                    out += [SceneSpec(group, world, controller, model, s) for s in range(count)]
    return out


def baseline_seeds(seeds: int) -> int:
    """Seeds per cell of a baseline when the hybrid runs ``seeds``."""
    return max(1, seeds // 4)


def run_scene(spec: SceneSpec) -> SceneRecord:
    """One scan-pipeline run of a spec."""
    world = load_world(spec.world)
    robot = UnicycleParams() if spec.model == 'unicycle' else None
    planned = spec.controller == WITH_PLAN
    factory = CONTROLLERS['hybrid' if planned else spec.controller]
    res = run_scan_loop(world, controller=factory, robot=robot, seed=spec.seed,
                        settings=ScanLoopSettings(plan=planned))
    return SceneRecord(spec.group, spec.world, spec.controller, spec.model, spec.seed,
                       res.outcome, res.time_s, res.contacts, res.min_body_clearance_m,
                       res.gate_interventions, res.modes.get('BLOCKED', 0),
                       res.outcome == 'stuck', res.recoveries)


def run_realworld(seeds: int, quick: bool, workers: int | None = None) -> list[SceneRecord]:
    """Run the suite on a process pool, progress on stderr; records in spec order."""
    specs = scene_specs(seeds, quick)
    started = time.monotonic()
    out: list[SceneRecord | None] = [None] * len(specs)
    workers = workers or 2
    if workers == 1 or len(specs) < 4:
        for k, spec in enumerate(specs):
            out[k] = run_scene(spec)
    else:
        with pool_context().Pool(workers) as pool:
            for k, record in pool.imap_unordered(_indexed, enumerate(specs), chunksize=4):
                out[k] = record
                if k % 50 == 0:
                    sys.stderr.write(f'\rrealworld: {sum(r is not None for r in out)}/'
                                     f'{len(specs)} {time.monotonic() - started:.0f} s   ')
    sys.stderr.write(f'\rrealworld: {len(specs)} runs in {time.monotonic() - started:.0f} s\n')
    return [r for r in out if r is not None]


def _indexed(item: tuple[int, SceneSpec]) -> tuple[int, SceneRecord]:
    return item[0], run_scene(item[1])


def summary_rows(records: Sequence[SceneRecord]) -> list[dict]:
    """One row per (group, world, controller, model): rates over the seeds."""
    cells: dict[tuple, list[SceneRecord]] = {}
    for r in records:
        cells.setdefault((r.group, r.world, r.controller, r.model), []).append(r)
    rows = []
    for (group, world, controller, model), recs in cells.items():
        reached = [r for r in recs if r.outcome == 'reached']
        rows.append({
            'group': group, 'world': world, 'controller': controller, 'model': model,
            'runs': len(recs), 'reached': len(reached) / len(recs),
            'contacts': sum(r.contacts for r in recs),
            'blocked': sum(r.outcome == 'blocked' for r in recs) / len(recs),
            'stuck': sum(r.stuck for r in recs) / len(recs),
            'time_s': float(np.median([r.time_s for r in reached])) if reached else math.nan,
            'min_body_clearance_m': min(r.min_body_clearance_m for r in recs),
            'gate_interventions': sum(r.gate_interventions for r in recs),
            'recoveries': sum(r.recoveries for r in recs) / len(recs)})
    return rows


def realworld_section(records: Sequence[SceneRecord], out_dir, plot) -> list[str]:
    """Markdown of suite 7 with its plot (``plot(rows, path)`` draws it)."""
    rows = summary_rows(records)
    lines = ['## Suite 7: real-world scenes through the scan pipeline', '',
             'TurtleBot 4 scale (`turtlebot` profile: body radius 0.18 m, margin 0.05 m). Each '
             'run: the fake lidar casts the physical shapes (360 beams, σ = 1 cm, 5 % of the '
             'beams lost as +inf), the controller node\'s pipeline (perception → tracker → '
             'tick → unicycle mapping) commands the robot, and contact is the body touching a '
             'physical shape over any step; the collision gate is on (the node\'s default). '
             f'Seeds per cell: hybrid {max(r.seed for r in records) + 1 if records else 0}, '
             f'baselines {baseline_seeds(max(r.seed for r in records) + 1) if records else 0}. '
             '*reached* / *blocked* (zero command for 10 s) / '
             '*stuck* (no progress for 30 s): fractions of the seeds; *contacts*: entries into '
             'contact over all seeds; *time*: median over reached runs; *clearance*: least '
             'body-to-surface distance over all seeds; *gate*: collision-gate interventions; '
             '*recoveries*: back-offs per run (each after a STUCK or BLOCKED).',
             '']
    header = ('world', 'controller', 'model', 'reached', 'contacts', 'blocked', 'stuck',
              'time [s]', 'clearance [m]', 'gate', 'recoveries')
    for group in GROUPS:
        group_rows = [r for r in rows if r['group'] == group]
        if not group_rows:
            continue
        lines += [f'### {group}', '', '| ' + ' | '.join(header) + ' |',
                  '|' + '---|' * len(header)]
        for r in group_rows:
            lines.append('| ' + ' | '.join([
                r['world'], r['controller'], r['model'], f'{r["reached"]:.0%}',
                str(r['contacts']), f'{r["blocked"]:.0%}', f'{r["stuck"]:.0%}',
                '–' if math.isnan(r['time_s']) else f'{r["time_s"]:.1f}',
                f'{r["min_body_clearance_m"]:.3f}', str(r['gate_interventions']),
                f'{r["recoveries"]:.2f}']) + ' |')
        lines.append('')
    hybrid = [r for r in rows if r['controller'] in ('hybrid', WITH_PLAN)]
    if hybrid:
        lines += [f'Hybrid over all scenes: {sum(r["contacts"] for r in hybrid)} contacts, '
                  f'{sum(r["reached"] == 1.0 for r in hybrid)} of {len(hybrid)} cells reached '
                  'in every seed.', '']
    path = out_dir / 'bench_realworld.png'
    plot(rows, path)
    lines += [f'![real-world scenes]({path.name})', '']
    return lines
