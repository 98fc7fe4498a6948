"""Checked command-line values: argparse ``type=`` functions and the horizon rule.

A bad flag must end the command with exit 2 and a message naming the option, before any
work starts: argparse does that for a ``type=`` function that raises
:class:`argparse.ArgumentTypeError` ("argument --max-time: ..."). Rules that need the world
(the horizon in control ticks) are checked after loading it by :func:`check_run_horizon`.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Callable

from ..errors import HybridNavError, WorldError
from ..sim.world_limits import MAX_TICKS, check_horizon

#: Largest accepted seed (numpy's generators take any non-negative int; 2**63 − 1 keeps
#: seeds printable as JSON integers everywhere).
MAX_SEED = 2 ** 63 - 1


def finite_float(low: float | None = None, high: float | None = None, *,
                 low_open: bool = False) -> Callable[[str], float]:
    """A ``type=`` for a finite float in [low, high] (``(low, high]`` with ``low_open``)."""
    parts = ([] if low is None else [f'> {low:g}' if low_open else f'>= {low:g}']) + \
        ([] if high is None else [f'<= {high:g}'])
    rule = ' '.join(['a finite number', ' and '.join(parts)]).strip()

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and value > high
        if not math.isfinite(value) or too_low or too_high:
            raise argparse.ArgumentTypeError(f'expected {rule}, got {text!r}')
        return value
    return parse


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """A ``type=`` for a decimal integer in [low, high]."""
    def parse(text: str) -> int:
        stripped = text.strip()
        digits = stripped.lstrip('+-')
        value = int(stripped) if digits.isdigit() and len(digits) <= 30 else None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f'expected an integer in [{low}, {high}], '
                                             f'got {text[:40]!r}')
        return value
    return parse


#: ``--seed``: a non-negative integer.
seed = bounded_int(0, MAX_SEED)


def figure_formats() -> set[str]:
    """File suffixes matplotlib can write (``png``, ``pdf``, ``svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase
    return set(FigureCanvasBase.get_supported_filetypes())


def plot_path(text: str) -> str:
    """A ``type=`` for a figure file: a known suffix, in a writable folder.

    A folder that does not exist yet is fine when its nearest existing ancestor is a
    writable folder (the figure writer creates it, as ``--plot out/r2.png`` in the README).
    """
    path = Path(text)
    formats = figure_formats()
    suffix = path.suffix.lower().lstrip('.')
    if suffix not in formats:
        raise argparse.ArgumentTypeError(
            f'expected a file name ending in one of .{", .".join(sorted(formats))}, '
            f'got {text!r}')
    try:
        parent = _existing_ancestor(path.parent)
        usable = parent.is_dir() and os.access(parent, os.W_OK) and not path.is_dir()
    except (OSError, ValueError):
        usable = False
    if not usable:
        raise argparse.ArgumentTypeError(f'{text!r}: no writable folder to write it in, or the '
                                         'path is a folder')
    return text


def _existing_ancestor(folder: Path) -> Path:
    """``folder`` or its nearest ancestor that exists (a file there makes it unusable)."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def check_run_horizon(max_time_s: float | None, rate_hz: float, option: str,
                      obstacles: int = 0) -> None:
    """``option`` (a horizon in seconds) keeps within the tick limits of
    :func:`~..sim.world_limits.check_horizon` at ``rate_hz`` among ``obstacles``."""
    if max_time_s is None:
        return
    try:
        check_horizon(max_time_s, rate_hz, option, 'arguments', MAX_TICKS, obstacles)
    except WorldError as exc:
        raise HybridNavError(f'{option}: {exc.problem}') from None


def output_error(option: str, path: object, exc: OSError) -> HybridNavError:
    """A writing failure as bad input naming the option (no traceback)."""
    return HybridNavError(f'{option}: cannot write {str(path)!r} '
                          f'({exc.strerror or type(exc).__name__})')
