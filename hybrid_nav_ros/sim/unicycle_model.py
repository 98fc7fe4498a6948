"""The simulated differential-drive base (controller.md §7): exact arcs, limits, body contact, and
the offline unicycle closed loop.

The mapping from the hybrid command u to (v, ω) lives in
:mod:`hybrid_nav_ros.control.unicycle_mapping`; this module is the robot the mapping drives.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .closed_loop import RunResult, Trajectory, segment_clearance
from .pointmass import PointMassSim, StepResult
from .worlds import World
from ..control.automaton import JUMP_KINDS, HybridController, Mode, TickResult
from ..control.final_approach import APPROACH, FinalApproach
from ..control.geometry import Obstacles, Vec
from ..control.unicycle_mapping import (Pose, UnicycleParams, check_inflated, control_point,
                                        finite_values, inflated_obstacles, inflated_params,
                                        unicycle_command, wrap_angle)
from ..errors import HybridNavError, ParameterError


def body_obstacles(obstacles: Obstacles, params: UnicycleParams) -> Obstacles:
    """Physical disks grown by the robot radius: radii b_o,i − margin = r_obs,i + r_robot.

    The axle centre's distance to these is the body clearance. Raises
    :class:`ParameterError` if some b_o,i leaves no physical obstacle (r_obs ≤ 0).
    """
    radii = obstacles.radii - params.safety_margin_m
    physical = radii - params.robot_radius_m
    if len(physical) and physical.min() <= 0.0:
        k = int(physical.argmin())
        raise ParameterError('robot_radius_m', f'b_o = {obstacles.radii[k]:g} of obstacle '
                             f'{obstacles.ids[k]} is not larger than robot_radius_m + '
                             'safety_margin_m: the world is not built for this robot',
                             params.robot_radius_m)
    return Obstacles(obstacles.centres, radii, obstacles.ids)


# -- the model --------------------------------------------------------------------------------
def arc_step(pose: Sequence[float], v: float, omega: float, dt: float) -> Pose:
    """Exact unicycle motion for (v, ω) constant over dt (a circular arc, or a line).

    The chord has length v·dt·sinc(ωdt/2) along θ + ωdt/2, a form that needs no case split
    at ω = 0.
    """
    x, y, theta = pose
    half = 0.5 * omega * dt
    chord = v * dt * _sinc(half)
    return (x + chord * math.cos(theta + half), y + chord * math.sin(theta + half),
            wrap_angle(theta + 2.0 * half))


def arc_sagitta(v: float, omega: float, dt: float) -> float:
    """Largest distance between the arc of :func:`arc_step` and its chord, R(1 − cos(φ/2))."""
    phi = abs(omega * dt)
    if phi == 0.0:
        return 0.0
    return abs(v) * dt * 2.0 * math.sin(0.25 * phi) ** 2 / phi


class UnicycleModel:
    """Simulated differential-drive base: limits, optional acceleration limits, exact arcs.

    The velocity (v, ω) is piecewise constant: at each step it moves toward the command by
    at most a·dt (when an acceleration limit is set), is clipped to v_max and ω_max, and the
    pose then follows the exact arc. A non-finite command raises and changes nothing.
    """

    def __init__(self, params: UnicycleParams, pose: Sequence[float]) -> None:
        self.params = params
        self.pose: Pose = finite_values(pose, 3, 'pose')
        self.v = 0.0
        self.omega = 0.0

    def step(self, v_cmd: float, omega_cmd: float, dt: float) -> Pose:
        """Apply (v_cmd, ω_cmd) for dt seconds; returns the new pose (x, y, θ)."""
        v_cmd, omega_cmd, dt = finite_values((v_cmd, omega_cmd, dt), 3, 'command')
        if dt <= 0.0:
            raise HybridNavError(f'step: dt must be > 0, got {dt}')
        prm = self.params
        v = _toward(self.v, v_cmd, prm.v_accel_limit * dt)
        omega = _toward(self.omega, omega_cmd, prm.omega_accel_limit * dt)
        self.v = max(-prm.v_max, min(prm.v_max, v))
        self.omega = max(-prm.omega_max, min(prm.omega_max, omega))
        self.pose = arc_step(self.pose, self.v, self.omega, dt)
        return self.pose

    def body_twist(self) -> tuple[float, float]:
        """The applied (v, ω): body-frame linear.x and angular.z of the odometry twist."""
        return self.v, self.omega


# -- offline closed loop ------------------------------------------------------------------------
@dataclass
class UnicycleTrajectory(Trajectory):
    """:class:`Trajectory` whose ``x`` is the axle centre, plus heading, p and (v, ω)."""

    theta: list[float] = field(default_factory=list)
    point: list[tuple[float, float]] = field(default_factory=list)
    twist: list[tuple[float, float]] = field(default_factory=list)


def simulate_unicycle(world: World, uparams: UnicycleParams, mapping: str | None = None, *,
                      noise_sigma: float = 0.0, seed: int | None = None,
                      theta0: float | None = None, max_time_s: float | None = None
                      ) -> RunResult:
    """The hybrid controller driving a unicycle on ``world`` until an outcome.

    The controller (``world.params``, inflated by l for the look-ahead map) ticks on the
    controlled point of the measured pose and sees the inflated disks; the model integrates
    (x, y, θ) with exact arcs. ``mapping`` overrides ``uparams.mapping``; ``theta0`` is the
    initial heading (default: facing the target); ``noise_sigma`` [m] perturbs the measured
    axle position. ``min_clearance_m`` is the body clearance of the module docstring, a lower
    bound over each arc (chord clearance minus sagitta); ``collided`` means body contact.
    REACHED means base_link (the axle centre) is within goal_tolerance of the target: after
    the controlled point got there the :class:`~..control.final_approach.FinalApproach`
    drives the axle onto it, as the controller node does (``final_approach`` false: the
    controlled point only). The trajectory's mode is then ``APPROACH``.
    """
    up = uparams if mapping is None else dataclasses.replace(uparams, mapping=mapping)
    prm = inflated_params(world.params, up.point_offset)
    seen = inflated_obstacles(world.obstacles, up.point_offset)
    check_inflated(seen, prm)
    body = body_obstacles(world.obstacles, up)
    ctl = HybridController(prm, world.target)
    approach = FinalApproach(up, prm.goal_tolerance)
    if theta0 is None:
        theta0 = math.atan2(world.target[1] - world.start[1], world.target[0] - world.start[0])
    model = UnicycleModel(up, (world.start[0], world.start[1], theta0))
    rng = np.random.default_rng(seed)
    dt = prm.dt
    traj = UnicycleTrajectory()
    jumps = {k: 0 for k in JUMP_KINDS}
    escapes = q_switches = n_jumps = 0
    path, clearance = 0.0, body.clearance(world.start)
    last_mode, last_q, outcome = None, None, None
    horizon = world.max_time_s if max_time_s is None else max_time_s
    for k in range(int(math.ceil(horizon / dt)) + 1):
        t = k * dt
        x, y, theta = model.pose
        noise = rng.normal(0.0, noise_sigma, 2) if noise_sigma > 0.0 else (0.0, 0.0)
        point = control_point((x + noise[0], y + noise[1], theta), up)
        res = ctl.tick(point, seen, t)
        for ev in res.events:
            jumps[ev.kind] += 1
            traj.events.append((ev, (x, y)))
        n_jumps += len(res.events)
        q_switches += int(last_q is not None and res.state.q != last_q)
        escapes += int(res.mode == Mode.ESCAPE and last_mode != Mode.ESCAPE)
        last_q, last_mode = res.state.q, res.mode
        v, omega = unicycle_command(res.u, theta, up)
        mode = res.mode
        final = approach.command((x, y, theta), world.target, None, mode == Mode.REACHED)
        if final is not None:
            v, omega = final.v, final.omega
            mode = Mode.REACHED if final.reached else APPROACH
        stopped = mode in (Mode.REACHED, Mode.BLOCKED, Mode.JUMP_LIMIT)
        nxt = model.pose if stopped else model.step(v, omega, dt)
        _record(traj, t, n_jumps, res, (x, y, theta), point,
                (0.0, 0.0) if stopped else model.body_twist(),
                ctl.flow_potential(control_point(nxt, up)), mode)
        if stopped:
            outcome = mode
            break
        clearance = min(clearance, segment_clearance((x, y), nxt[:2], body)
                        - arc_sagitta(model.v, model.omega, dt))
        path += math.hypot(nxt[0] - x, nxt[1] - y)
        if clearance < 0.0:
            break
    return RunResult(
        world=world.name, controller=f'hybrid-unicycle-{up.mapping}',
        reached=outcome == Mode.REACHED, collided=clearance < 0.0,
        blocked=outcome == Mode.BLOCKED, time_s=traj.t[-1], path_length_m=path,
        min_clearance_m=clearance, jumps=jumps, escapes=escapes, q_switches=q_switches,
        noise_sigma=noise_sigma, seed=seed, trajectory=traj)


def _record(traj: UnicycleTrajectory, t: float, n_jumps: int, res: TickResult, pose: Pose,
            point: Vec, twist: tuple[float, float], potential_next: float,
            mode: Mode | str) -> None:
    """One row of the trajectory: the state at t and the command applied from t."""
    traj.t.append(t)
    traj.j.append(n_jumps)
    traj.x.append((pose[0], pose[1]))
    traj.theta.append(pose[2])
    traj.point.append(point)
    traj.q.append(res.state.q)
    traj.p.append(res.state.p)
    traj.c.append(res.state.c)
    traj.potential.append(res.potential)
    traj.potential_next.append(potential_next)
    traj.mode.append(mode.value if isinstance(mode, Mode) else mode)
    traj.u.append((float(res.u[0]), float(res.u[1])))
    traj.twist.append(twist)


# -- helpers ------------------------------------------------------------------------------------
def _toward(current: float, target: float, max_change: float) -> float:
    """target, or current moved toward it by at most max_change (> 0; 0 = unlimited)."""
    if max_change <= 0.0:
        return target
    return current + max(-max_change, min(max_change, target - current))


def _sinc(a: float) -> float:
    """sin(a)/a, with its Taylor series near 0."""
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


class UnicycleSim(PointMassSim):
    """A differential-drive base among the true disks, with the interface of PointMassSim.

    * Command: linear.x = v and angular.z = ω of the Twist (the other fields are checked
      for finiteness, not used), held and timed out exactly like the point mass's command.
    * Motion: :class:`~.UnicycleModel` (clipped to v_max and omega_max, optional
      acceleration limits, exact arcs); ``yaw`` is the model's heading.
    * Contact is *body* contact: ``obstacles`` holds the physical disks grown by the robot
      radius (:func:`~.body_obstacles`, radii b_o − margin), so the axle's clearance
      from them is the body clearance; over each arc it is bounded below by the chord's
      clearance minus the sagitta (:func:`~.arc_sagitta`).
    """

    def __init__(self, start: Sequence[float], obstacles: Obstacles, step_s: float,
                 cmd_timeout_s: float, robot: UnicycleParams, yaw: float = 0.0) -> None:
        super().__init__(start, body_obstacles(obstacles, robot), step_s, cmd_timeout_s, yaw)
        self.model = UnicycleModel(robot, (self.x[0], self.x[1], self.yaw))

    def set_robot(self, robot: UnicycleParams) -> None:
        """New limits (live parameter update); pose and current velocity are kept."""
        self.model.params = robot

    def set_command(self, twist_fields: Sequence[float]) -> bool:
        """Take (v, ω) = (linear.x, angular.z) of the six Twist fields; see PointMassSim."""
        if not super().set_command(twist_fields):
            return False
        self._command = (float(twist_fields[0]), float(twist_fields[5]))
        return True

    def step(self) -> StepResult:
        """Advance one step along the exact arc of the applied (v, ω)."""
        v_cmd, omega_cmd = self.applied_command()
        x0 = self.x
        x, y, self.yaw = self.model.step(v_cmd, omega_cmd, self.step_s)
        v, omega = self.model.body_twist()
        clearance = (segment_clearance(x0, (x, y), self.obstacles)
                     - arc_sagitta(v, omega, self.step_s))
        new_collision = self._advance((x, y), clearance)
        return StepResult(self.t, (x, y), (v, 0.0), clearance, new_collision, omega)
