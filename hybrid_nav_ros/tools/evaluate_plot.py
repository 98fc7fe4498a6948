"""Figure of ``hybrid-nav evaluate --plot``: path, detections, jumps and the mode timeline.

Left: the recorded odometry path, the obstacle centres the controller extracted from the
scans (or received), the target and the recomputed jumps (markers of tools.plotting).
Right, top: recorded vs recomputed speed per tick; bottom: the mode timeline, recorded and
recomputed, one coloured band per mode.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use(os.environ.get('MPLBACKEND', 'Agg'))
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402

from ..bags.evaluate import Evaluation  # noqa: E402
from .plotting import JUMP_MARKERS, save_figure  # noqa: E402


def plot_evaluation(ev: Evaluation, path: str | os.PathLike) -> None:
    """Write the evaluation figure to ``path`` (format from the suffix)."""
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1)
    ax_speed = fig.add_subplot(2, 2, 2)
    ax_mode = fig.add_subplot(2, 2, 4, sharex=ax_speed)
    _draw_map(ax, ev)
    _draw_speeds(ax_speed, ev)
    _draw_modes(ax_mode, ev)
    diff = ev.command_difference()
    summary = ('no recorded cmd_vel' if not diff['compared_ticks'] else
               f'max |du| {diff["max"]:.3g} m/s, RMS {diff["rms"]:.3g} m/s')
    fig.suptitle(f'{os.path.basename(str(ev.bag).rstrip("/"))}: {len(ev.ticks)} ticks, '
                 f'{summary}')
    save_figure(fig, path)


def _draw_map(ax: plt.Axes, ev: Evaluation) -> None:
    if len(ev.detections):
        ax.scatter(ev.detections[:, 0], ev.detections[:, 1], s=4, c='0.6',
                   label='detected centres')
    if len(ev.path):
        ax.plot(ev.path[:, 0], ev.path[:, 1], 'k-', lw=1.2, label='odometry path')
        ax.plot(*ev.path[0], 'ks', ms=6, label='start')
    if ev.target is not None:
        ax.plot(*ev.target, 'k*', ms=12, label='target')
    for kind, (marker, colour) in JUMP_MARKERS.items():
        pts = [t.position for t in ev.ticks if kind in t.events and t.position is not None]
        if pts:
            ax.plot(*np.array(pts).T, marker, color=colour, ls='none', label=kind)
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend(fontsize=7, loc='best')


def _draw_speeds(ax: plt.Axes, ev: Evaluation) -> None:
    t0 = ev.ticks[0].t if ev.ticks else 0.0
    t = np.array([k.t - t0 for k in ev.ticks])
    ax.plot(t, [np.hypot(*k.recomputed) for k in ev.ticks], label='recomputed')
    rec = [(k.t - t0, np.hypot(*k.recorded)) for k in ev.ticks if k.recorded is not None]
    if rec:
        ax.plot(*np.array(rec).T, '--', label='recorded')
    ax.set_ylabel('|u| [m/s]')
    ax.legend(fontsize=7)


def _draw_modes(ax: plt.Axes, ev: Evaluation) -> None:
    modes = sorted({k.mode for k in ev.ticks} | {k.recorded_mode for k in ev.ticks
                                                 if k.recorded_mode})
    colours = {m: plt.cm.tab10(i % 10) for i, m in enumerate(modes)}
    t0 = ev.ticks[0].t if ev.ticks else 0.0
    for row, attr in enumerate(('mode', 'recorded_mode')):
        for a, b in zip(ev.ticks, ev.ticks[1:]):
            mode = getattr(a, attr)
            if mode:
                ax.barh(row, b.t - a.t, left=a.t - t0, color=colours[mode], height=0.8)
    ax.set_yticks([0, 1], ['recomputed', 'recorded'])
    ax.set_xlabel('t [s]')
    ax.legend(handles=[plt.Rectangle((0, 0), 1, 1, color=c) for c in colours.values()],
              labels=list(colours), fontsize=6, ncol=3, loc='upper right')
