"""Figures in the style of the paper: the path among obstacles (Figs. 5, 7–9) and V_q(t) (Fig. 6).

Left panel: obstacle balls ``o_i + b_o B``, the wedge boundaries ∂H_q that were used, the
detection region ``x + cB`` at each detection jump (D1a/D1b), the path coloured by q and
marked at every jump. Right panel: V_q along flows (finite values only; ESCAPE has V = ∞).
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use(os.environ.get('MPLBACKEND', 'Agg'))
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from ..control.geometry import ObstacleFrame, wedge_boundary  # noqa: E402
from ..sim.closed_loop import RunResult  # noqa: E402
from ..sim.worlds import World  # noqa: E402

Q_COLOURS = {1: 'tab:blue', 2: 'tab:orange'}
JUMP_MARKERS = {'D1a': ('o', 'tab:green'), 'D1b': ('s', 'tab:red'),
                'D2': ('^', 'tab:purple'), 'D3': ('x', 'black')}


def plot_run(result: RunResult, world: World, path: str | os.PathLike,
             title: str | None = None) -> None:
    """Write the two-panel figure of one run to ``path`` (format from the suffix)."""
    fig, (ax, ax_v) = plt.subplots(1, 2, figsize=(12, 4.8),
                                   gridspec_kw={'width_ratios': [1.6, 1]})
    draw_world(ax, world)
    draw_wedges(ax, result, world)
    draw_detections(ax, result)
    draw_path(ax, result)
    draw_potential(ax_v, result)
    outcome = 'reached' if result.reached else ('collided' if result.collided else
                                                'blocked' if result.blocked else 'timed out')
    fig.suptitle(title or f'{world.name} [{result.controller}]: {outcome} in '
                 f'{result.time_s:.2f} s, path {result.path_length_m:.2f} m, min clearance '
                 f'{result.min_clearance_m:.3f} m')
    save_figure(fig, path)


def save_figure(fig: plt.Figure, path: str | os.PathLike) -> None:
    """Lay out, write (creating missing parent folders, e.g. ``out/``) and close ``fig``."""
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.fspath(path)) or '.', exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_world(ax: plt.Axes, world: World) -> None:
    """Obstacle balls, start and target, equal axes with a margin."""
    obs = world.obstacles
    for k, (c, r) in enumerate(zip(obs.centres, obs.radii)):
        ax.add_patch(Circle(c, r, facecolor='0.8', edgecolor='0.3', zorder=1))
        ax.plot(*c, 'k+', zorder=2)
        ax.annotate(f'o{k + 1}', c, textcoords='offset points', xytext=(4, 4), fontsize=8)
    ax.plot(*world.start, 'ks', ms=6, label='start')
    ax.plot(*world.target, 'k*', ms=12, label='target $x_t$')
    pts = np.vstack([obs.centres, [world.start], [world.target]]) if len(obs) else \
        np.array([world.start, world.target])
    pad = 2.0 * (world.params.obstacle_radius + world.params.c0)
    ax.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
    ax.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    ax.set_aspect('equal')
    ax.set_xlabel('$x_1$ [m]')
    ax.set_ylabel('$x_2$ [m]')


def draw_wedges(ax: plt.Axes, result: RunResult, world: World) -> None:
    """Boundary of H_q (controller.md §3.3) for every (ℓ, q) the controller flowed with."""
    traj = result.trajectory
    used = set()
    for k, mode in enumerate(traj.mode):
        if mode == 'AVOIDING':
            used.add((_ell_at(result, k), traj.q[k]))
    prm = world.params
    arm = 3.0 * (prm.obstacle_radius + prm.c0)
    for ell, q in sorted(u for u in used if u[0] is not None):
        centre, radius = ell
        frame = ObstacleFrame.toward(centre, world.target)
        line = wedge_boundary(frame, q, prm.safety_radius(radius), arm)
        ax.plot(line[:, 0], line[:, 1], '--', color=Q_COLOURS[q], lw=1.0, zorder=2)


def _ell_at(result: RunResult, k: int) -> tuple | None:
    """The stored obstacle (centre, radius) in force at tick k, from the jump log."""
    t = result.trajectory.t[k]
    ell = None
    for ev, _ in result.trajectory.events:
        if ev.t > t:
            break
        ell = None if ev.after.ell is None else (tuple(ev.after.ell), ev.after.ell_radius)
    return ell


def draw_detections(ax: plt.Axes, result: RunResult) -> None:
    """Detection region x + cB (paper eq. 2) where a detection jump fired."""
    for ev, x in result.trajectory.events:
        if ev.kind in ('D1a', 'D1b'):
            ax.add_patch(Circle(x, ev.before.c, fill=False, ls=':', lw=0.8,
                                edgecolor=JUMP_MARKERS[ev.kind][1], zorder=3))


def draw_path(ax: plt.Axes, result: RunResult) -> None:
    """The path coloured by q, with a marker at every jump."""
    xy = result.trajectory.positions()
    if len(xy) >= 2:
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        colours = [Q_COLOURS[q] for q in result.trajectory.q[:-1]]
        ax.add_collection(LineCollection(segments, colors=colours, lw=2.0, zorder=4))
    for q, colour in Q_COLOURS.items():
        ax.plot([], [], color=colour, lw=2, label=f'path, q = {q}')
    seen = set()
    for ev, x in result.trajectory.events:
        marker, colour = JUMP_MARKERS.get(ev.kind, ('.', 'k'))
        ax.plot(*x, marker, color=colour, ms=5, mfc='none', zorder=5,
                label=f'jump {ev.kind}' if ev.kind not in seen else None)
        seen.add(ev.kind)
    ax.legend(loc='best', fontsize=7)


def draw_potential(ax: plt.Axes, result: RunResult) -> None:
    """V_q(t) along flows (paper Fig. 6), log scale, jumps as thin vertical lines."""
    t = np.asarray(result.trajectory.t)
    v = np.asarray(result.trajectory.potential, dtype=float)
    finite = np.isfinite(v) & (v > 0)
    ax.semilogy(t[finite], v[finite], color='tab:blue', lw=1.5)
    for ev, _ in result.trajectory.events:
        ax.axvline(ev.t, color=JUMP_MARKERS.get(ev.kind, ('.', '0.7'))[1], lw=0.5, alpha=0.6)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('$V_q(x)$ [m$^2$]')
    ax.set_title('$V_q$ along flows (jumps marked)', fontsize=9)
    ax.grid(True, which='both', alpha=0.3)
