"""The ROS loop in one process: simulator + range_sensor + controller over rclpy (bringup).

Every shipped paper scenario and robot-scale scenario must reach its target with no
collision, through the LaserScan path and through the ``obstacles`` PoseArray path, and land
close to the offline simulation of the same world (same controller, same parameters; the
ROS loop adds about one step of latency and, with ``scan``, the scan perception). The
simulator runs as fast as the machine allows (real_time_factor 50 is never reached), which
bringup's executor order keeps free of backlog.
"""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.parameter import Parameter
from std_msgs.msg import String

from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.control.pipeline import ControlPipeline, SafetyParams
from hybrid_nav_ros.nodes import bringup
from hybrid_nav_ros.nodes.bringup import RunMonitor, RunOptions, run
from hybrid_nav_ros.sim.closed_loop import RunResult, simulate
from hybrid_nav_ros.sim.worlds import default_worlds_dir, load_world
from hybrid_nav_ros.tools.plotting import draw_potential

pytestmark = pytest.mark.ros

AS_FAST_AS_POSSIBLE = 50.0
WORLDS = sorted(p.stem for p in default_worlds_dir().glob('*.yaml')
                if p.stem.startswith(('paper_', 'robot_')))


#: One ROS run per (world, source), shared by the tests of this module: each costs 4–9 s of
#: wall time, and the jump-count worlds paper_4 and robot_3 are shipped scenarios too.
_RUNS: dict[tuple[str, str], RunResult] = {}


def ros_run(ros, name: str, source: str) -> RunResult:
    """The bringup run of shipped world ``name`` through ``source`` (made once)."""
    if (name, source) not in _RUNS:
        _RUNS[name, source] = run(load_world(name), RunOptions(
            source=source, real_time_factor=AS_FAST_AS_POSSIBLE), ros.context)
    return _RUNS[name, source]


def cases() -> list:
    out = []
    for name in WORLDS:
        for source in ('scan', 'obstacles'):
            out.append(pytest.param(name, source, id=f'{name}-{source}'))
    return out


@pytest.mark.parametrize('name, source', cases())
def test_reaches_target_without_collision(ros, name: str, source: str) -> None:
    world = load_world(name)
    result = ros_run(ros, name, source)
    offline = simulate(world)
    assert result.reached, result.summary()
    assert not result.collided and result.min_clearance_m > 0.0
    # through the scan the controller fits the disks it sees (radius per object, noise) and
    # its collision gate may slow it near a return: the run is close to the offline one
    # with true disks, not equal to it
    tolerance = 0.05 if source == 'obstacles' else 0.35
    assert result.time_s == pytest.approx(offline.time_s, rel=tolerance)
    assert result.path_length_m == pytest.approx(offline.path_length_m, rel=tolerance)
    assert result.jumps['D1a'] >= 1 or offline.jumps['D1a'] == 0
    assert result.trajectory.mode[-1] == 'REACHED'


#: Worlds whose jump counts over ROS (PoseArray source) are compared with the offline run:
#: G1b reductions (paper_4), two obstacles with reductions (code_5), a G2 switch (code_4),
#: obstacles entering and leaving the PoseArray's range one after another (robot_3).
JUMP_WORLDS = ('paper_4_reduction', 'code_5_four_obstacles', 'code_4_second_evasion',
               'robot_3_four_down')


@pytest.mark.parametrize('name', JUMP_WORLDS)
def test_jump_counts_match_offline(ros, name: str) -> None:
    world = load_world(name)
    result = ros_run(ros, name, 'obstacles')
    offline = simulate(world)
    assert result.reached, result.summary()
    # the loop's one step of latency may shift a G1b reduction by a tick, nothing more
    for kind, count in offline.jumps.items():
        assert abs(result.jumps[kind] - count) <= 1, (kind, result.jumps, offline.jumps)
    assert result.jumps['D1a'] == offline.jumps['D1a']
    assert result.q_switches == offline.q_switches
    assert result.trajectory.j[-1] == sum(result.jumps.values()) == len(
        result.trajectory.events)


@pytest.mark.parametrize('source', ['obstacles', 'both'])
def test_pose_array_ids_follow_positions_not_array_order(source: str) -> None:
    prm = profile('paper')
    pipe = ControlPipeline(prm, safety=SafetyParams(obstacle_source=source))
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    pipe.on_scan(0.0, [float('inf')] * 4, -3.0, 2.0, 0.1, 10.0)     # free scan for 'both'
    near, far, new = (0.5, 0.05), (2.0, 1.0), (2.5, -1.0)

    def ids() -> dict:
        obstacles = pipe.pose_array.value
        return dict(zip(map(tuple, obstacles.centres.tolist()), obstacles.ids))

    pipe.on_obstacles(0.0, [far, near])
    assert [e.kind for e in pipe.step(0.01).tick.events] == ['D1a']
    first, stored = ids(), pipe.controller.state.ell_id
    pipe.on_obstacles(0.01, [new, near, far])      # one more in range, order changed
    second = ids()
    assert (second[near], second[far]) == (first[near], first[far])
    assert second[new] not in first.values()
    assert pipe.step(0.02).tick.events == []        # the stored obstacle is still ℓ
    assert pipe.controller.state.ell_id == stored
    pipe.on_obstacles(0.02, [near])                 # the others left the range
    assert pipe.step(0.03).tick.events == [] and pipe.controller.state.ell_id == stored


def _monitor(ros) -> RunMonitor:
    return ros.add(RunMonitor(load_world('paper_1_single'), 100.0, context=ros.context))


def _feed(monitor: RunMonitor, state: dict) -> None:
    monitor._on_state(String(data=json.dumps(state)))


def test_monitor_counts_every_jump_of_a_tick(ros) -> None:
    # two disjoint obstacles inside b_o + c0 of the robot: G1b reduces c twice, then D1a
    # stores the nearer one, all in the first tick (overlapping ones would be merged into one
    # capsule by the pipeline, control/merging.py)
    prm = profile('paper')
    pipe = ControlPipeline(prm, safety=SafetyParams(obstacle_source='obstacles'))
    pipe.set_goal(3.0, 0.0)
    pipe.on_odom(0.0, 0.0, 0.0, 0.0)
    pipe.on_obstacles(0.0, [[prm.obstacle_radius + 0.05, 0.3], [-0.3, prm.obstacle_radius + 0.18]])
    command = pipe.step(0.01)
    assert [e.kind for e in command.tick.events] == ['D1b', 'D1a']
    monitor = _monitor(ros)
    _feed(monitor, pipe.state_dict(0.01))
    assert monitor.outcome.jumps == {'D1a': 1, 'D1b': 1, 'D2': 0, 'D3': 0}
    (d1b, _), (d1a, _) = monitor.outcome.trajectory.events
    assert d1b.before.c == prm.c0 and d1b.after.c == pytest.approx(prm.eta ** 2 * prm.c0)
    assert (d1a.before.p, d1a.after.p, d1a.after.ell_id) == (1, 1, 0)
    _feed(monitor, pipe.state_dict(0.01) | {'t': 0.02, 'events': []})   # a tick, no jump
    assert sum(monitor.outcome.jumps.values()) == 2


def _state(t: float, mode: str, q: int, events: list | None = None) -> dict:
    return {'t': t, 'x': [0.0, 0.0], 'q': q, 'p': 1, 'c': 0.3, 'ell_id': 0, 'ell': [1.0, 0.0],
            'mode': mode, 'u': [0.0, 0.0], 'events': events or []}


def test_monitor_counts_escape_flips_and_episodes_as_offline(ros) -> None:
    d2 = {'kind': 'D2', 't': 0.04,
          'before': {'q': 2, 'p': 1, 'c': 0.3, 'ell_id': 0, 'ell': [1.0, 0.0]},
          'after': {'q': 1, 'p': 1, 'c': 0.3, 'ell_id': 0, 'ell': [1.0, 0.0]}}
    monitor = _monitor(ros)
    for state in (_state(0.01, 'AVOIDING', 1),
                  _state(0.02, 'ESCAPE', 2),         # flip inside C0_q: q switch, no jump
                  _state(0.03, 'STOPPED', 2),        # no automaton tick: episode goes on
                  _state(0.04, 'ESCAPE', 2, [d2]),   # G2 to 1, then the flip back to 2
                  _state(0.05, 'AVOIDING', 2),
                  _state(0.06, 'ESCAPE', 2)):        # a second episode
        _feed(monitor, state)
    out = monitor.outcome
    assert (out.q_switches, out.escapes, out.jumps['D2']) == (3, 2, 1)


@pytest.mark.parametrize('recovers, ends', [(True, False), (False, True)])
def test_a_blocked_tick_ends_the_run_only_without_recovery(ros, recovers: bool,
                                                           ends: bool) -> None:
    # with recovery the supervisor backs off after BLOCKED and goes on (as the offline scan
    # loop lets it); a run ends on BLOCKED only when the controller never recovers, and on
    # FAILED (recoveries exhausted) in any case
    monitor = ros.add(RunMonitor(load_world('paper_1_single'), 100.0, recovers=recovers,
                                 context=ros.context, parameter_overrides=[
                                     Parameter('use_sim_time', value=True)]))   # time 0
    _feed(monitor, _state(0.01, 'AVOIDING', 1))
    _feed(monitor, _state(0.02, 'BLOCKED', 1))
    assert monitor.done is ends
    _feed(monitor, _state(0.03, 'FAILED', 1))
    assert monitor.done and monitor.outcome.end_t == pytest.approx(0.02 if ends else 0.03)


def test_twist_stamped_end_to_end(ros) -> None:
    seen: list[TwistStamped] = []

    def probe(context, world):
        node = ros.node('stamped_probe')
        node.create_subscription(TwistStamped, 'cmd_vel', seen.append, 10)
        return node

    world = load_world('robot_1_single')
    result = run(world, RunOptions(stamped=True, real_time_factor=AS_FAST_AS_POSSIBLE),
                 ros.context, extra_nodes=[probe])
    assert result.reached and not result.collided
    moving = [m for m in seen if m.twist.linear.x > 0.0]
    assert moving and all(m.header.frame_id == 'base_link' for m in seen)


def test_timeout_in_sim_time_ends_the_run(ros) -> None:
    world = load_world('robot_1_single')
    result = run(world, RunOptions(timeout_s=2.0, real_time_factor=AS_FAST_AS_POSSIBLE),
                 ros.context)
    assert not result.reached and not result.collided
    assert 2.0 <= result.time_s < 2.5
    assert 0.0 < result.path_length_m < 0.3 * 2.5


def test_cli_json_summary_has_offline_keys_and_plot(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)               # anything bringup writes by default lands here
    figure = tmp_path / 'run.png'
    code = bringup.main(['robot_1_single', '--real-time-factor', str(AS_FAST_AS_POSSIBLE),
                         '--json', '--plot', str(figure), '--set', 'v_max=0.35'])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    offline = simulate(load_world('robot_1_single', overrides={'v_max': 0.35})).summary()
    assert code == 0
    assert set(summary) == set(offline)
    assert set(summary['jumps']) == set(offline['jumps'])
    assert summary['reached']
    assert summary['time_s'] == pytest.approx(offline['time_s'], rel=0.05)
    assert figure.stat().st_size > 0


def test_cli_rejects_bad_arguments(capsys) -> None:
    assert bringup.main(['no_such_world']) == 2
    assert bringup.main(['robot_1_single', '--real-time-factor', '0']) == 2
    assert bringup.main(['robot_1_single', '--set', 'k=-1']) == 2
    assert 'k' in capsys.readouterr().err


def test_potential_panel_of_a_ros_run_has_data(ros) -> None:
    """The V_q panel of ``bringup --plot`` draws the V_q of every automaton tick (~/state)."""
    world = load_world('robot_1_single')
    result = run(world, RunOptions(real_time_factor=AS_FAST_AS_POSSIBLE), ros.context)
    offline = simulate(world)
    assert result.reached, result.summary()
    traj = result.trajectory
    potential = [v for v, mode in zip(traj.potential, traj.mode)
                 if mode in ('GO_TO_GOAL', 'AVOIDING')]
    assert len(potential) > 10 and all(v > 0.0 for v in potential)
    # the run starts at the world's start, as the offline run does: same V_q there
    assert max(v for v in traj.potential if v == v) == pytest.approx(
        max(offline.trajectory.potential), rel=0.05)
    fig, ax = plt.subplots()
    try:
        draw_potential(ax, result)
        (line,) = ax.get_lines()[:1]
        assert len(line.get_xdata()) >= len(potential)
    finally:
        plt.close(fig)
