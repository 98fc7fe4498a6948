"""Moving obstacles: what the tracked velocities do to the obstacles the automaton sees (R5).

The hybrid law of the paper is designed for static obstacles. A tracked obstacle moving at
speed |v_i| can close a gap of |v_i|·τ in τ seconds, so each obstacle handed to the automaton
is grown by that much (the choice made here; shortening the collision gate's horizon instead
would weaken the last-line layer exactly when something moves):

    ρ_i⁺ = ρ_i + min(τ·|v_i|, Δρ_max)   if |v_i| ≥ v_min,  else ρ_i.

* τ (``inflation_s``) is the look-ahead of the growth: about the time the robot needs to
  turn away or stop (the TurtleBot brakes from 0.3 m/s within a control tick, but its
  avoidance manoeuvre takes about a second).
* Δρ_max (``max_inflation_m``) caps it: a person walking at 0.5 m/s must not become a disk
  the hybrid law cannot pass (b_o + c0 > √2·(b_o + δ) bounds the radius), nor block a
  corridor; what the cap leaves uncovered is the collision gate's job.
* v_min (``min_speed_mps``) keeps the velocity noise of static tracks (alpha-beta filter on
  σ = 1 cm returns) from inflating walls and pillars.

Only disks grow (a person, a cart): a wall's track "moves" while more of it comes into view
(its centre shifts along it), which is not motion. Only the radius grows, the centre stays, so
the id (the stored ℓ) is unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..compiled import kernel
from .geometry import Obstacles
from .params import check_fields, param_field


@dataclass(frozen=True)
class MovingParams:
    """Growth of moving tracks before the automaton sees them (module docstring)."""

    inflation_s: float = param_field(
        0.5, 's', 'tau: a track moving at |v| is grown by tau*|v| before the hybrid law sees '
        'it (the gap it can close in tau); 0 = moving obstacles are treated as static',
        low=0.0, high=5.0)
    max_inflation_m: float = param_field(
        0.15, 'm', 'cap of the growth tau*|v| (keeps a fast track passable; the collision '
        'gate covers the rest)', low=0.0, high=1.0)
    min_speed_mps: float = param_field(
        0.1, 'm/s', 'tracks slower than this are static (velocity noise of the track filter '
        'must not grow walls)', low=0.0, high=5.0)

    def __post_init__(self) -> None:
        check_fields(self)


def inflate_moving(obstacles: Obstacles, velocities: np.ndarray,
                   params: MovingParams) -> Obstacles:
    """``obstacles`` with the disks' ρ_i grown by min(τ·|v_i|, Δρ_max) where |v_i| ≥ v_min.

    ``velocities`` (m, 2) are row for row with ``obstacles`` (the tracker's
    ``velocities()``); non-finite rows count as static. Returns ``obstacles`` itself when
    nothing grows (no copy on the hot path of a static scene).
    """
    if not len(obstacles) or params.inflation_s == 0.0 or params.max_inflation_m == 0.0:
        return obstacles
    v = np.asarray(velocities, dtype=float).reshape(-1, 2)
    radii, grew = _grown_radii(v, obstacles.half_axes, obstacles.radii, params.inflation_s,
                               params.max_inflation_m, params.min_speed_mps)
    if not grew:
        return obstacles                    # the usual case: nothing moves
    return Obstacles.trusted(obstacles.centres, radii, obstacles.ids, obstacles.half_axes)


def any_moves(fastest_disk_speed: float, params: MovingParams) -> bool:
    """True when some track moves by :func:`moves`, given the largest |v| of the disk tracks
    (the tracker's ``fastest_disk_speed``, −inf without disks): a static scene skips the
    per-track and per-return passes."""
    return fastest_disk_speed >= params.min_speed_mps


@kernel
def moves(vx: float, vy: float, hx: float, hy: float, min_speed: float) -> bool:
    """True when a track of velocity (vx, vy) and half axis (hx, hy) moves: a disk (zero
    half axis) with |v| ≥ ``min_speed`` (a non-finite velocity counts as static)."""
    return math.sqrt(vx * vx + vy * vy) >= min_speed and hx == 0.0 and hy == 0.0


@kernel
def _grown_radii(velocities: np.ndarray, half_axes: np.ndarray, radii: np.ndarray, tau: float,
                 cap: float, min_speed: float) -> tuple[np.ndarray, bool]:
    """ρ_i + min(τ·|v_i|, Δρ_max) for the tracks that move (:func:`moves`), ρ_i for the
    others, and whether any moves: one compiled pass over the tracks."""
    out = radii.copy()
    grew = False
    for k in range(len(radii)):
        vx, vy = velocities[k, 0], velocities[k, 1]
        if moves(vx, vy, half_axes[k, 0], half_axes[k, 1], min_speed):
            out[k] = radii[k] + min(tau * math.sqrt(vx * vx + vy * vy), cap)
            grew = True
    return out, grew


@kernel
def return_velocities(points: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                      half_axes: np.ndarray, velocities: np.ndarray, min_speed: float
                      ) -> tuple[np.ndarray, bool]:
    """The velocity of the moving track (:func:`moves`) each point lies on (inside its disk:
    |p − c_k| ≤ ρ_k; a later track wins where disks overlap), zero elsewhere; and whether
    any point got a non-zero one. One compiled pass: tracks + points × moving tracks."""
    out = np.zeros((points.shape[0], 2))
    moving = False
    for k in range(len(radii)):
        vx, vy = velocities[k, 0], velocities[k, 1]
        if not moves(vx, vy, half_axes[k, 0], half_axes[k, 1], min_speed):
            continue
        cx, cy, r2 = centres[k, 0], centres[k, 1], radii[k] * radii[k]
        for i in range(points.shape[0]):
            dx, dy = points[i, 0] - cx, points[i, 1] - cy
            if dx * dx + dy * dy <= r2:
                out[i, 0], out[i, 1] = vx, vy
    for i in range(points.shape[0]):
        moving = moving or out[i, 0] != 0.0 or out[i, 1] != 0.0
    return out, moving
