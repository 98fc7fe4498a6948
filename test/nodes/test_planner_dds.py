"""Planner + controller + simulator + range sensor as separate processes over DDS: the
controller follows the planner's plan around a U-trap (which it cannot leave without one).

The U is built from disks 2 cm apart (less than 2 c_min, so no gap is passable), open toward
the start, with the goal behind its bottom. An observer sends the goal once, watches
``controller/status`` and ``simulator/collisions``; the plan goes planner → controller on the
latched ``plan`` topic. Run under ``flock /tmp/dds.lock`` (shared machine).
"""

from __future__ import annotations

import json
import subprocess
import time
from test.nodes.conftest import RosHarness
from test.nodes.test_multiprocess import BIN, child_env, goal_message, stop

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import String, UInt32

from hybrid_nav_ros.nodes.controller_node import LATCHED_QOS
from hybrid_nav_ros.nodes.simulator_node import LATCHED
from hybrid_nav_ros.sim.worlds import load_world

pytestmark = pytest.mark.multiprocess

DOMAIN = 71
REAL_TIME_FACTOR = 4.0
#: Wall-time bound of the run: about 25 s of simulated time at up to 4x real time take 8 s
#: here; a loaded machine runs the four processes far slower (CI once reached t = 29 s in
#: 90 s), so the bound is generous and the failure message says how far the run got.
RUN_WALL_S = 140.0
SPACING = 0.52                 # disk centres [m]; radius 0.25: 2 cm gaps
#: The controller holds still this long (simulated) for the plan: the planner's latched plan
#: reached it up to 2 s of wall time (8 s simulated) after the goal, and a robot that set off
#: for the goal alone was inside the U by then.
PLAN_WAIT_S = 20.0


def u_trap_world(path) -> str:
    arms = [[float(x), sy * 2 * SPACING] for sy in (-1, 1)
            for x in np.arange(3.0 - 3 * SPACING, 3.0, SPACING)]
    bottom = [[3.0, k * SPACING] for k in range(-2, 3)]
    world = {'name': 'u_trap_disks', 'profile': 'robot', 'start': [0.0, 0.0],
             'target': [4.6, 0.0], 'obstacle_radius': 0.25, 'obstacles': arms + bottom,
             'max_time_s': 80.0}
    path.write_text(yaml.safe_dump(world))
    load_world(path)                                  # valid: disjoint disks, free endpoints
    return str(path)


def start(executable: str, *params: str):
    args = [str(BIN / executable), '--ros-args']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=child_env(DOMAIN), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)


@pytest.fixture(autouse=True)
def localhost_discovery(monkeypatch) -> None:
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def test_controller_follows_the_planners_plan_out_of_a_u_trap(tmp_path):
    world = u_trap_world(tmp_path / 'u_trap.yaml')
    w = f'world:={world}'
    procs = [start('simulator', w, f'real_time_factor:={REAL_TIME_FACTOR}'),
             start('range_sensor', w, 'use_sim_time:=true', 'scan_rate_hz:=20.0'),
             start('controller', 'use_sim_time:=true', 'obstacle_radius:=0.25',
                   f'carrot.plan_wait_s:={PLAN_WAIT_S}'),
             start('planner', w, 'use_sim_time:=true')]
    ros = RosHarness(domain_id=DOMAIN)
    statuses: list[dict] = []
    plans: list[Path] = []
    collisions = [0]
    node = ros.node('observer')
    node.create_subscription(String, 'controller/status',
                             lambda m: statuses.append(json.loads(m.data)), LATCHED_QOS)
    node.create_subscription(Path, 'plan', plans.append, LATCHED_QOS)
    node.create_subscription(UInt32, 'simulator/collisions',
                             lambda m: collisions.__setitem__(0, m.data), LATCHED)
    goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 5)
    try:
        started = time.monotonic()
        end = started + RUN_WALL_S
        while time.monotonic() < end:
            ros.executor.spin_once(timeout_sec=0.05)
            if not plans and goal_pub.get_subscription_count() >= 2:
                goal_pub.publish(goal_message((4.6, 0.0)))
                time.sleep(0.2)
            if statuses and statuses[-1]['status'] in ('REACHED', 'FAILED') or collisions[0]:
                break
        for proc in procs:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        assert plans and plans[-1].header.frame_id == 'odom'
        ys = [p.pose.position.y for p in plans[-1].poses]
        assert max(abs(y) for y in ys) > 2 * SPACING + 0.25      # round an arm of the U
        final = statuses[-1]
        progress = (f'{len(statuses)} statuses in {time.monotonic() - started:.0f} s of wall '
                    f'time, last at t = {final["t"]:.1f} s')
        assert final['status'] == 'REACHED', (progress, final)
        assert final['plan'] and final['carrot_changes'] >= 3
        assert collisions[0] == 0
        print(f"\nU-trap over DDS: reached at t = {final['t']:.1f} s, "
              f"{final['carrot_changes']} carrot changes, {final['recoveries']} recoveries")
    finally:
        stop(procs)
        ros.close()
