"""The real-world scenes closed over DDS through the scan, both robot models.

Each case is ``bringup`` as its user runs it (``bringup WORLD --robot-model M --json``, the
planner node added for the rooms): simulator, range_sensor (ray-casting the physical shapes),
controller with ``obstacle_source: scan`` and the run monitor over rclpy and Fast DDS. The
holonomic and the unicycle run of a scene go at once, as two processes in two ROS domains, one
per core. Asserted: the target reached and no contact reported by the simulator (the run ends
at the first one, so ``collided`` false means zero). The lidar scenes (mixed radii, the person
crossing at 0.5 m/s), a 2 m wall across the path, the corridor with a box (0.85 m gap) and
the rooms scenes with the planner (the 0.9 m doors on and off the line, the 1.2 m door off
it, U-trap, L-shape, corridor turn) are closed-loop cases of docs/benchmarks.md suite 7.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hybrid_nav_ros.nodes.fleet import stop_all

#: Two runs of up to about 90 s of simulated time each, on a shared 2-core machine.
pytestmark = [pytest.mark.multiprocess, pytest.mark.timeout(420)]

BIN = Path(sys.executable).parent
MODELS = ('holonomic', 'unicycle')
#: First ROS domain of these tests (each case takes two consecutive ids).
FIRST_DOMAIN = 120
#: Simulated seconds per wall second asked for: as fast as the machine goes.
AS_FAST_AS_POSSIBLE = 50.0
#: Wall budget of one pair of runs [s].
RUN_WALL_S = 360.0
#: (world, with the planner node): scenes both models reach in every seed of suite 7.
#: Left out for the suite's time (about 13 s each), with their figures in docs/benchmarks.md:
#: the two boxes (the corridor with a box, kept, has the narrower gap), the person at 0.3 m/s
#: and the 1.2 m door on the line (milder forms of the person at 0.5 m/s and of the 1.2 m
#: door off the line, kept).
SCENES = (('tb_mixed_radii', False), ('tb_person_crossing_05', False), ('tb_wall_2m', False),
          ('tb_corridor_box', False), ('tb_rooms_door_09_on', True),
          ('tb_rooms_door_09_off', True), ('tb_rooms_door_12_off', True), ('tb_u_trap', True),
          ('tb_l_shape', True), ('tb_corridor_turn', True))


def bringup(world: str, model: str, planner: bool, domain: int) -> subprocess.Popen:
    """``bringup`` on ``world`` in its own ROS domain, JSON summary on stdout, no bag."""
    args = [str(BIN / 'bringup'), world, '--robot-model', model, '--json', '--no-record',
            '--real-time-factor', str(AS_FAST_AS_POSSIBLE)]
    if planner:
        args.append('--planner')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def summary(proc: subprocess.Popen) -> dict:
    """The JSON summary a finished bringup printed (first stdout line), or fail with its log."""
    out, err = proc.communicate(timeout=RUN_WALL_S)
    lines = out.strip().splitlines()
    assert lines, f'bringup printed no summary (exit {proc.returncode}): {err[-2000:]}'
    return json.loads(lines[0])


@pytest.mark.parametrize('index, world, planner',
                         [pytest.param(k, w, p, id=w) for k, (w, p) in enumerate(SCENES)])
def test_scene_is_reached_without_contact_on_both_models(index: int, world: str,
                                                         planner: bool) -> None:
    procs = [bringup(world, model, planner, FIRST_DOMAIN + 2 * index + k)
             for k, model in enumerate(MODELS)]
    try:
        results = {model: summary(proc) for model, proc in zip(MODELS, procs)}
    finally:
        stop_all(procs)
    for model, res in results.items():
        print(f"\n{world} {model}: reached {res['reached']} in {res['time_s']} s, "
              f"min clearance {res['min_clearance_m']} m")
    for model, res in results.items():
        assert not res['collided'], (model, res)
        assert res['reached'], (model, res)
