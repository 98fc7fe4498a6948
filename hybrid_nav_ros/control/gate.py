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

* **Moving returns (G4, relative motion).** A return on a moving track (the tracker's
  velocity w, handed in per return) is predicted along w over the moving horizon T_m
  (``moving_horizon_s`` ≥ T): the gate adds ``p + w·t_k``, t_k = k·T_m/K (k = 1..K,
  K = ⌈|w|·T_m/sweep_step⌉ ≤ MAX_SWEEP_SAMPLES), and treats the swept set as static. The
  body then keeps ``stop_margin − sweep_step/2`` from where the return really is at every
  t ≤ T of the scaled command (p + w·t lies within half a step of a sample; the property
  test checks it). This is the choice of R5's "inflate or shorten": the moving return is
  *stretched* along its velocity and the horizon is lengthened, not shortened. T_m is the
  time the body needs to leave a person's path (≈ (r_person + reach)/v_max = 1.7 s at
  TurtleBot scale); at 1 s the gate noticed a person walking in from the side too late.
* **Yield (G5).** Inside the reach with a moving return in the nearest band, stopping may
  not help (the person walks into a stopped robot). Where G3 would stop, the gate compares
  standing still with moving at ``yield_speed`` (the pipeline passes the robot's v_max) in
  each direction the model can take — a unicycle forward or backward (``can_reverse``)
  along its heading with ω = 0, a holonomic robot in eight directions — by the least
  centre-to-return distance over T_m under relative motion (every return, static ones at
  w = 0, so backing into a wall counts), and yields along the best one if it beats standing
  still by YIELD_GAIN_M. Static scans keep G3 unchanged.

The gate never makes a command non-finite: s is clipped to [0, 1] and a non-finite input
command is stopped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..compiled import kernel
from .params import check_fields, param_field

#: |ω|·(horizon path) below which an arc is treated as a line [rad] (curvature negligible).
STRAIGHT_TURN_RAD = 1e-6
#: Most predicted points per moving return (G4): bounds the gate's work per tick to
#: (1 + MAX_SWEEP_SAMPLES) times the returns of the scan.
MAX_SWEEP_SAMPLES = 64
#: A yield (G5) must keep this much more least clearance than standing still [m] (so sensor
#: noise does not make the robot shuffle back and forth when both are equal).
YIELD_GAIN_M = 0.01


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
    moving_horizon_s: float = param_field(
        2.0, 's', 'a return of a moving track is predicted this far ahead along its tracked '
        'velocity (G4): about the time the body needs to leave a person\'s path',
        low=0.05, high=10.0)
    sweep_step_m: float = param_field(
        0.02, 'm', 'a return of a moving track is predicted along its tracked velocity over '
        'the horizon, one point every this far (the body keeps stop_margin minus half of '
        'it from the moving return); 0 = moving returns are treated as static',
        low=0.0, high=0.5)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class GateResult:
    """The gated command and what the gate did."""

    vx: float
    vy: float
    wz: float
    scale: float              # applied scale s ∈ [0, 1] of the translation (0 after a yield)
    contact_distance: float   # σ_c [m] along the predicted path (inf: free over the horizon)
    reason: str               # '' when the command passed unchanged

    @property
    def intervened(self) -> bool:
        """True when the gate changed the command."""
        return bool(self.reason)


def gate_command(vx: float, vy: float, wz: float, points: np.ndarray, body_radius: float,
                 params: GateParams, unicycle: bool, velocities: np.ndarray | None = None,
                 can_reverse: bool = True, yield_speed: float | None = None) -> GateResult:
    """Scale the body-frame command so the body keeps ``stop_margin`` from every return.

    ``points`` are the valid returns in base_link, shape (n, 2). Holonomic: ``(vx, vy)`` is
    the translation and ``wz`` is passed through. Unicycle: ``vx = v``, ``vy`` must be 0, and
    the path is the arc of (v, ω). ``velocities`` (n, 2), row for row with ``points``, are
    the tracked velocities of moving returns in base_link axes (zero rows: static; None: all
    static); ``can_reverse`` allows the yield of G5 to drive a unicycle backward, at
    ``yield_speed`` (None: the command's speed; keep it within the model's limits).
    """
    if not all(math.isfinite(c) for c in (vx, vy, wz)):
        return GateResult(0.0, 0.0, 0.0, 0.0, 0.0, 'non-finite command')
    if not params.enabled:
        return GateResult(vx, vy, wz, 1.0, math.inf, '')
    speed = math.hypot(vx, vy)
    if speed == 0.0 or len(points) == 0:
        return GateResult(vx, vy, wz, 1.0, math.inf, '')
    reach = body_radius + params.stop_margin_m
    pts, moving = swept_returns(np.ascontiguousarray(points, dtype=float).reshape(-1, 2),
                                velocities, params.moving_horizon_s, params.sweep_step_m, reach)
    nearest = least_distance(pts, 0.0, 0.0)
    if nearest < reach:
        band = nearest + params.inside_tolerance_m
        result = _inside(vx, vy, wz, recedes(pts, vx, vy, band * band))
        if result.scale == 0.0 and moving.any() and _moving_within(pts, moving, band):
            return _yield(pts[:len(points)], velocities, params.moving_horizon_s, unicycle,
                          can_reverse, speed if yield_speed is None else yield_speed,
                          wz) or result
        return result
    travel = speed * params.horizon_s
    # The body centre stays within ``travel`` of the origin over the horizon, so a return
    # beyond reach + travel cannot be met before the horizon: exact to leave it out.
    if nearest >= reach + travel:
        return GateResult(vx, vy, wz, 1.0, math.inf, '')
    if unicycle and abs(wz) * params.horizon_s > STRAIGHT_TURN_RAD:
        sigma = arc_contact_distance(vx, wz, pts, reach, reach + travel)
    else:
        sigma = line_contact_distance(vx / speed, vy / speed, pts, reach, reach + travel)
    if sigma >= travel:
        return GateResult(vx, vy, wz, 1.0, sigma, '')
    scale = max(0.0, min(1.0, sigma / travel))
    # Unicycle: scale v and ω together (same arc); holonomic: ω is not part of the path.
    w_out = wz * scale if unicycle else wz
    return GateResult(vx * scale, vy * scale, w_out, scale, sigma,
                      f'return within {sigma:.2f} m of the predicted path: scaled to {scale:.2f}')


def _moving_within(points: np.ndarray, moving: np.ndarray, band: float) -> bool:
    """True when a point of a moving return lies within ``band`` of the origin."""
    near = points[moving]
    return bool((np.einsum('ij,ij->i', near, near) <= band * band).any())


def clear_pass(vx: float, vy: float, wz: float, least_distance: float, body_radius: float,
               params: GateParams) -> GateResult | None:
    """What :func:`gate_command` returns when every return (all static) is known to lie at
    least ``least_distance`` from base_link and that is beyond reach + travel: the command
    unchanged (its exact "cannot be met before the horizon" exit, no per-return work).
    None when the bound does not decide it (the caller then runs :func:`gate_command`)."""
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)):
        return None
    travel = math.hypot(vx, vy) * params.horizon_s
    if least_distance < body_radius + params.stop_margin_m + travel:
        return None
    return GateResult(vx, vy, wz, 1.0, math.inf, '')


@kernel
def line_contact_distance(ux: float, uy: float, points: np.ndarray, reach: float,
                          within: float) -> float:
    """First σ ≥ 0 with |σ·û − p| = reach for some p (G1, straight path); inf if none.

    Every p lies outside the reach at σ = 0 (checked by the caller), so a root exists only
    ahead or behind; the smaller root ``σ = û·p − √((û·p)² − |p|² + reach²)`` is the entry.
    Points at ``within`` or more from the origin are left out (the caller's bound on what
    the horizon can meet; inf: none). One compiled pass over the points.
    """
    best = math.inf
    reach2, within2 = reach * reach, within * within
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        squared = px * px + py * py
        along = px * ux + py * uy
        if squared >= within2 or along <= 0.0:
            continue
        disc = along * along - squared + reach2
        if disc >= 0.0:
            best = min(best, along - math.sqrt(disc))
    return best


@kernel
def arc_contact_distance(v: float, omega: float, points: np.ndarray, reach: float,
                         within: float) -> float:
    """First arc length σ ≥ 0 at which the body centre on the arc of (v, ω) meets a reach
    circle about some p (G1, unicycle); inf if none within one full turn.

    The centre moves on the circle of radius ρ_a = |v/ω| about C = (0, v/ω) in base_link,
    starting at the origin and turning about C in the sense of ω. A point at distance D from
    C is met when the angle between (c − C) and (p − C) reaches Δ* with
    ``cos Δ* = (ρ_a² + D² − reach²) / (2·ρ_a·D)`` (law of cosines). Points at ``within`` or
    more from the origin are left out (inf: none). One compiled pass over the points.
    """
    radius_signed = v / omega
    rho_a = abs(radius_signed)
    turn = 1.0 if omega > 0.0 else -1.0                    # the centre turns with ω
    start = math.atan2(-radius_signed, 0.0)                  # angle of the origin about C
    best, within2, full = math.inf, within * within, 2.0 * math.pi
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        if px * px + py * py >= within2:
            continue
        rx, ry = px, py - radius_signed
        dist = math.sqrt(rx * rx + ry * ry)
        if dist == 0.0:
            continue
        cos_star = (rho_a * rho_a + dist * dist - reach * reach) / (2.0 * rho_a * dist)
        if not abs(cos_star) <= 1.0:
            continue
        # angular travel (in the direction of motion) from the start to p's angle, [0, 2π)
        turned = turn * (math.atan2(ry, rx) - start)
        entry = turned - full * math.floor(turned / full) - math.acos(cos_star)
        if entry >= 0.0:
            best = min(best, entry)
    return best * rho_a


@kernel
def least_distance(points: np.ndarray, x: float, y: float) -> float:
    """min |p − (x, y)| over the points (inf: none)."""
    best = math.inf
    for i in range(points.shape[0]):
        dx, dy = points[i, 0] - x, points[i, 1] - y
        best = min(best, dx * dx + dy * dy)
    return math.sqrt(best)


@kernel
def recedes(points: np.ndarray, vx: float, vy: float, band2: float) -> bool:
    """True when the velocity (vx, vy) moves away from every point with |p|² ≤ band2
    (d|c − p|²/dt at c = 0 is −2 p·ċ < 0 for each)."""
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        if px * px + py * py <= band2 and px * vx + py * vy >= 0.0:
            return False
    return True


def swept_returns(points: np.ndarray, velocities: np.ndarray | None, horizon: float,
                  step: float, reach: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """G4: the returns plus each moving return predicted along its velocity over the horizon,
    ``p + w·k·T/K`` (k = 1..K, K = min(⌈|w|·T/step⌉, MAX_SWEEP_SAMPLES)), and the mask of
    the points that belong to a moving return (the originals included).

    Consecutive samples are at most ``step`` apart below the cap, so p + w·t (t ∈ [0, T]) is
    always within step/2 of one of them. A return's prediction ends at its first sample
    within ``reach`` of the origin (the body now): what it does after reaching the body does
    not matter, and a person walking straight through the body's place would otherwise put
    predicted points on both sides of it (no way to recede from both). ``step`` 0 or no
    velocities: the returns as given.
    """
    static = np.zeros(len(points), dtype=bool)
    if velocities is None or step <= 0.0 or not len(points):
        return points, static
    w = np.ascontiguousarray(velocities, dtype=float).reshape(-1, 2)
    moving_rows, swept, moving = _sweep(points, w, horizon, step, reach, MAX_SWEEP_SAMPLES)
    if not moving_rows:
        return points, static
    return swept, moving


@kernel
def _sweep(points: np.ndarray, w: np.ndarray, horizon: float, step: float, reach: float,
           cap: int) -> tuple[int, np.ndarray, np.ndarray]:
    """:func:`swept_returns` in one compiled pass: (the number of moving returns, the points
    followed by every moving return's samples in order, the moving mask)."""
    count = points.shape[0]
    samples = np.empty((count * (cap + 1), 2))
    moving = np.zeros(count * (cap + 1), dtype=np.bool_)
    samples[:count] = points
    rows, total, reach2 = 0, count, reach * reach
    for i in range(count):
        travel = math.sqrt(w[i, 0] * w[i, 0] + w[i, 1] * w[i, 1]) * horizon
        if not (math.isfinite(travel) and travel > 0.0):
            continue
        rows += 1
        moving[i] = True
        steps = min(math.ceil(travel / step), cap)
        for k in range(1, steps + 1):
            t = horizon * k / steps
            x, y = points[i, 0] + w[i, 0] * t, points[i, 1] + w[i, 1] * t
            samples[total, 0], samples[total, 1] = x, y
            moving[total] = True
            total += 1
            if x * x + y * y < reach2:          # the first sample within reach ends it
                break
    return rows, samples[:total], moving[:total]


def _yield(points: np.ndarray, velocities: np.ndarray, horizon: float, unicycle: bool,
           can_reverse: bool, speed: float, wz: float) -> GateResult | None:
    """G5: the translation at ``speed`` with the largest least clearance over the moving
    horizon (:func:`least_clearance`, relative motion against every return), if it beats
    standing still by more than YIELD_GAIN_M; None otherwise (G3's stop stands).

    Unicycle: forward or (``can_reverse``) backward along the heading with ω = 0, the
    straightest way off a person's path (turning would rotate the only axis it can move
    along). Holonomic: the eight directions 45° apart, ω kept.
    """
    if speed <= 0.0:
        return None
    if unicycle:
        options = [(1.0, 0.0), (-1.0, 0.0)] if can_reverse else [(1.0, 0.0)]
    else:
        options = [(math.cos(a), math.sin(a)) for a in np.arange(8) * (math.pi / 4.0)]
    w = np.asarray(velocities, dtype=float).reshape(-1, 2)
    still = least_clearance(points, w, 0.0, 0.0, horizon)
    gains = [least_clearance(points, w, ux * speed, uy * speed, horizon) for ux, uy in options]
    best = int(np.argmax(gains))
    if gains[best] <= still + YIELD_GAIN_M:
        return None
    ux, uy = options[best]
    return GateResult(ux * speed, uy * speed, 0.0 if unicycle else wz, 0.0, 0.0,
                      f'a moving return is about to reach the body: yielding at {speed:.2f} '
                      f'm/s (least clearance {gains[best]:.2f} m instead of {still:.2f} m)')


def least_clearance(points: np.ndarray, velocities: np.ndarray, vx: float, vy: float,
                    horizon: float) -> float:
    """min over returns and t ∈ [0, T] of |p + (w − u)·t|: the least centre-to-return
    distance when the body moves at u = (vx, vy) and each return at its velocity w (relative
    motion; the closest time t* = clip(−p·q/|q|², 0, T) with q = w − u, in closed form)."""
    q = velocities - np.array([vx, vy])
    qq = np.einsum('ij,ij->i', q, q)
    with np.errstate(divide='ignore', invalid='ignore'):
        t = np.where(qq > 0.0, -np.einsum('ij,ij->i', points, q) / qq, 0.0)
    rel = points + q * np.clip(t, 0.0, horizon)[:, None]
    return float(np.sqrt(np.einsum('ij,ij->i', rel, rel).min()))


def _inside(vx: float, vy: float, wz: float, away: bool) -> GateResult:
    """G3: pass a command only if it moves the body away from every nearest return
    (``away``: :func:`recedes` of the nearest band)."""
    if away:
        return GateResult(vx, vy, wz, 1.0, 0.0, '')
    return GateResult(0.0, 0.0, wz, 0.0, 0.0,
                      'a return is inside the stop margin: translation stopped')
