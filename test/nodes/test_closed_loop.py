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

import pytest
from geometry_msgs.msg import TwistStamped

from hybrid_nav_ros.core.simulation import simulate
from hybrid_nav_ros.core.worlds import default_worlds_dir, load_world
from hybrid_nav_ros.nodes import bringup
from hybrid_nav_ros.nodes.bringup import RunOptions, run

pytestmark = pytest.mark.ros

AS_FAST_AS_POSSIBLE = 50.0
WORLDS = sorted(p.stem for p in default_worlds_dir().glob('*.yaml')
                if p.stem.startswith(('paper_', 'robot_')))


def cases() -> list:
    out = []
    for name in WORLDS:
        for source in ('scan', 'obstacles'):
            out.append(pytest.param(name, source, id=f'{name}-{source}'))
    return out


@pytest.mark.parametrize('name, source', cases())
def test_reaches_target_without_collision(ros, name: str, source: str) -> None:
    world = load_world(name)
    result = run(world, RunOptions(source=source, real_time_factor=AS_FAST_AS_POSSIBLE),
                 ros.context)
    offline = simulate(world)
    assert result.reached, result.summary()
    assert not result.collided and result.min_clearance_m > 0.0
    assert result.time_s == pytest.approx(offline.time_s, rel=0.05)
    assert result.path_length_m == pytest.approx(offline.path_length_m, rel=0.05)
    assert result.jumps['D1a'] >= 1 or offline.jumps['D1a'] == 0
    assert result.trajectory.mode[-1] == 'REACHED'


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
    assert summary['reached'] and summary['time_s'] == pytest.approx(offline['time_s'],
                                                                      rel=0.05)
    assert figure.stat().st_size > 0


def test_cli_rejects_bad_arguments(capsys) -> None:
    assert bringup.main(['no_such_world']) == 2
    assert bringup.main(['robot_1_single', '--real-time-factor', '0']) == 2
    assert bringup.main(['robot_1_single', '--set', 'k=-1']) == 2
    assert 'k' in capsys.readouterr().err
