"""Physical shapes through the controller's real scan path, with the shipped TurtleBot setup.

The fake sensor casts the physical surfaces (REAL_WORLD R1); the ControlPipeline is driven as
the controller node drives it (odom at the control rate, a scan every second tick, then a
step), with the ``turtlebot`` profile, default ScanParams and UnicycleParams (exactly the values
of ``config/controller_turtlebot.yaml``), σ = 1 cm range noise. The body clearance is measured
against the physical shapes, exactly over each arc.
"""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.pipeline import ControlPipeline
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.perception.scan import ScanParams
from hybrid_nav_ros.sim.raycast import RangeSensorParams, cast_scan
from hybrid_nav_ros.sim.unicycle_model import UnicycleModel, arc_sagitta
from hybrid_nav_ros.sim.worlds import load_world

ROBOT = UnicycleParams()
SENSOR = RangeSensorParams(range_noise_sigma_m=0.01)


def scan_loop(name: str, seed: int) -> tuple[str, float]:
    """Final mode and least body clearance of one scan-driven run (stops at contact)."""
    world = load_world(name)
    pipe = ControlPipeline(world.params, ScanParams(), robot=ROBOT)
    pipe.set_goal(*world.target)
    theta0 = math.atan2(world.target[1] - world.start[1], world.target[0] - world.start[0])
    model = UnicycleModel(ROBOT, (*world.start, theta0))
    rng = np.random.default_rng(seed)
    dt = world.params.dt
    clearance, mode = math.inf, ''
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
            before[:2], model.pose[:2], t, t + dt, ROBOT.robot_radius_m)
            - arc_sagitta(model.v, model.omega, dt))
        if clearance < 0.0:
            break
    return mode, clearance


@pytest.mark.parametrize('name', ['tb_phys_1_single', 'tb_phys_2_two', 'tb_phys_3_four_down'])
def test_profile_radius_worlds_keep_the_margin_through_the_scan(name):
    """Where the obstacles have about the profile's radius (b_o − ρ = 0.2 m; tb_phys_2_two
    also has a 0.3 m circle, fitted as 0.2 m: its centre lands nearer, the safe side), the
    look-ahead guarantee (body clearance ≥ margin) survives the real scan."""
    for seed in range(2):
        mode, clearance = scan_loop(name, seed)
        assert mode == 'REACHED'
        assert clearance > ROBOT.safety_margin_m - 0.01          # σ = 1 cm range noise


@pytest.mark.xfail(strict=False, reason='needs the perception branch')
def test_physical_disks_of_mixed_radii_keep_the_designed_clearance():
    """REAL_WORLD R1/R3: legs (0.1 m), a bin (0.3 m) and a pillar (0.8 m) through one fixed
    fit radius (0.2 m): the pillar becomes a fan of small disks and the robot stops BLOCKED
    (measured on the fixed-radius fit); reaching with the designed clearance (body ≥ margin)
    needs a radius per object."""
    for seed in range(2):
        mode, clearance = scan_loop('tb_mixed_radii', seed)
        assert mode == 'REACHED'
        assert clearance > ROBOT.safety_margin_m - 0.01
