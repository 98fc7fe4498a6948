"""The collision gate: the last stage of the controller, on the raw lidar returns (REAL_WORLD R5).

The hybrid law keeps the body out of every *perceived* obstacle grown by the margin. What it
cannot see — a perception error, a person who walks into the path, a return the fit left out —
is the gate's job. It runs after the hybrid law and the unicycle mapping, on the valid returns
of the latest scan in ``base_link``, and scales the command like the "approach" behaviour of
Nav2's collision monitor, with its "stop" behaviour as the limit:

* **Prediction.** The command (holonomic ``(vx, vy)``, or unicycle ``(v, ω)``) is held for the
  horizon T. The body is a disk of radius r_body about base_link; the path of its centre is a
  straight line (holonomic, or ω = 0) or a circular arc (unicycle). Scaling the command by
  s ∈ [0, 1] moves along the *same* path, s times as far.
* **Contact distance (G1).** σ_c is the path length after which the body centre first comes
  within ``r_body + stop_margin`` of some return, solved in closed form per return: for a line
  the smaller root of ``|σ·û − p|² = R²``; for an arc of radius ρ_a about C the law of cosines
  ``R² = ρ_a² + D² − 2ρ_a·D·cos Δ`` gives the angle Δ* at which the circle about p is met.
* **Scale (G2).** ``s = min(1, σ_c / (|v|·T))``: the robot would reach the contact distance
  exactly at the end of the horizon. Applied every tick, the remaining distance decays like
  ``exp(−t/T)``, so the body never reaches the stop margin of a static return (one tick moves
  ``s·|v|·Δt = σ_c·Δt/T < σ_c``), and it stops smoothly instead of at a wall.
* **Already inside (G3).** If some return is already within ``r_body + stop_margin``, the
  command passes only if it moves the body away from the nearest returns: every return
  within ``inside_tolerance`` of the nearest distance (its velocity has a positive component
  away from each, to first order); otherwise translation stops. Receding from the nearest
  patch of a surface is receding from the surface (a person walking into the robot from
  behind does not freeze it in place); a farther return inside the reach can only become
  the nearest by closing the tolerance band first, so the least distance drops by at most
  ``max(0, |v|·Δt − inside_tolerance)`` per tick (none at v_max·Δt ≤ 0.015 m of the shipped
  profiles).
* **Rotation.** The body is a disk about base_link, so turning in place never collides; when
  translation stops a unicycle keeps its ω (it may need to turn away).

The returns are what the lidar saw *now*; a moving obstacle can still close the gap after the
command (the gate cannot push the robot away from a person walking into it), which is why the
prediction horizon is long compared with the tick (default 1 s vs 0.05 s): at 0.5 m/s a
person covers 0.05 m per tick, inside the default stop margin.

The gate never makes a command non-finite: s is clipped to [0, 1] and a non-finite input
command is stopped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..perception.laser import LaserMount
from .params import check_fields, param_field

#: |ω|·(horizon path) below which an arc is treated as a line [rad] (curvature negligible).
STRAIGHT_TURN_RAD = 1e-6


@dataclass(frozen=True)
class GateParams:
    """Parameters of the collision gate (REAL_WORLD R5)."""

    enabled: bool = param_field(
        True, '', 'run the collision gate on the raw scan after the hybrid law (read-only: a '
        'safety layer cannot be switched off at run time)', dynamic=False)
    horizon_s: float = param_field(
        1.0, 's', 'T: the command is scaled so the body reaches the stop margin no sooner '
        'than T; also the time constant of the slow-down near a return', low=0.05, high=10.0)
    stop_margin_m: float = param_field(
        0.05, 'm', 'the body never comes closer than this to a valid return (the last-line '
        'margin; keep it below the controller margin so the gate only acts on surprises)',
        low=0.0, high=1.0)
    inside_tolerance_m: float = param_field(
        0.02, 'm', 'inside the stop margin a command must recede from every return within '
        'this of the nearest one; keep it above v_max*dt (one tick of travel)',
        low=0.0, high=0.2)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class GateResult:
    """The gated command and what the gate did."""

    vx: float
    vy: float
    wz: float
    scale: float              # applied scale s ∈ [0, 1] of the translation
    contact_distance: float   # σ_c [m] along the predicted path (inf: free over the horizon)
    reason: str               # '' when the command passed unchanged

    @property
    def intervened(self) -> bool:
        """True when the gate changed the command."""
        return bool(self.reason)


def gate_command(vx: float, vy: float, wz: float, points: np.ndarray, body_radius: float,
                 params: GateParams, unicycle: bool) -> GateResult:
    """Scale the body-frame command so the body keeps ``stop_margin`` from every return.

    ``points`` are the valid returns in base_link, shape (n, 2). Holonomic: ``(vx, vy)`` is
    the translation and ``wz`` is passed through. Unicycle: ``vx = v``, ``vy`` must be 0, and
    the path is the arc of (v, ω).
    """
    if not all(math.isfinite(c) for c in (vx, vy, wz)):
        return GateResult(0.0, 0.0, 0.0, 0.0, 0.0, 'non-finite command')
    if not params.enabled:
        return GateResult(vx, vy, wz, 1.0, math.inf, '')
    speed = math.hypot(vx, vy)
    if speed == 0.0 or len(points) == 0:
        return GateResult(vx, vy, wz, 1.0, math.inf, '')
    reach = body_radius + params.stop_margin_m
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    squared = np.einsum('ij,ij->i', pts, pts)
    nearest = math.sqrt(float(squared.min()))
    if nearest < reach:
        band = nearest + params.inside_tolerance_m
        return _inside(vx, vy, wz, pts[squared <= band * band])
    travel = speed * params.horizon_s
    # The body centre stays within ``travel`` of the origin over the horizon, so a return
    # beyond reach + travel cannot be met before the horizon: exact to leave it out.
    if nearest >= reach + travel:
        return GateResult(vx, vy, wz, 1.0, math.inf, '')
    pts = pts[squared < (reach + travel) ** 2]
    if unicycle and abs(wz) * params.horizon_s > STRAIGHT_TURN_RAD:
        sigma = arc_contact_distance(vx, wz, pts, reach)
    else:
        sigma = line_contact_distance(vx / speed, vy / speed, pts, reach)
    if sigma >= travel:
        return GateResult(vx, vy, wz, 1.0, sigma, '')
    scale = max(0.0, min(1.0, sigma / travel))
    # Unicycle: scale v and ω together (same arc); holonomic: ω is not part of the path.
    w_out = wz * scale if unicycle else wz
    return GateResult(vx * scale, vy * scale, w_out, scale, sigma,
                      f'return within {sigma:.2f} m of the predicted path: scaled to {scale:.2f}')


def line_contact_distance(ux: float, uy: float, points: np.ndarray, reach: float) -> float:
    """First σ ≥ 0 with |σ·û − p| = reach for some p (G1, straight path); inf if none.

    Every p lies outside the reach at σ = 0 (checked by the caller), so a root exists only
    ahead or behind; the smaller root ``σ = û·p − √((û·p)² − |p|² + reach²)`` is the entry.
    """
    along = points[:, 0] * ux + points[:, 1] * uy
    disc = along * along - np.einsum('ij,ij->i', points, points) + reach * reach
    hit = (disc >= 0.0) & (along > 0.0)
    if not hit.any():
        return math.inf
    return float((along[hit] - np.sqrt(disc[hit])).min())


def arc_contact_distance(v: float, omega: float, points: np.ndarray, reach: float) -> float:
    """First arc length σ ≥ 0 at which the body centre on the arc of (v, ω) meets a reach
    circle about some p (G1, unicycle); inf if none within one full turn.

    The centre moves on the circle of radius ρ_a = |v/ω| about C = (0, v/ω) in base_link,
    starting at the origin and turning about C in the sense of ω. A point at distance D from
    C is met when the angle between (c − C) and (p − C) reaches Δ* with
    ``cos Δ* = (ρ_a² + D² − reach²) / (2·ρ_a·D)`` (law of cosines).
    """
    radius_signed = v / omega
    rho_a = abs(radius_signed)
    rel = points - np.array([0.0, radius_signed])
    dist = np.hypot(rel[:, 0], rel[:, 1])
    with np.errstate(divide='ignore', invalid='ignore'):
        cos_star = (rho_a * rho_a + dist * dist - reach * reach) / (2.0 * rho_a * dist)
    met = np.abs(cos_star) <= 1.0
    if not met.any():
        return math.inf
    turn = 1.0 if omega > 0.0 else -1.0                    # the centre turns with ω
    start = math.atan2(-radius_signed, 0.0)                  # angle of the origin about C
    angle_p = np.arctan2(rel[met, 1], rel[met, 0])
    # angular travel (in the direction of motion) from the start to p's angle, in [0, 2π)
    ahead = np.mod(turn * (angle_p - start), 2.0 * math.pi)
    entry = ahead - np.arccos(cos_star[met])
    entry = entry[entry >= 0.0]
    if not len(entry):
        return math.inf
    return float(entry.min() * rho_a)


def _inside(vx: float, vy: float, wz: float, near: np.ndarray) -> GateResult:
    """G3: pass a command only if it moves the body away from every nearest return."""
    # d|c − p|²/dt at c = 0 is −2 p·ċ; the initial velocity of either model is (vx, vy).
    closing = near[:, 0] * vx + near[:, 1] * vy
    if (closing < 0.0).all():
        return GateResult(vx, vy, wz, 1.0, 0.0, '')
    return GateResult(0.0, 0.0, wz, 0.0, 0.0,
                      'a return is inside the stop margin: translation stopped')


def returns_in_base(ranges: np.ndarray, angle_min: float, angle_increment: float,
                    range_min: float, range_max: float, mount: LaserMount) -> np.ndarray:
    """The gate's points: every return of a scan that marks an object, in base_link (n, 2).

    REP-117: finite ranges in [range_min, range_max] are returns; −inf means an object closer
    than range_min, placed at range_min on its beam (the nearest it can be and still be
    measured: the conservative choice); NaN, +inf and out-of-range values mark nothing.
    """
    return _returns(ranges, angle_min, angle_increment, range_min, range_max,
                    mount.laser_offset, mount.laser_yaw_rad)


def returns_in_odom(ranges: np.ndarray, angle_min: float, angle_increment: float,
                    range_min: float, range_max: float, mount: LaserMount,
                    pose: tuple[float, float, float]) -> np.ndarray:
    """The returns of :func:`returns_in_base` placed in odom with the robot ``pose``
    (x, y, yaw) in one pass (the pipeline keeps them there between scans)."""
    origin, heading = mount.laser_in_odom(pose)
    return _returns(ranges, angle_min, angle_increment, range_min, range_max, origin, heading)


def _returns(ranges: np.ndarray, angle_min: float, angle_increment: float, range_min: float,
             range_max: float, origin: complex, heading: float) -> np.ndarray:
    """Valid returns (REP-117, see :func:`returns_in_base`) of a laser at ``origin`` whose
    x axis points at ``heading``, in the frame of both (n, 2)."""
    r = np.asarray(ranges, dtype=float).ravel()
    r = np.where(r == -math.inf, range_min, r)
    index = ((r >= range_min) & (r <= range_max)).nonzero()[0]
    angles = (angle_min + heading) + angle_increment * index
    rr = r[index]
    return np.column_stack((origin.real + rr * np.cos(angles),
                            origin.imag + rr * np.sin(angles)))
