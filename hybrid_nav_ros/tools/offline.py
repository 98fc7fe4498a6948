"""Offline verbs of ``hybrid-nav``: ``run`` (one world) and ``figures`` (all paper scenarios)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .cli_input import check_run_horizon, finite_float, output_error, plot_path, seed
from .plotting import plot_run
from ..baselines import CONTROLLERS, make_controller
from ..control.params import robot_model_of
from ..control.unicycle_mapping import MAPPINGS, UnicycleParams
from ..errors import HybridNavError
from ..sim.closed_loop import RunResult, simulate
from ..sim.unicycle_model import simulate_unicycle
from ..sim.world_limits import MAX_TICKS
from ..sim.worlds import World, default_worlds_dir, load_world

#: Largest --noise [m]: beyond a few metres the measured position is meaningless.
MAX_NOISE_M = 10.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` and ``figures`` verbs."""
    run = subparsers.add_parser('run', help='simulate one world offline')
    run.add_argument('world', help='world YAML path, or the name of a shipped world')
    add_parameter_options(run)
    run.add_argument('--controller', default='hybrid', choices=list(CONTROLLERS),
                     help='the hybrid controller (default) or a controller.md §6 baseline')
    run.add_argument('--robot-model', choices=('holonomic', 'unicycle'), default=None,
                     help='point mass, or differential drive (controller.md §7) with the '
                     'hybrid law; '
                     'default: the profile\'s (unicycle for turtlebot)')
    run.add_argument('--mapping', choices=MAPPINGS, default='lookahead',
                     help='unicycle: look-ahead point (default) or heading alignment')
    run.add_argument('--noise', type=finite_float(0.0, MAX_NOISE_M), default=0.0,
                     metavar='SIGMA', help='std. dev. of position measurement noise [m]')
    run.add_argument('--seed', type=seed, default=None, help='noise seed (integer >= 0)')
    run.add_argument('--max-time', type=finite_float(0.0, low_open=True), default=None,
                     metavar='S', help='simulation horizon [s] (default: the world\'s '
                     f'max_time_s; at most {MAX_TICKS} control ticks)')
    run.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    run.add_argument('--plot', metavar='PATH', type=plot_path,
                     help='write the paper-style figure here (.png, .pdf, .svg, ...)')
    run.set_defaults(func=cmd_run)

    figures = subparsers.add_parser('figures', help='regenerate the figures of all shipped '
                                    'paper scenarios')
    figures.add_argument('outdir', help='folder for the PNG files')
    figures.set_defaults(func=cmd_figures)


def add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """``--profile NAME`` and repeatable ``--set NAME=VALUE`` (shared with other verbs)."""
    parser.add_argument('--profile', default=None,
                        help='parameter profile (default: the world\'s, else robot)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='override one controller parameter')


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``['k=2', 'mu=1.3']`` → ``{'k': '2', 'mu': '1.3'}``; values are coerced later."""
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or not name.strip():
            raise HybridNavError(f'--set expects NAME=VALUE, got {item!r}')
        out[name.strip()] = value.strip()
    return out


def summary_line(result: RunResult) -> str:
    """One human-readable line per run."""
    j = result.jumps
    return (f'{result.world:30s} reached={str(result.reached):5s} '
            f'collided={str(result.collided):5s} blocked={str(result.blocked):5s} '
            f't={result.time_s:6.2f}s path={result.path_length_m:6.3f}m '
            f'clearance={result.min_clearance_m:+.4f}m jumps D1a={j["D1a"]} D1b={j["D1b"]} '
            f'D2={j["D2"]} D3={j["D3"]} escapes={result.escapes} q_switches={result.q_switches}')


def cmd_run(args: argparse.Namespace) -> int:
    """Simulate one world; print a summary line or the JSON object; optional figure."""
    world = load_world(args.world, args.profile, parse_overrides(args.overrides))
    check_run_horizon(args.max_time, world.params.control_rate_hz, '--max-time',
                      len(world.obstacles))
    if (args.robot_model or robot_model_of(world.profile)) == 'unicycle':
        if args.controller != 'hybrid':
            raise HybridNavError('--robot-model unicycle drives the hybrid controller only')
        result = simulate_unicycle(world, UnicycleParams(mapping=args.mapping),
                                   noise_sigma=args.noise, seed=args.seed,
                                   max_time_s=args.max_time)
    else:
        controller = make_controller(args.controller, world.params, world.target)
        result = simulate(world, controller, noise_sigma=args.noise, seed=args.seed,
                          max_time_s=args.max_time, name=args.controller)
    if args.plot:
        write_plot(result, world, args.plot, '--plot')
    if args.json:
        print(json.dumps(result.summary()))
    else:
        print(summary_line(result))
    return 0


def write_plot(result: RunResult, world: World, path: str | Path, option: str) -> None:
    """:func:`plot_run`, with a failure to write the file as bad input naming ``option``."""
    try:
        plot_run(result, world, path)
    except OSError as exc:
        raise output_error(option, path, exc) from None


def paper_worlds() -> list[World]:
    """Every shipped world that uses the paper profile (paper_* and code_* files)."""
    worlds = [load_world(p) for p in sorted(default_worlds_dir().glob('*.yaml'))]
    return [w for w in worlds if w.profile == 'paper']


def cmd_figures(args: argparse.Namespace) -> int:
    """One figure per paper scenario in OUTDIR, and a summary line for each."""
    out = Path(args.outdir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error('outdir', out, exc) from None
    for world in paper_worlds():
        result = simulate(world)
        write_plot(result, world, out / f'{world.name}.png', 'outdir')
        print(summary_line(result))
    return 0
