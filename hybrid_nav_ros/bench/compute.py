"""Suite 4: per-tick compute cost of every controller, and the hybrid's overhead ratio.

Inputs are the poses of the hybrid's own run through ``COMPUTE_WORLD`` (robot profile, four
obstacles), heading along the motion. Each controller ticks along that pose sequence with
  * ``truth``: the true disks (what the offline simulator passes);
  * ``scan360`` / ``scan1440``: a simulated full-circle scan (cast beforehand, not timed)
    through :func:`~..core.scan.extract_obstacles` and the :class:`~..core.scan.ObstacleTracker`,
    then the tick, i.e. the whole scan→command step of the controller node minus messages.
For the hybrid, ``pipeline360`` also times :class:`~..core.pipeline.ControlPipeline`
(on_odom + on_scan + step, the node's exact call sequence), the figure behind the goal
"median < 0.1 ms for the full scan→command step at 360 beams".

:func:`bare_hybrid_flow` is a deliberately bare numpy re-implementation of the arithmetic of
one hybrid tick (detection, both wedge potentials for the D2 test, the flow map, the step
guard, saturation) without the automaton's bookkeeping. It exists only as the yardstick of
the overhead ratio ``hybrid tick / bare arithmetic``; a test checks it computes the same u.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..core.baselines import CONTROLLERS, make_controller
from ..core.geometry import Obstacles
from ..core.params import ControllerParams
from ..core.pipeline import ControlPipeline
from ..core.raycast import RangeSensorParams, cast_scan
from ..core.scan import ObstacleTracker, ScanParams, extract_obstacles
from ..core.simulation import simulate
from ..core.worlds import load_world

COMPUTE_WORLD = 'robot_code_5_four_obstacles'
BEAM_COUNTS = (360, 1440)
INV_SQRT2 = 1.0 / math.sqrt(2.0)


@dataclass
class Timing:
    """Per-call wall time of one (controller, input) pair [µs]."""

    controller: str
    source: str
    calls: int
    median_us: float
    p99_us: float


def bare_hybrid_flow(x: np.ndarray, target: np.ndarray, centres: np.ndarray,
                     radii: np.ndarray, ell: np.ndarray | None, ell_radius: float, q: int,
                     c: float, params: ControllerParams) -> np.ndarray:
    """u of one hybrid tick in numpy, given the discrete state (ℓ, q, c) (SPEC §4.3, §5.2)."""
    dist = np.hypot(centres[:, 0] - x[0], centres[:, 1] - x[1])
    detected = dist <= radii + c
    grad_att = x - target
    if not detected.any() or ell is None:
        return _bare_saturate(-params.k * grad_att, params.v_max)
    axis = target - ell
    e1 = axis / np.hypot(*axis)
    rot = np.array([[e1[0], e1[1]], [-e1[1], e1[0]]])
    y = rot @ (x - ell)
    r_s = ell_radius + params.delta
    length = params.barrier_scale(ell_radius)
    potentials = []
    for mode in (q, 3 - q):                                    # V_q, V_(3-q) for D2
        d, _ = _bare_wedge(y, mode, r_s)
        potentials.append(0.5 * float(grad_att @ grad_att)
                          + params.kappa_b * length * _bare_barrier(d / length))
    d, g_local = _bare_wedge(y, q, r_s)
    g = rot.T @ g_local
    if d <= 0.0:                                               # ESCAPE along the normal
        return params.v_max * g
    u = -params.k * (grad_att + params.kappa_b * _bare_barrier_slope(d / length) * g)
    speed = float(np.hypot(*u))
    if speed * params.dt > params.beta * d:
        u = u * (params.beta * d / (speed * params.dt))
    return _bare_saturate(u, params.v_max)


def _bare_wedge(y: np.ndarray, q: int, r_s: float) -> tuple[float, np.ndarray]:
    s = 1.0 if q == 1 else -1.0
    z = np.array([y[0], s * y[1]])
    a1 = abs(z[0])
    if z[1] >= a1:
        sd, gz = -(z[1] - a1) * INV_SQRT2, np.array([1.0 if z[0] >= 0 else -1.0, -1.0])
        gz = gz * INV_SQRT2
    elif z[1] <= -a1:
        sd = float(np.hypot(*z))
        gz = z / sd
    else:
        sd = (a1 - z[1]) * INV_SQRT2
        gz = np.array([1.0 if z[0] > 0 else -1.0, -1.0]) * INV_SQRT2
    return sd - r_s, np.array([gz[0], s * gz[1]])


def _bare_barrier(y: float) -> float:
    if y >= 1.0:
        return 0.0
    return math.inf if y <= 0.0 else (1.0 - y) ** 2 * -np.log(y)


def _bare_barrier_slope(y: float) -> float:
    if y >= 1.0:
        return 0.0
    if y <= 0.0:
        return -math.inf
    w = 1.0 - y
    return -w * (2.0 * -np.log(y) + w / y)


def _bare_saturate(u: np.ndarray, v_max: float) -> np.ndarray:
    n = float(np.hypot(*u))
    return u * (v_max / n) if n > v_max else u


def reference_poses(count: int) -> tuple[object, np.ndarray]:
    """World and (count, 3) poses (x, y, yaw) along the hybrid's run through COMPUTE_WORLD."""
    world = load_world(COMPUTE_WORLD)
    traj = simulate(world).trajectory
    xs = traj.positions()
    us = np.asarray(traj.u)
    yaw = np.arctan2(us[:, 1], us[:, 0])
    idx = np.linspace(0, len(xs) - 1, count).astype(int)
    return world, np.column_stack((xs[idx], yaw[idx]))


def time_calls(call: Callable[[int], object], count: int, repeats: int) -> np.ndarray:
    """Per-call times [µs] of call(k) for k in range(count), ``repeats`` passes, GC off."""
    out = []
    clock = time.perf_counter_ns
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            for k in range(count):
                t0 = clock()
                call(k)
                out.append(clock() - t0)
    finally:
        if gc_was:
            gc.enable()
    return np.asarray(out, dtype=float) / 1000.0


def run_compute(quick: bool) -> tuple[list[Timing], dict[str, float]]:
    """Timings of every controller × input, and the figures the report quotes."""
    count, repeats = (150, 2) if quick else (600, 5)
    world, poses = reference_poses(count)
    params, target = world.params, world.target
    scans = {n: [cast_scan(p, world.obstacles, RangeSensorParams(beams=n),
                           np.random.default_rng(k)) for k, p in enumerate(poses)]
             for n in BEAM_COUNTS}
    timings = []
    for name in CONTROLLERS:
        timings.append(_time_truth(name, params, target, poses, world.obstacles, repeats))
        for beams in BEAM_COUNTS:
            timings.append(_time_scan(name, params, target, poses, scans[beams], beams,
                                      repeats))
    timings.append(_time_pipeline(params, target, poses, scans[360], repeats))
    bare = _time_bare(params, target, poses, world.obstacles, repeats)
    timings.append(bare)
    hybrid = next(t for t in timings if t.controller == 'hybrid' and t.source == 'truth')
    pipeline = timings[-2]
    figures = {'hybrid_over_bare': hybrid.median_us / bare.median_us,
               'pipeline360_median_us': pipeline.median_us,
               'pipeline360_p99_us': pipeline.p99_us}
    return timings, figures


def _timing(name: str, source: str, us: np.ndarray) -> Timing:
    return Timing(name, source, len(us), float(np.median(us)), float(np.percentile(us, 99)))


def _time_truth(name: str, params: ControllerParams, target: Sequence[float],
                poses: np.ndarray, obstacles: Obstacles, repeats: int) -> Timing:
    ctl = make_controller(name, params, target)
    points = [(float(p[0]), float(p[1])) for p in poses]
    us = time_calls(lambda k: ctl.tick(points[k], obstacles, 0.0), len(points), repeats)
    return _timing(name, 'truth', us)


def _time_scan(name: str, params: ControllerParams, target: Sequence[float],
               poses: np.ndarray, scans: list, beams: int, repeats: int) -> Timing:
    ctl = make_controller(name, params, target)
    tracker = ObstacleTracker(ScanParams())
    scan_params = ScanParams()
    sensor = RangeSensorParams(beams=beams)

    def step(k: int) -> None:
        pose, scan = poses[k], scans[k]
        found = extract_obstacles(scan.ranges, scan.angle_min, scan.angle_increment,
                                  sensor.range_min_m, sensor.range_max_m, pose,
                                  params.obstacle_radius, scan_params)
        seen = tracker.update(found.centres, params.obstacle_radius)
        ctl.tick((float(pose[0]), float(pose[1])), seen, 0.0)

    return _timing(name, f'scan{beams}', time_calls(step, len(poses), repeats))


def _time_pipeline(params: ControllerParams, target: Sequence[float], poses: np.ndarray,
                   scans: list, repeats: int) -> Timing:
    pipe = ControlPipeline(params)
    pipe.set_goal(*target)
    sensor = RangeSensorParams(beams=360)

    def step(k: int) -> None:
        pose, scan = poses[k], scans[k]
        t = 0.05 * k
        pipe.on_odom(t, float(pose[0]), float(pose[1]), float(pose[2]))
        pipe.on_scan(t, scan.ranges, scan.angle_min, scan.angle_increment,
                     sensor.range_min_m, sensor.range_max_m)
        pipe.step(t)

    return _timing('hybrid', 'pipeline360', time_calls(step, len(poses), repeats))


def _time_bare(params: ControllerParams, target: Sequence[float], poses: np.ndarray,
               obstacles: Obstacles, repeats: int) -> Timing:
    """The bare arithmetic at the hybrid's own discrete state for each pose."""
    ctl = make_controller('hybrid', params, target)
    states = []
    for p in poses:
        ctl.tick((float(p[0]), float(p[1])), obstacles, 0.0)
        s = ctl.state
        states.append((None if s.ell is None else np.asarray(s.ell), s.ell_radius, s.q, s.c))
    xs = [np.asarray(p[:2], dtype=float) for p in poses]
    tgt = np.asarray(target, dtype=float)
    centres, radii = obstacles.centres, obstacles.radii

    def step(k: int) -> None:
        ell, ell_radius, q, c = states[k]
        bare_hybrid_flow(xs[k], tgt, centres, radii, ell, ell_radius, q, c, params)

    return _timing('bare-numpy', 'truth', time_calls(step, len(poses), repeats))
