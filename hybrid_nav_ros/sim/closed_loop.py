"""Offline hybrid-time simulation of the point mass ẋ = u (eq. 1) under a controller.

Fixed step Δt with the command held over the step (zero-order hold, as a real control loop
does), so x_{k+1} = x_k + Δt·u_k is exact for the point mass. Each step records the hybrid
time (t, j), the true x, q, p, c, V_q, the mode and the jumps. Contact is the point against the
world's physical shapes inflated by ρ = robot_radius + safety_margin (REAL_WORLD R1), checked
exactly along every straight step (moving shapes over the step's time interval), so no
contact between samples is missed. The controller sees ``World.obstacles_at(t)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np

from ..control.automaton import HybridController, JUMP_KINDS, JumpEvent, Mode, TickResult
from ..control.geometry import Obstacles, segment_segment_distances
from .worlds import World


class Controller(Protocol):
    """What the simulator drives: the hybrid controller or a baseline."""

    def tick(self, x: Sequence[float], obstacles: Obstacles, t: float = 0.0) -> TickResult:
        ...


@dataclass
class Trajectory:
    """Samples of one run, one row per control tick (hybrid time (t, j))."""

    t: list[float] = field(default_factory=list)
    j: list[int] = field(default_factory=list)
    x: list[tuple[float, float]] = field(default_factory=list)
    q: list[int] = field(default_factory=list)
    p: list[int] = field(default_factory=list)
    c: list[float] = field(default_factory=list)
    potential: list[float] = field(default_factory=list)
    potential_next: list[float] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    u: list[tuple[float, float]] = field(default_factory=list)
    events: list[tuple[JumpEvent, tuple[float, float]]] = field(default_factory=list)

    def positions(self) -> np.ndarray:
        return np.asarray(self.x, dtype=float).reshape(-1, 2)


@dataclass
class RunResult:
    """Outcome and metrics of one simulated run."""

    world: str
    controller: str
    reached: bool
    collided: bool
    blocked: bool
    time_s: float
    path_length_m: float
    min_clearance_m: float
    jumps: dict[str, int]
    escapes: int
    q_switches: int
    noise_sigma: float
    seed: int | None
    trajectory: Trajectory

    def summary(self) -> dict:
        """The JSON object of ``hybrid-nav run --json``."""
        return {
            'world': self.world, 'controller': self.controller, 'reached': self.reached,
            'collided': self.collided, 'blocked': self.blocked,
            'time_s': round(self.time_s, 6), 'path_length_m': round(self.path_length_m, 6),
            'min_clearance_m': round(self.min_clearance_m, 6), 'jumps': dict(self.jumps),
            'escapes': self.escapes, 'q_switches': self.q_switches,
            'noise_sigma': self.noise_sigma, 'seed': self.seed,
        }


def segment_clearance(a: Sequence[float], b: Sequence[float], obstacles: Obstacles) -> float:
    """Least distance from the segment [a, b] to any obstacle boundary (negative if it enters).

    Disks: distance of each centre to the segment minus ρ_i; capsules: segment–segment
    distance to S_i minus ρ_i (exact for both).
    """
    if not len(obstacles):
        return math.inf
    a_ = np.asarray(a, dtype=float)
    ab = np.asarray(b, dtype=float) - a_
    rel = obstacles.centres - a_
    denom = float(ab @ ab)
    s = np.clip(rel @ ab / denom, 0.0, 1.0) if denom > 0.0 else np.zeros(len(rel))
    closest = a_ + s[:, None] * ab
    out = np.hypot(*(obstacles.centres - closest).T) - obstacles.radii
    if obstacles.has_segments():
        caps = np.any(obstacles.half_axes, axis=1)
        out[caps] = segment_segment_distances(
            a_, a_ + ab, obstacles.segment_starts[caps],
            obstacles.segment_ends[caps]) - obstacles.radii[caps]
    return float(out.min())


def simulate(world: World, controller: Controller | None = None, *, noise_sigma: float = 0.0,
             seed: int | None = None, max_time_s: float | None = None,
             name: str = 'hybrid', perceive: Callable[[np.ndarray], Obstacles] | None = None
             ) -> RunResult:
    """Run ``controller`` (default: the hybrid one) on ``world`` until an outcome.

    ``noise_sigma`` [m] adds Gaussian noise to the measured position each tick. ``perceive``
    maps the true position to the obstacles the controller sees (default: all true inflated
    obstacles at the tick's time, ``world.obstacles_at(t)``, i.e. ideal perception; the
    controller's detection radius decides what it reacts to). ``min_clearance_m`` is the
    point's clearance from the inflated shapes (point vs O ⊕ ρ·B̄); negative is contact.
    """
    prm = world.params
    ctl = controller if controller is not None else HybridController(prm, world.target)
    rng = np.random.default_rng(seed)
    dt = prm.dt
    horizon = world.max_time_s if max_time_s is None else max_time_s
    x = np.array(world.start, dtype=float)
    traj = Trajectory()
    jumps = {k: 0 for k in JUMP_KINDS}
    escapes = q_switches = n_jumps = 0
    path = 0.0
    scene, rho = world.scene, world.inflation
    clearance = scene.sweep_clearance(x, x, 0.0, 0.0, rho)
    last_mode, last_q = None, None
    outcome = None
    steps = int(math.ceil(horizon / dt))
    for k in range(steps + 1):
        t = k * dt
        measured = x + rng.normal(0.0, noise_sigma, 2) if noise_sigma > 0.0 else x
        seen = perceive(x) if perceive is not None else world.obstacles_at(t)
        res = ctl.tick(measured, seen, t)
        for ev in res.events:
            jumps[ev.kind] = jumps.get(ev.kind, 0) + 1
            traj.events.append((ev, (float(x[0]), float(x[1]))))
        n_jumps += len(res.events)
        q = res.state.q
        q_switches += count_q_changes(last_q, res)
        escapes += int(res.mode == Mode.ESCAPE and last_mode != Mode.ESCAPE)
        last_q, last_mode = q, res.mode
        u = np.asarray(res.u, dtype=float)
        x_next = x + dt * u
        flow_v = getattr(ctl, 'flow_potential', None)
        traj.t.append(t)
        traj.j.append(n_jumps)
        traj.x.append((float(x[0]), float(x[1])))
        traj.q.append(q)
        traj.p.append(res.state.p)
        traj.c.append(res.state.c)
        traj.potential.append(res.potential)
        traj.potential_next.append(flow_v(x_next) if flow_v is not None else math.nan)
        traj.mode.append(res.mode.value)
        traj.u.append((float(u[0]), float(u[1])))
        if res.mode in (Mode.REACHED, Mode.BLOCKED, Mode.JUMP_LIMIT):
            outcome = res.mode
            break
        clearance = min(clearance, scene.sweep_clearance(x, x_next, t, t + dt, rho))
        path += float(np.hypot(*(x_next - x)))
        x = x_next
        if clearance < 0.0:
            break
    return RunResult(
        world=world.name, controller=name, reached=outcome == Mode.REACHED,
        collided=clearance < 0.0, blocked=outcome == Mode.BLOCKED, time_s=traj.t[-1],
        path_length_m=path, min_clearance_m=clearance, jumps=jumps, escapes=escapes,
        q_switches=q_switches, noise_sigma=noise_sigma, seed=seed, trajectory=traj)


def count_q_changes(q_before: int | None, res: TickResult) -> int:
    """Changes of q within one tick: along its jumps (G2) and an ESCAPE flip after them."""
    sequence = ([] if q_before is None else [q_before]) + \
        [ev.after.q for ev in res.events] + [res.state.q]
    return sum(a != b for a, b in zip(sequence, sequence[1:]))
