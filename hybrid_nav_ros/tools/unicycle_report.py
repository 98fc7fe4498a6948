"""Unicycle results table (controller.md §7): both mappings on the TurtleBot-scale worlds.

:func:`rows` runs :func:`~..sim.unicycle_model.simulate_unicycle` for every world × mapping × seed
and aggregates per (world, mapping): success rate (reached without body contact), the worst
body clearance (axle distance to the physical disks minus the robot radius, over every arc),
mean time to goal and mean path length of the successful runs. :func:`markdown` formats them;
``python -m hybrid_nav_ros.tools.unicycle_report`` prints the table (the bench suite can call
:func:`rows` directly). With ``noise = 0`` a run is deterministic, so one seed suffices.

A world whose disks do not fit the robot (grown disks overlap, or the inflated b_o breaks
controller.md §3.5) gives a row with ``runs = 0`` and the reason in ``note``, instead of
aborting the whole table.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
from typing import Sequence

from ..control.unicycle_mapping import MAPPINGS, UnicycleParams
from ..errors import HybridNavError, ParameterError
from ..sim.closed_loop import RunResult
from ..sim.unicycle_model import simulate_unicycle
from ..sim.worlds import load_world
from .cli_input import bounded_int, finite_float
from .offline import MAX_NOISE_M

TURTLEBOT_WORLDS = ('turtlebot_1_single', 'turtlebot_2_two', 'turtlebot_3_four_down',
                    'turtlebot_4_reduction')
COLUMNS = (('world', 'world', '{}'), ('mapping', 'mapping', '{}'), ('runs', 'runs', '{}'),
           ('success', 'success_rate', '{:.0%}'),
           ('min body clearance [m]', 'min_body_clearance_m', '{:.3f}'),
           ('time to goal [s]', 'time_to_goal_s', '{:.2f}'),
           ('path length [m]', 'path_length_m', '{:.2f}'), ('note', 'note', '{}'))


def rows(worlds: Sequence[str] = TURTLEBOT_WORLDS, mappings: Sequence[str] = MAPPINGS,
         seeds: Sequence[int] = (0,), noise: float = 0.0,
         robot: UnicycleParams | None = None) -> list[dict]:
    """One dict per (world, mapping), aggregated over ``seeds`` (see module docstring).

    ``noise`` [m] is the standard deviation of the measured axle position; ``robot``
    defaults to the TurtleBot 4 :class:`UnicycleParams`. Keys: world, mapping, runs,
    success_rate, collisions, min_body_clearance_m, time_to_goal_s, path_length_m, note
    (NaN where no run qualifies).
    """
    robot = UnicycleParams() if robot is None else robot
    out = []
    for name in worlds:
        world = load_world(name)
        for mapping in mappings:
            try:
                runs = [simulate_unicycle(world, robot, mapping, noise_sigma=noise, seed=seed)
                        for seed in seeds]
            except ParameterError as err:
                out.append(_row(name, mapping, [], str(err)))
                continue
            out.append(_row(name, mapping, runs, ''))
    return out


def _row(world: str, mapping: str, runs: list[RunResult], note: str) -> dict:
    """Aggregate of one (world, mapping) cell."""
    good = [r for r in runs if r.reached and not r.collided]
    return {
        'world': world, 'mapping': mapping, 'runs': len(runs),
        'success_rate': len(good) / len(runs) if runs else math.nan,
        'collisions': sum(r.collided for r in runs),
        'min_body_clearance_m': min((r.min_clearance_m for r in runs), default=math.nan),
        'time_to_goal_s': _mean([r.time_s for r in good]),
        'path_length_m': _mean([r.path_length_m for r in good]),
        'note': note,
    }


def _mean(values: list[float]) -> float:
    return statistics.fmean(values) if values else math.nan


def markdown(table: list[dict]) -> str:
    """The rows as a Markdown table ('–' for NaN)."""
    lines = ['| ' + ' | '.join(title for title, _, _ in COLUMNS) + ' |',
             '|' + '---|' * len(COLUMNS)]
    for row in table:
        cells = ['–' if isinstance(row[key], float) and math.isnan(row[key])
                 else fmt.format(row[key]) for _, key, fmt in COLUMNS]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    """Print the table for the chosen worlds, mappings, seeds and noise."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--worlds', nargs='+', default=list(TURTLEBOT_WORLDS))
    parser.add_argument('--mappings', nargs='+', choices=MAPPINGS, default=list(MAPPINGS))
    parser.add_argument('--seeds', type=bounded_int(1, 1000), default=1,
                        help='seeds 0..N-1 per cell')
    parser.add_argument('--noise', type=finite_float(0.0, MAX_NOISE_M), default=0.0,
                        help='std. dev. of the measured axle position [m]')
    parser.add_argument('--lookahead', type=finite_float(0.0, low_open=True), default=None,
                        help='look-ahead l [m] (default: UnicycleParams, 0.1)')
    args = parser.parse_args(argv)
    robot = UnicycleParams()
    try:
        if args.lookahead is not None:
            robot = dataclasses.replace(robot, lookahead_m=args.lookahead)
        table = rows(args.worlds, args.mappings, range(args.seeds), args.noise, robot)
    except HybridNavError as exc:
        print(f'unicycle_report: {exc}', file=sys.stderr)
        return 2
    print(markdown(table), end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
