"""``hybrid-nav``: one command line for offline work (run, figures, bench, bags).

Each verb lives in its own module exposing ``register(subparsers)``; the verb's handler is
stored as ``func`` and returns the exit status: 0 when it ran, 2 on bad input (the reason
goes to stderr, never a traceback), 130 when interrupted by Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from .errors import HybridNavError

VERB_MODULES = (
    'hybrid_nav_ros.tools.offline',
    'hybrid_nav_ros.tools.bag_cli',
    'hybrid_nav_ros.bench.cli',
)

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every verb module registered."""
    parser = argparse.ArgumentParser(prog='hybrid-nav', description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest='verb', required=True, metavar='VERB')
    for name in VERB_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:           # argparse: 2 on bad usage, 0 on --help
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except HybridNavError as exc:
        print(f'hybrid-nav {args.verb}: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:           # Ctrl-C: the shell's status for SIGINT, no traceback
        print(f'hybrid-nav {args.verb}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == '__main__':
    sys.exit(main())
