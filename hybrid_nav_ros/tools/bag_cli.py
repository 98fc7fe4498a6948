"""``hybrid-nav bag-info``, ``bag-recover`` and ``evaluate``: offline, no ROS graph.

``bag-info`` prints topics, types, counts, duration, storage, metadata version and the
problems found, damaged MCAP chunks included (exit 0 if none, 1 if any). ``bag-recover``
rebuilds a closed bag from the intact chunks of a truncated, footer-less or damaged MCAP
and reports what it recovered and what was lost (exit 0 if nothing was lost, 1 otherwise).
``evaluate`` re-runs the controller on the bag's recorded odom and scan (or obstacles)
through the controller node's own pipeline (:mod:`..bags.evaluate`; ``--odom-topic``,
``--scan-topic`` and ``--namespace`` choose the topics) and reports the recomputed vs recorded
commands, the modes and the run's metrics. A bag that cannot be read is bad input (exit 2,
via the CLI's HybridNavError).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from ..bags import BagReader
from ..bags.evaluate import evaluate_bag
from ..bags.recover import recover_bag
from ..control.params import coerce_values, describe, profile
from ..control.pipeline import SafetyParams
from ..errors import ParameterError
from ..perception.scan import ScanParams
from .cli_input import plot_path
from .offline import add_parameter_options, parse_overrides

EXIT_PROBLEMS = 1
SCAN_PREFIX = 'scan.'


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bag-info`` and ``evaluate`` verbs."""
    info = subparsers.add_parser('bag-info', help='describe a rosbag2 bag and its problems')
    info.add_argument('bag', help='bag directory, .mcap or .db3 file')
    info.add_argument('--json', action='store_true', help='print one JSON object')
    info.set_defaults(func=cmd_bag_info)

    rec = subparsers.add_parser('bag-recover', help='rebuild a readable bag from a truncated '
                                'or damaged MCAP recording')
    rec.add_argument('bag', help='bag directory or .mcap file')
    rec.add_argument('-o', '--output', metavar='DIR',
                     help='bag directory to create (default: BAG_recovered next to BAG)')
    rec.add_argument('--json', action='store_true', help='print one JSON object')
    rec.set_defaults(func=cmd_bag_recover)

    ev = subparsers.add_parser('evaluate', help='re-run the controller on a recorded bag')
    ev.add_argument('bag', help='bag directory, .mcap or .db3 file')
    add_parameter_options(ev)
    ev.add_argument('--tolerance', type=float, default=1e-3, metavar='M_PER_S',
                    help='command difference that counts as a divergence (default 1e-3)')
    ev.add_argument('--json', action='store_true', help='print one JSON object')
    ev.add_argument('--plot', metavar='PATH', type=plot_path,
                    help='write the path/mode figure here')
    ev.add_argument('--odom-topic', metavar='TOPIC',
                    help='odometry topic (default: the topic named odom, in any namespace)')
    ev.add_argument('--scan-topic', metavar='TOPIC',
                    help='LaserScan topic (default: the topic named scan, in any namespace)')
    ev.add_argument('--namespace', metavar='NS',
                    help='take every other role (scan, cmd_vel, controller/state, ...) only '
                    'from NS/<role> (default: any namespace)')
    ev.set_defaults(func=cmd_evaluate)


def cmd_bag_info(args: argparse.Namespace) -> int:
    """Print the bag report; exit 1 when problems were found."""
    with BagReader(args.bag) as bag:
        info = bag.info()
    print(json.dumps(info.as_dict()) if args.json else info.text())
    return EXIT_PROBLEMS if info.problems else 0


def cmd_bag_recover(args: argparse.Namespace) -> int:
    """Write the recovered bag and report it; exit 1 when something was lost."""
    source = Path(args.bag)
    output = Path(args.output) if args.output else source.with_name(
        f'{source.stem if source.is_file() else source.name}_recovered')
    recovery = recover_bag(source, output)
    print(json.dumps(recovery.as_dict()) if args.json else recovery.text())
    return EXIT_PROBLEMS if recovery.problems else 0


def split_overrides(values: dict[str, str]) -> tuple[dict, dict, dict]:
    """``--set`` names → (ControllerParams, SafetyParams, ``scan.``-prefixed ScanParams)."""
    safety_names = {i.name for i in describe(SafetyParams)}
    controller, safety, scan = {}, {}, {}
    for name, value in values.items():
        if name.startswith(SCAN_PREFIX):
            scan[name[len(SCAN_PREFIX):]] = value
        elif name in safety_names:
            safety[name] = value
        else:
            controller[name] = value
    return controller, coerce_values(safety, SafetyParams), coerce_values(scan, ScanParams)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Re-run the controller on the bag and print the comparison."""
    if not args.tolerance >= 0.0:
        raise ParameterError('--tolerance', 'must be >= 0', args.tolerance)
    controller, safety, scan = split_overrides(parse_overrides(args.overrides))
    params = profile(args.profile or 'robot', **controller)
    topics = {role: name for role, name in (('odom', args.odom_topic),
                                            ('scan', args.scan_topic)) if name}
    evaluation = evaluate_bag(
        args.bag, params, ScanParams(**scan),
        dataclasses.replace(SafetyParams(), **safety) if safety else None, args.tolerance,
        topics=topics, namespace=args.namespace)
    if args.plot:
        from .evaluate_plot import plot_evaluation  # matplotlib only when asked for
        plot_evaluation(evaluation, args.plot)
    print(json.dumps(evaluation.as_dict()) if args.json else evaluation.text())
    return 0
