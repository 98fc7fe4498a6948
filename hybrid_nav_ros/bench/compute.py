"""Suite 4: per-tick compute cost of every controller, and the hybrid's overhead ratio.

Inputs are the poses of the hybrid's own run through ``COMPUTE_WORLD`` (robot profile, four
obstacles), heading along the motion. Each controller ticks along that pose sequence with
  * ``truth``: the true disks (what the offline simulator passes);
  * ``scan360`` / ``scan1440``: a simulated full-circle scan (cast beforehand, not timed)
    through :func:`~..perception.scan.extract_obstacles` and the
    :class:`~..perception.tracker.ObstacleTracker`,
    then the tick, i.e. the whole scan→command step of the controller node minus messages.
For the hybrid, ``pipeline360`` also times :class:`~..control.pipeline.ControlPipeline`
(on_odom + on_scan + step, the node's exact call sequence), the figure behind the goal
"median < 0.1 ms for the full scan→command step at 360 beams"; ``DENSE_PIPELINE`` does the
same along the hybrid's run through ``DENSE_WORLD`` (walls all round: every scan has well over
200 returns), the load of a robot indoors.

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

from ..baselines import CONTROLLERS, make_controller
from ..control.geometry import Obstacles
from ..control.params import ControllerParams
from ..control.pipeline import ControlPipeline
from ..perception.scan import ScanParams, extract_obstacles
from ..perception.tracker import ObstacleTracker
from ..sim.closed_loop import simulate
from ..sim.raycast import RangeSensorParams, cast_scan
from ..sim.worlds import load_world

COMPUTE_WORLD = 'robot_code_5_four_obstacles'
BEAM_COUNTS = (360, 1440)
#: Range noise of the second pipeline case [m]: a typical 2-D lidar's 1 σ. The circle fit then
#: re-evaluates its residuals for more tiles (``perception.scan._gauss_newton``).
NOISY_SIGMA_M = 0.01
#: Source name of the pipeline case on noisy scans.
NOISY_PIPELINE = f'pipeline360 σ={100 * NOISY_SIGMA_M:g}cm'
#: Scene of the dense pipeline case: a corridor with a box (turtlebot profile), 270-320 of the
#: 360 beams return on every scan of the run (the scans come from ``World.shapes_at(t)``).
DENSE_WORLD = 'tb_corridor_box'
#: Source name of the pipeline case on the dense scene's noisy scans.
DENSE_PIPELINE = f'pipeline360 {DENSE_WORLD} σ={100 * NOISY_SIGMA_M:g}cm'
#: The noise-free pipeline360 figures [µs] (median, best pass) published before the perception
#: fitted each object's radius (fixed-radius fit): printed beside the new figures.
PUBLISHED_PIPELINE360_US = (94.0, 87.0)
#: Iterations of the calibration loop (about 5 ms on the development machine).
CALIBRATION_LOOPS = 100_000
#: Goal of the issue: median of the full scan→command step at 360 beams below this [µs].
GOAL_US = 100.0
INV_SQRT2 = 1.0 / math.sqrt(2.0)


@dataclass
class Timing:
    """Per-call wall time of one (controller, input) case [µs].

    ``median_us`` and ``p99_us`` are over every call of every pass; ``best_median_us`` is the
    median of the least-disturbed pass (the lowest pass median), the cost on an otherwise idle
    core (see :func:`run_compute`).
    """

    controller: str
    source: str
    calls: int
    median_us: float
    p99_us: float
    best_median_us: float


def bare_hybrid_flow(x: np.ndarray, target: np.ndarray, centres: np.ndarray,
                     radii: np.ndarray, ell: np.ndarray | None, ell_radius: float, q: int,
                     c: float, params: ControllerParams) -> np.ndarray:
    """u of one hybrid tick in numpy, given the discrete state (ℓ, q, c).

    The law of controller.md §4.3 with the guard and saturation of §5.2.
    """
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


def _run_poses(count: int, world_name: str) -> tuple[object, np.ndarray, np.ndarray]:
    """World, (count, 3) poses and their times [s] along the hybrid's run through it."""
    world = load_world(world_name)
    traj = simulate(world).trajectory
    xs = traj.positions()
    us = np.asarray(traj.u)
    yaw = np.arctan2(us[:, 1], us[:, 0])
    idx = np.linspace(0, len(xs) - 1, count).astype(int)
    return world, np.column_stack((xs[idx], yaw[idx])), idx * world.params.dt


def time_calls(call: Callable[[int], object], count: int) -> np.ndarray:
    """Per-call times [µs] of call(k) for k in range(count), GC off."""
    out = []
    clock = time.perf_counter_ns
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for k in range(count):
            t0 = clock()
            call(k)
            out.append(clock() - t0)
    finally:
        if gc_was:
            gc.enable()
    return np.asarray(out, dtype=float) / 1000.0


def run_compute(quick: bool) -> tuple[list[Timing], dict[str, float]]:
    """Timings of every controller × input, and the figures the report quotes.

    The cases are timed in interleaved passes (each pass runs every case once along the pose
    sequence): the speed of this shared virtual machine drifts by up to 2x over seconds as
    other tenants load the host, and interleaving spreads that drift over all cases alike
    instead of letting it land on whichever case ran during a slow spell. Each case reports
    the median over all calls and the median of its best pass; the goal is judged on both.
    """
    count, passes = (60, 5) if quick else (150, 20)
    world, poses, times = _run_poses(count, COMPUTE_WORLD)
    params, target = world.params, world.target
    scans = {n: [cast_scan(p, world.shapes_at(0.0), RangeSensorParams(beams=n),
                           np.random.default_rng(k)) for k, p in enumerate(poses)]
             for n in BEAM_COUNTS}
    cases = []
    for name in CONTROLLERS:
        cases.append((name, 'truth',
                      _truth_step(name, params, target, poses, world.obstacles)))
        for beams in BEAM_COUNTS:
            cases.append((name, f'scan{beams}',
                          _scan_step(name, params, target, poses, scans[beams], beams)))
    noisy = [cast_scan(p, world.shapes_at(0.0),
                       RangeSensorParams(beams=360, range_noise_sigma_m=NOISY_SIGMA_M),
                       np.random.default_rng(k)) for k, p in enumerate(poses)]
    cases.append(('hybrid', 'pipeline360',
                  _pipeline_step(params, target, poses, times, scans[360])))
    cases.append(('hybrid', NOISY_PIPELINE, _pipeline_step(params, target, poses, times, noisy)))
    dense_world, dense_poses, dense_times = _run_poses(count, DENSE_WORLD)
    dense_sensor = RangeSensorParams(beams=360, range_noise_sigma_m=NOISY_SIGMA_M)
    dense = [cast_scan(p, dense_world.shapes_at(t), dense_sensor, np.random.default_rng(k))
             for k, (p, t) in enumerate(zip(dense_poses, dense_times))]
    dense_returns = min(int(np.count_nonzero(np.isfinite(s.ranges))) for s in dense)
    cases.append(('hybrid', DENSE_PIPELINE, _pipeline_step(
        dense_world.params, dense_world.target, dense_poses, dense_times, dense)))
    cases.append(('bare-numpy', 'truth', _bare_step(params, target, poses, world.obstacles)))
    samples: list[list[np.ndarray]] = [[] for _ in cases]
    calibration = []
    for _ in range(passes):
        calibration.append(_calibration_ms())
        for case, (_, _, step) in enumerate(cases):
            samples[case].append(time_calls(step, count))
    timings = [_timing(name, source, passes_us)
               for (name, source, _), passes_us in zip(cases, samples)]
    by_case = {(t.controller, t.source): t for t in timings}
    hybrid, bare = by_case['hybrid', 'truth'], by_case['bare-numpy', 'truth']
    pipeline, noisy_pipeline = by_case['hybrid', 'pipeline360'], by_case['hybrid', NOISY_PIPELINE]
    dense_pipeline = by_case['hybrid', DENSE_PIPELINE]
    figures = {'hybrid_over_bare': hybrid.median_us / bare.median_us,
               'pipeline360_median_us': pipeline.median_us,
               'pipeline360_best_median_us': pipeline.best_median_us,
               'pipeline360_p99_us': pipeline.p99_us,
               'noisy_pipeline360_median_us': noisy_pipeline.median_us,
               'noisy_pipeline360_best_median_us': noisy_pipeline.best_median_us,
               'dense_pipeline360_median_us': dense_pipeline.median_us,
               'dense_pipeline360_best_median_us': dense_pipeline.best_median_us,
               'dense_min_returns': float(dense_returns),
               'published_pipeline360_median_us': PUBLISHED_PIPELINE360_US[0],
               'published_pipeline360_best_median_us': PUBLISHED_PIPELINE360_US[1],
               'passes': float(passes),
               'calibration_fastest_ms': min(calibration),
               'calibration_slowest_ms': max(calibration)}
    return timings, figures


def _calibration_ms() -> float:
    """Wall time [ms] of a fixed pure-Python loop: how fast the machine runs this pass."""
    start = time.perf_counter()
    total = 0
    for i in range(CALIBRATION_LOOPS):
        total += i * i
    return (time.perf_counter() - start) * 1000.0


def _timing(name: str, source: str, passes_us: list[np.ndarray]) -> Timing:
    us = np.concatenate(passes_us)
    return Timing(name, source, len(us), float(np.median(us)), float(np.percentile(us, 99)),
                  min(float(np.median(p)) for p in passes_us))


def _truth_step(name: str, params: ControllerParams, target: Sequence[float],
                poses: np.ndarray, obstacles: Obstacles) -> Callable[[int], object]:
    ctl = make_controller(name, params, target)
    points = [(float(p[0]), float(p[1])) for p in poses]
    return lambda k: ctl.tick(points[k], obstacles, 0.0)


def _scan_step(name: str, params: ControllerParams, target: Sequence[float],
               poses: np.ndarray, scans: list, beams: int) -> Callable[[int], object]:
    ctl = make_controller(name, params, target)
    tracker = ObstacleTracker(ScanParams())
    scan_params = ScanParams()
    sensor = RangeSensorParams(beams=beams)

    def step(k: int) -> None:
        pose, scan = poses[k], scans[k]
        found = extract_obstacles(scan.ranges, scan.angle_min, scan.angle_increment,
                                  sensor.range_min_m, sensor.range_max_m, pose, scan_params,
                                  inflation=params.inflation)
        seen = tracker.update(found.obstacles, params.obstacle_radius, 0.05 * k,
                              origin=pose[:2])
        ctl.tick((float(pose[0]), float(pose[1])), seen, 0.0)

    return step


def _pipeline_step(params: ControllerParams, target: Sequence[float], poses: np.ndarray,
                   times: np.ndarray, scans: list) -> Callable[[int], object]:
    """The node's work per scan: odometry, scan and tick of one pipeline along the poses,
    each at its own time of the run (so the tracker sees the obstacles' true motion)."""
    pipe = ControlPipeline(params)
    pipe.set_goal(*target)
    sensor = RangeSensorParams(beams=360)

    def step(k: int) -> None:
        pose, scan = poses[k], scans[k]
        t = float(times[k])
        pipe.on_odom(t, float(pose[0]), float(pose[1]), float(pose[2]))
        pipe.on_scan(t, scan.ranges, scan.angle_min, scan.angle_increment,
                     sensor.range_min_m, sensor.range_max_m)
        pipe.step(t)

    return step


def _bare_step(params: ControllerParams, target: Sequence[float], poses: np.ndarray,
               obstacles: Obstacles) -> Callable[[int], object]:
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

    return step
