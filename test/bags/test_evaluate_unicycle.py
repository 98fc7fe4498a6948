"""``hybrid-nav evaluate`` on bags of the unicycle loop (``bringup turtlebot_* --robot-model
unicycle``): the robot model comes from the recorded ``~/state``, and the inputs are replayed
in the order the controller handled them (``input_stamps``), so the re-run reproduces the
recorded (v, ω) commands to round-off; evaluated as the point mass it would not.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from test.nodes.conftest import RosHarness

import pytest

from hybrid_nav_ros.bags.evaluate import HOLONOMIC, evaluate_bag, recorded_robot
from hybrid_nav_ros.cli import main
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.nodes.bringup import RunOptions, run
from hybrid_nav_ros.nodes.recorder_node import recorder_factory, replay_hint
from hybrid_nav_ros.sim.worlds import World, load_world

pytestmark = pytest.mark.ros
WORLD = 'turtlebot_1_single'
#: Max |Δ(v, ω)| of the re-run (m/s and rad/s). Measured: 0.0 on both mappings, once 2e-8 with
#: the heading mapping (the replay follows the node's own input order, so even a sim-time
#: recorder that logs a step late and batches its callbacks does not matter); the bound only
#: allows float round-off.
REPRODUCTION_TOLERANCE = 1e-6


@pytest.fixture(scope='module', params=['lookahead', 'heading'])
def recorded(request, tmp_path_factory) -> tuple[Path, World, str]:
    """One bringup run of the TurtleBot world with the unicycle, recorded to a bag."""
    bag = tmp_path_factory.mktemp(request.param) / 'run'
    world = load_world(WORLD)
    harness = RosHarness()
    try:
        result = run(world, RunOptions(robot_model='unicycle', mapping=request.param,
                                       real_time_factor=50.0),
                     harness.context, extra_nodes=[recorder_factory(bag)])
    finally:
        harness.close()
    assert result.reached and not result.collided, result.summary()
    return bag, world, request.param


def test_evaluate_reruns_the_recorded_unicycle(recorded) -> None:
    bag, world, mapping = recorded
    same = evaluate_bag(bag, world.params)
    assert same.robot == UnicycleParams(mapping=mapping)
    diff = same.command_difference()
    assert diff['compared_ticks'] >= 100
    assert diff['max'] < REPRODUCTION_TOLERANCE
    turning = [t for t in same.ticks if t.recorded is not None and abs(t.recorded_wz) > 0.1]
    assert turning and all(t.recorded[1] == t.recomputed[1] == 0.0 for t in same.ticks)
    compared = [t for t in same.ticks if t.recorded_mode is not None]
    assert [t.mode for t in compared] == [t.recorded_mode for t in compared]
    assert same.jumps() == {k: same.recorded_jumps[k] for k in same.jumps()}
    assert same.jumps()['D1a'] >= 1
    # bringup drains the executor at the end, so the bag holds the terminal REACHED state
    recorded_time = same.time_to_goal(recorded=True)
    assert recorded_time is not None and same.time_to_goal() == pytest.approx(recorded_time)
    # the same bag re-run as the point mass commands (vx, vy) instead: far off
    holonomic = evaluate_bag(bag, world.params, robot=HOLONOMIC)
    assert holonomic.robot is None
    assert holonomic.command_difference()['max'] > 0.1


def test_the_printed_evaluate_command_reproduces_the_run(recorded, capsys) -> None:
    bag, world, mapping = recorded
    command = next(line.split('evaluate: ', 1)[1] for line in
                   replay_hint(bag, world.params).splitlines() if 'evaluate: ' in line)
    args = shlex.split(command)
    assert args[:2] == ['hybrid-nav', 'evaluate']
    assert main([*args[1:], '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['robot']['model'] == 'unicycle' and report['robot']['mapping'] == mapping
    assert report['commands']['max'] < REPRODUCTION_TOLERANCE


def test_recorded_robot_reads_params_or_infers_the_mapping_from_the_point() -> None:
    tuned = UnicycleParams(v_max=0.2, lookahead_m=0.1)
    state = {'x': [1.0, 2.0], 'point': [1.06, 2.08], 'twist': [0.1, 0.0]}
    assert recorded_robot([state | {'unicycle': tuned.__dict__}]) == tuned
    # older bags: only point/twist; |point - x| = l of the look-ahead, 0 for heading
    assert recorded_robot([state]) == UnicycleParams(lookahead_m=0.1)
    assert recorded_robot([state | {'point': [1.0, 2.0]}]) == UnicycleParams(mapping='heading')
    assert recorded_robot([{'x': [1.0, 2.0], 'twist': None, 'point': None},
                           {'x': [0.0, 0.0], 'q': 1}]) is None
