"""Scan-driven TurtleBot runs past a crossing person (REAL_WORLD R5), for the tests and docs.

The :class:`~hybrid_nav_ros.control.pipeline.ControlPipeline` is driven as the controller node
drives it (odom every tick, a scan every second tick, then a step) with the shipped
``turtlebot`` profile and default ScanParams / UnicycleParams; the fake lidar casts the
physical shapes at the tick's time with σ = 1 cm range noise and 5 % dropouts (+inf, no
return). The body contact is exact: each step's arc against the shapes grown by the body
radius over the step's time interval (:meth:`Scene.sweep_clearance`, minus the arc's sagitta).

``phased_world`` moves the person's start along its line so that it first crosses the robot's
path at a time drawn from [4, 14] s: the person meets the robot anywhere on its way (the
shipped worlds fix one timing). Run ``python -m test.sim.crossing_runs`` for the table of
docs/design.md ("Moving obstacles and the collision gate").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import yaml

from hybrid_nav_ros.control.gate import GateParams
from hybrid_nav_ros.control.moving import MovingParams
from hybrid_nav_ros.control.pipeline import ControlPipeline, default_gate
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.perception.scan import ScanParams
from hybrid_nav_ros.sim.raycast import RangeSensorParams, cast_scan
from hybrid_nav_ros.sim.unicycle_model import UnicycleModel, arc_sagitta
from hybrid_nav_ros.sim.worlds import World, load_world, resolve_world_path, world_from_dict

ROBOT = UnicycleParams()
SENSOR = RangeSensorParams(range_noise_sigma_m=0.01, dropout_probability=0.05,
                           dropout_value='inf')
WORLDS = ('tb_person_crossing_03', 'tb_person_crossing_05')


@dataclass(frozen=True)
class CrossingRun:
    """Outcome of one run: the final mode, least body clearance [m], gate interventions,
    duration and the commanded body speed of the last step (0: the person walked into a
    stopped robot)."""

    mode: str
    clearance: float
    interventions: int
    time_s: float
    last_speed: float

    @property
    def contact(self) -> bool:
        """True when the body touched a physical shape."""
        return self.clearance < 0.0


def configurations(world: World) -> dict[str, tuple[GateParams, MovingParams]]:
    """The four settings compared: neither layer, moving inflation only, gate only, both."""
    gate = default_gate(world.params)
    off = dataclasses.replace(gate, enabled=False)
    static = MovingParams(inflation_s=0.0)
    return {'neither': (off, static), 'inflation': (off, MovingParams()),
            'gate': (gate, static), 'both': (gate, MovingParams())}


def phased_world(name: str, seed: int) -> World:
    """The world with its person starting so that it reaches y = 0 after T ~ U(4, 14) s."""
    data = yaml.safe_load(resolve_world_path(name).read_text())
    person = data['shapes'][0]['moving_circle']
    y0 = -person['speed'] * np.random.default_rng(1000 + seed).uniform(4.0, 14.0)
    person['waypoints'] = [[3.0, y0], [3.0, y0 + 4.2]]
    return world_from_dict(data, name)


def crossing_run(world: World, seed: int, gate: GateParams, moving: MovingParams
                 ) -> CrossingRun:
    """One scan-driven run until REACHED, BLOCKED, contact or the world's time limit."""
    pipe = ControlPipeline(world.params, ScanParams(), robot=ROBOT, gate=gate, moving=moving)
    pipe.set_goal(*world.target)
    heading = math.atan2(world.target[1] - world.start[1], world.target[0] - world.start[0])
    model = UnicycleModel(ROBOT, (*world.start, heading))
    rng = np.random.default_rng(seed)
    dt = world.params.dt
    clearance, mode, t = math.inf, '', 0.0
    for k in range(int(world.max_time_s / dt)):
        t = k * dt
        pipe.on_odom(t, *model.pose)
        if k % 2 == 0:
            scan = cast_scan(model.pose, world.shapes_at(t), SENSOR, rng)
            pipe.on_scan(t, scan.ranges, scan.angle_min, scan.angle_increment,
                         SENSOR.range_min_m, SENSOR.range_max_m)
        cmd = pipe.step(t)
        mode = cmd.mode
        if mode in ('REACHED', 'BLOCKED'):
            break
        before = model.pose
        model.step(cmd.vx, cmd.wz, dt)
        clearance = min(clearance, world.scene.sweep_clearance(
            before[:2], model.pose[:2], t, t + dt, world.params.robot_radius)
            - arc_sagitta(model.v, model.omega, dt))
        if clearance < 0.0:
            break
    return CrossingRun(mode, clearance, pipe.gate_interventions, t, abs(cmd.vx))


def table(seeds: int = 20) -> list[str]:
    """One line per world, timing (shipped / phased) and configuration."""
    lines = []
    for name in WORLDS:
        for timing in ('shipped', 'phased'):
            base = load_world(name)
            for label, (gate, moving) in configurations(base).items():
                runs = [crossing_run(phased_world(name, s) if timing == 'phased' else base,
                                     s, gate, moving) for s in range(seeds)]
                lines.append(
                    f'{name} {timing:7s} {label:9s} contacts {sum(r.contact for r in runs)}'
                    f'/{seeds} (robot stopped: '
                    f'{sum(r.contact and r.last_speed == 0.0 for r in runs)}), reached '
                    f'{sum(r.mode == "REACHED" for r in runs)}, '
                    f'min clearance {min(r.clearance for r in runs):.3f} m, median '
                    f'{np.median([r.clearance for r in runs]):.3f} m, gate interventions '
                    f'{np.mean([r.interventions for r in runs]):.1f}/run')
    return lines


if __name__ == '__main__':
    print('\n'.join(table()))
