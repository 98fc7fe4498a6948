"""Point-mass runs of the hybrid controller past one wall (a capsule), with ground-truth
obstacles: the scenes of REAL_WORLD R2 at TurtleBot scale (ρ = 0.23, δ = 0.05, c0 = 0.45,
μ = 1.2, λ = 0.1, Δt = 0.05 s).

The wall is the segment of length ``length`` centred at the origin, perpendicular to the
start–target line when ``angle_deg`` = 0 and rotated by ``angle_deg`` otherwise, shifted by
``offset`` across the line. The robot starts 3 m in front of it; the target lies ``behind``
metres behind it. Collision is exact: the distance between each step's segment and the wall
segment, minus ρ. Shared by the tests and by the figures of docs/design.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hybrid_nav_ros.control.automaton import HybridController, Mode
from hybrid_nav_ros.control.geometry import Obstacles, cone_side
from hybrid_nav_ros.control.params import profile

RHO = 0.23
PARAMS = profile('turtlebot', obstacle_radius=RHO, delta=0.05, c0=0.45, mu=1.2, lam=0.1,
                 control_rate_hz=20.0)
START_DISTANCE = 3.0
STOP_MODES = (Mode.REACHED, Mode.BLOCKED, Mode.JUMP_LIMIT)


@dataclass
class WallRun:
    """What one run did."""

    reached: bool
    infeasible_ticks: int
    collided: bool
    min_clearance: float
    q_switches: int
    escape_ticks: int
    jumps: int
    passed_side_ok: bool | None      # passed on the side q selected (None: never passed)
    time_s: float
    final_mode: Mode
    path_length: float
    final_speed: float
    final_spread: float              # largest distance from the mean over the last 10 s [m]


def wall(length: float, angle_deg: float = 0.0, offset: float = 0.0) -> Obstacles:
    """The wall as one capsule of radius ρ: S along e2 rotated by ``angle_deg``."""
    a = math.radians(angle_deg)
    h = 0.5 * length * np.array([-math.sin(a), math.cos(a)])
    c = np.array([0.0, offset])
    return Obstacles.from_segments([c - h], [c + h], [RHO], [3])


def segment_gap(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance between the segments [p, q] and [a, b] (0 if they cross)."""
    def point_seg(x, s0, s1):
        d = s1 - s0
        n = float(d @ d)
        t = 0.0 if n == 0.0 else min(1.0, max(0.0, float((x - s0) @ d) / n))
        return float(np.hypot(*(x - s0 - t * d)))

    def cross(o, u, v):
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])

    d1, d2 = cross(a, b, p), cross(a, b, q)
    d3, d4 = cross(p, q, a), cross(p, q, b)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0
    return min(point_seg(p, a, b), point_seg(q, a, b), point_seg(a, p, q), point_seg(b, p, q))


def run_wall(obstacles: Obstacles, behind: float, sigma: float = 0.0, seed: int = 0,
             start: tuple[float, float] | None = None, max_time_s: float = 150.0) -> WallRun:
    """Simulate ẋ = u at Δt from ``start`` (3 m in front) to the target ``behind`` the wall."""
    target = (behind, 0.0)
    ctl = HybridController(PARAMS, target)
    rng = np.random.default_rng(seed)
    x = np.array(start if start is not None else (-START_DISTANCE, 0.0), dtype=float)
    a, b = obstacles.segment_starts[0], obstacles.segment_ends[0]
    clearance = float(obstacles.distances(x).min())
    q_last, switches, escapes, infeasible, jumps, path = None, 0, 0, 0, 0, 0.0
    side_ok: bool | None = None
    res = None
    positions = []
    steps = int(max_time_s / PARAMS.dt)
    for k in range(steps):
        measured = x + rng.normal(0.0, sigma, 2) if sigma > 0.0 else x
        res = ctl.tick(tuple(measured), obstacles, k * PARAMS.dt)
        seq = ([] if q_last is None else [q_last]) + [e.after.q for e in res.events] \
            + [res.state.q]
        switches += sum(u != v for u, v in zip(seq, seq[1:]))
        q_last = res.state.q
        jumps += len(res.events)
        escapes += res.mode == Mode.ESCAPE
        infeasible += res.mode == Mode.INFEASIBLE
        if res.mode in STOP_MODES:
            break
        x_next = x + PARAMS.dt * np.asarray(res.u)
        side_ok = _passed_side(ctl, x, x_next, side_ok)
        clearance = min(clearance, segment_gap(x, x_next, a, b) - RHO)
        path += float(np.hypot(*(x_next - x)))
        x = x_next
        positions.append(x)
    tail = np.array(positions[-200:])
    return WallRun(reached=res.mode == Mode.REACHED, infeasible_ticks=infeasible,
                   collided=clearance < 0.0, min_clearance=clearance, q_switches=switches,
                   escape_ticks=escapes, jumps=jumps, passed_side_ok=side_ok,
                   time_s=k * PARAMS.dt, final_mode=res.mode, path_length=path,
                   final_speed=math.hypot(*res.u),
                   final_spread=float(np.hypot(*(tail - tail.mean(axis=0)).T).max()))


def _passed_side(ctl: HybridController, x: np.ndarray, x_next: np.ndarray,
                 side_ok: bool | None) -> bool | None:
    """When the robot crosses y1 = 0 of the stored wall's frame: on the −s(q)·e2 side?"""
    stored = ctl._stored
    if stored is None or ctl.state.p == 0 or side_ok is False:
        return side_ok
    frame = stored.wedge.frame
    y0, y1 = frame.to_local(x), frame.to_local(x_next)
    if y0[0] < 0.0 <= y1[0]:
        return bool(-cone_side(ctl.state.q) * y1[1] > 0.0)
    return side_ok


#: (length, angle, behind) of the feasible and infeasible cases (R2 scenes).
LENGTHS = (1.0, 2.0, 4.0)
ANGLES = (0.0, 30.0, 60.0)
BEHIND = (2.5, 1.0)


def cases() -> list[tuple[float, float, float]]:
    """Every (length, angle, behind) combination of the scenes."""
    return [(n, a, d) for n in LENGTHS for a in ANGLES for d in BEHIND]


def feasible(length: float, angle_deg: float, behind: float) -> bool:
    """The target lies outside both H_q of the wall (its angular width < 90°)."""
    from hybrid_nav_ros.control.geometry import CapsuleWedge
    obs = wall(length, angle_deg)
    wedge = CapsuleWedge.build(tuple(obs.centres[0]), tuple(obs.half_axes[0]),
                               PARAMS.safety_radius(RHO), (behind, 0.0))
    return wedge.feasible
