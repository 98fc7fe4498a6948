"""``hybrid-nav bench all|scenarios|montecarlo|hysteresis|compute|latency|unicycle|realworld``.

Runs the chosen suites, prints the headline figures, and writes ``<out>/benchmarks.md``
with the plots ``<out>/bench_*.png`` (default ``docs/``). ``--quick`` is the CI smoke test:
two scenarios, 2 seeds, 10 random worlds per family, short timing loops, 20 Hz latency only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .compute import run_compute
from .realworld import run_realworld, summary_rows
from .report import BenchResults, write_report
from .suites import group, summarize
from .unicycle import run_unicycle
from ..bench import suites
from ..tools.cli_input import MAX_SEED, bounded_int, output_error

SUITES = ('scenarios', 'montecarlo', 'hysteresis', 'compute', 'latency', 'unicycle',
          'realworld')
DEFAULT_N = 1000
DEFAULT_SEEDS = 20
QUICK_N = 10
QUICK_SEEDS = 2
#: Upper bounds of the size flags (far above the defaults; they keep a typo from queueing
#: years of work).
MAX_N = 100_000
MAX_SEEDS = 1_000
MAX_WORKERS = 256


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bench`` verb."""
    bench = subparsers.add_parser('bench', help='run the benchmark suites and write '
                                  'docs/benchmarks.md with plots')
    bench.add_argument('suite', choices=('all',) + SUITES, help='which suite(s) to run')
    bench.add_argument('--quick', action='store_true',
                       help='CI smoke test: few worlds, seeds and timing calls')
    bench.add_argument('--n', type=bounded_int(1, MAX_N), default=None, metavar='N',
                       help=f'random worlds per family (default {DEFAULT_N}, '
                       f'quick {QUICK_N})')
    bench.add_argument('--seeds', type=bounded_int(1, MAX_SEEDS), default=None, metavar='K',
                       help=f'noise seeds per noisy case (default {DEFAULT_SEEDS}, '
                       f'quick {QUICK_SEEDS})')
    bench.add_argument('--world-seed', type=bounded_int(0, MAX_SEED - MAX_N), default=0,
                       metavar='S',
                       help='first random-world seed of the Monte Carlo suite')
    bench.add_argument('--workers', type=bounded_int(1, MAX_WORKERS), default=None,
                       metavar='W',
                       help='worker processes (default: all cores)')
    bench.add_argument('--out', default='docs', metavar='DIR',
                       help='folder for benchmarks.md and bench_*.png (default docs/)')
    bench.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the suites, write the report, print the headline."""
    n = args.n if args.n is not None else (QUICK_N if args.quick else DEFAULT_N)
    default_seeds = QUICK_SEEDS if args.quick else DEFAULT_SEEDS
    seeds = args.seeds if args.seeds is not None else default_seeds
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error('--out', args.out, exc) from None
    chosen = SUITES if args.suite == 'all' else (args.suite,)
    command = 'hybrid-nav bench ' + ' '.join(sys.argv[2:] if sys.argv[1:2] == ['bench']
                                             else [args.suite])
    results = BenchResults(command=command, settings={
        'quick': args.quick, 'N per family': n, 'seeds': seeds,
        'world seeds': f'{args.world_seed}..{args.world_seed + n - 1}',
        'workers': args.workers or 'all cores'})
    for suite in chosen:
        started = time.monotonic()
        _run_suite(suite, results, n, seeds, args)
        results.durations[suite] = time.monotonic() - started
    path = write_report(results, Path(args.out))
    _print_headline(results)
    print(f'report: {path}')
    return 0


def _run_suite(suite: str, results: BenchResults, n: int, seeds: int,
               args: argparse.Namespace) -> None:
    if suite == 'scenarios':
        results.scenarios = suites.run_scenarios(seeds, args.quick, args.workers)
    elif suite == 'montecarlo':
        results.montecarlo = suites.run_montecarlo(n, args.world_seed, args.workers)
    elif suite == 'hysteresis':
        results.hysteresis = suites.run_hysteresis(seeds, args.workers)
    elif suite == 'compute':
        results.compute = run_compute(args.quick)
    elif suite == 'unicycle':
        results.unicycle = run_unicycle(seeds, args.quick)
    elif suite == 'realworld':
        results.realworld = run_realworld(seeds, args.quick, args.workers)
    else:
        from .latency import run_latency
        results.latency, results.latency_note = run_latency(args.quick)


def _print_headline(results: BenchResults) -> None:
    if results.montecarlo:
        print('Monte Carlo: family controller success collision ratio-median ratio-p90 '
              'ratio-worst')
        for (family, ctl), recs in group(results.montecarlo, 'tag', 'controller').items():
            s = summarize(recs)
            print(f'  {family:5s} {ctl:13s} {s.reached:6.1%} {s.collided:6.1%} '
                  f'{s.ratio_median:6.3f} {s.ratio_p90:6.3f} {s.ratio_worst:6.3f}')
    if results.compute:
        figures = results.compute[1]
        print(f'compute: hybrid/bare = {figures["hybrid_over_bare"]:.2f}, scan→command '
              f'360 beams median {figures["pipeline360_median_us"]:.0f} µs '
              f'(best pass {figures["pipeline360_best_median_us"]:.0f} µs), with range noise '
              f'{figures["noisy_pipeline360_median_us"]:.0f} µs '
              f'(best pass {figures["noisy_pipeline360_best_median_us"]:.0f} µs); published '
              f'before: median {figures["published_pipeline360_median_us"]:.0f} µs (best pass '
              f'{figures["published_pipeline360_best_median_us"]:.0f} µs); dense scene '
              f'(>= {figures["dense_min_returns"]:.0f} returns) median '
              f'{figures["dense_pipeline360_median_us"]:.0f} µs (best pass '
              f'{figures["dense_pipeline360_best_median_us"]:.0f} µs)')
    for row in results.unicycle or ():
        print(f'unicycle: {row["world"]} {row["mapping"]} σ={row["noise_m"]:g} success '
              f'{row["success_rate"]:.0%} body clearance {row["min_body_clearance_m"]:.3f} m '
              f'time {row["time_to_goal_s"]:.2f} s')
    for row in summary_rows(results.realworld or ()):
        if row['controller'] == 'hybrid':
            print(f'realworld: {row["world"]} {row["model"]} reached {row["reached"]:.0%} '
                  f'contacts {row["contacts"]} clearance {row["min_body_clearance_m"]:.3f} m')
    if results.latency:
        for row in results.latency:
            print('latency: ' + ', '.join(f'{k}={v:.3g}' if isinstance(v, float) else
                                          f'{k}={v}' for k, v in row.items()))
