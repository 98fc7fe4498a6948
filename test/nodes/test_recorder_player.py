"""Recorder and player nodes: closed-loop record → replay round trip, replay into a live
controller, every bag format, loud failures, and a recorder stopped by SIGINT/SIGTERM.

Timing bound (stated in the issue): the player's worst publish lateness stays below
``LATENESS_BOUND_S`` = 50 ms at rate 1 and rate 4 (measured here: a few ms; the bound leaves
room for a loaded 2-core machine, and a full-suite run once stalled 51 ms: the round trip
reruns up to twice, as the other wall-time bounds do).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from test.bags.factory import (bare_mcap, downgrade_metadata, humble_sqlite, synthetic_run,
                               tree_digest, write_bag)

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from hybrid_nav_ros.bags import BagEmptyError, BagReader, BagReadError, BagTopicError, BagTypeError
from hybrid_nav_ros.bags.evaluate import evaluate_bag
from hybrid_nav_ros.cli import main as main_cli
from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.nodes.controller_node import ControllerNode
from hybrid_nav_ros.nodes.player_node import PlayerNode, message_class
from hybrid_nav_ros.nodes.range_sensor_node import RangeSensorNode
from hybrid_nav_ros.nodes.recorder_node import RecorderNode
from hybrid_nav_ros.nodes.simulator_node import SimulatorNode
from hybrid_nav_ros.sim.worlds import load_world

from .conftest import RosHarness

pytestmark = pytest.mark.ros
WORLD = 'robot_1_single'
RECORD_WALL_S = 3.0
LATENESS_BOUND_S = 0.05
#: Max |u_evaluate - u_recorded| [m/s] on the package's own closed loop.
REPRODUCTION_TOLERANCE = 0.02
#: Live controller fed from the bag vs the recorded one, per tick [m/s].
LIVE_RMS_BOUND = 0.02
LIVE_MAX_BOUND = 0.15
P = Parameter


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> dict[str, Path]:
    """One closed loop (sim + sensor + controller) recorded to MCAP and sqlite3 at once."""
    out = tmp_path_factory.mktemp('rec')
    world = load_world(WORLD)
    h = RosHarness()
    try:
        h.add(SimulatorNode(context=h.context, parameter_overrides=[P('world', value=WORLD)]))
        h.add(RangeSensorNode(context=h.context, parameter_overrides=[P('world', value=WORLD)]))
        h.add(ControllerNode(context=h.context, parameter_overrides=[
            P('goal_x', value=float(world.target[0])),
            P('goal_y', value=float(world.target[1]))]))
        recorders = {
            storage: h.add(RecorderNode(
                context=h.context, cli_args=['--ros-args', '-r', f'__node:=rec_{storage}'],
                parameter_overrides=[P('output', value=str(out / storage)),
                                     P('storage', value=storage)]))
            for storage in ('mcap', 'sqlite3')}
        assert h.spin_until(lambda: all(r.counts.get('/cmd_vel', 0) >= 20
                                        for r in recorders.values()), timeout=30.0)
        h.spin_for(RECORD_WALL_S)
        for rec in recorders.values():
            rec.close()
    finally:
        h.close()
    return {storage: out / storage for storage in ('mcap', 'sqlite3')}


def _bag_contents(bag: Path) -> dict[str, list[bytes]]:
    with BagReader(bag) as reader:
        out: dict[str, list[bytes]] = {}
        for m in reader.messages():
            out.setdefault(m.topic, []).append(m.data)
        return out


def _listen(ros: RosHarness, bag: Path) -> dict[str, list[tuple[float, bytes]]]:
    """A raw listener on every topic of ``bag``: topic → [(wall time, bytes)]."""
    got: dict[str, list[tuple[float, bytes]]] = {}
    node = ros.node('listener')
    with BagReader(bag) as reader:
        topics = reader.topics()
    for t in topics:
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(
            message_class(t.msgtype), t.name,
            lambda d, n=t.name: got.setdefault(n, []).append((time.monotonic(), d)),
            qos, raw=True)
    return got


def _play(ros: RosHarness, bag: Path, **params):
    overrides = [P('bag', value=str(bag)), P('delay', value=0.3)] + [
        P(k, value=v) for k, v in params.items()]
    player = ros.add(PlayerNode(context=ros.context, parameter_overrides=overrides))
    player.play(ros.executor)
    ros.spin_for(0.3)
    return player


def test_recording_has_every_topic_with_qos_and_definitions(recorded):
    for storage, bag in recorded.items():
        with BagReader(bag) as reader:
            info = reader.info()
        topics = {t.name: t for t in info.topics}
        assert info.storage == storage and info.metadata_version == 9
        assert set(topics) == {'/odom', '/scan', '/cmd_vel', '/obstacles', '/controller/state'}
        assert all(t.has_definition and t.count > 0 for t in info.topics)
        assert topics['/scan'].offered_qos[0].reliability.name == 'BEST_EFFORT'
        assert topics['/odom'].offered_qos[0].reliability.name == 'RELIABLE'


@pytest.mark.flaky(reruns=2)        # a timing bound on a shared 2-core machine: one stall reruns
@pytest.mark.parametrize('rate', [1.0, 4.0])
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_identical_bytes_counts_and_timing(ros, recorded, storage, rate):
    bag = recorded[storage]
    before = tree_digest(bag)
    expected = _bag_contents(bag)
    with BagReader(bag) as reader:
        log_times = [m.log_time_ns for m in reader.messages(['odom'])]
    got = _listen(ros, bag)
    stats = _play(ros, bag, rate=rate).stats
    print(f'\n{storage} rate {rate}: {stats.text()}')
    assert {t: [d for _, d in v] for t, v in got.items()} == expected
    assert stats.counts == {t: len(v) for t, v in expected.items()}
    assert stats.worst_lateness_s < LATENESS_BOUND_S
    arrivals = [w for w, _ in got['/odom']]
    span_bag = (log_times[-1] - log_times[0]) / 1e9 / rate
    assert arrivals[-1] - arrivals[0] == pytest.approx(span_bag, abs=LATENESS_BOUND_S)
    assert tree_digest(bag) == before


def test_unlimited_rate_throughput(ros, recorded):
    bag = recorded['mcap']
    expected = _bag_contents(bag)
    got = _listen(ros, bag)
    stats = _play(ros, bag, rate=0.0).stats
    print(f'\nunlimited: {stats.text()}')
    assert {t: len(v) for t, v in got.items()} == {t: len(v) for t, v in expected.items()}


def test_replay_into_live_controller_matches_recorded_commands_and_modes(ros, recorded):
    bag = recorded['mcap']
    with BagReader(bag) as reader:
        rec = [json.loads(reader.deserialize(m).data)
               for m in reader.messages(['controller/state'])]
    goal = next(s['goal'] for s in rec if s['goal'] is not None)
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        P('use_sim_time', value=True), P('goal_x', value=goal[0]), P('goal_y', value=goal[1])]))
    live: list[dict] = []
    probe = ros.node('probe')
    probe.create_subscription(String, '/controller/state',
                              lambda m: live.append(json.loads(m.data)), 100)
    _play(ros, bag, topics='odom,scan,obstacles', clock=True)
    ros.executor.remove_node(ctl)
    live, rec = ([s for s in states if s['mode'] not in ('STOPPED', 'IDLE')]
                 for states in (live, rec))
    assert len(live) >= 0.8 * len(rec)

    def runs(modes):
        return [m for k, m in enumerate(modes) if k == 0 or modes[k - 1] != m]
    assert runs([s['mode'] for s in live]) == runs([s['mode'] for s in rec])
    # commands: each live tick against the recorded tick that held the nearest odometry
    # (by header stamp, whatever the two clocks and the timers' phases; 100 Hz odometry
    # against 20 Hz ticks, so the two poses are up to half a tick apart: a few mm/s)
    du = []
    for s in live:
        odom = s['input_stamps']['odom']
        r = min(rec, key=lambda r: abs(r['input_stamps']['odom'] - odom))
        du.append(math.hypot(s['u'][0] - r['u'][0], s['u'][1] - r['u'][1]))
    rms = math.sqrt(sum(d * d for d in du) / len(du))
    print(f'\nlive replay: {len(live)} ticks vs {len(rec)} recorded, |du| max {max(du):.4f} '
          f'RMS {rms:.4f} m/s')
    assert rms < LIVE_RMS_BOUND and max(du) < LIVE_MAX_BOUND


@pytest.fixture
def format_bags(tmp_path) -> dict[str, Path]:
    """The bag layouts of `ros2 bag record` Humble..Jazzy, made with rosbags."""
    run = synthetic_run(n=12)
    bags = {}
    for version in (4, 5, 7):
        bags[f'sqlite_v{version}'] = write_bag(tmp_path / f's{version}', run, 'sqlite3', 8)
        downgrade_metadata(bags[f'sqlite_v{version}'], version)
    humble_sqlite(bags['sqlite_v5'])
    bags['mcap_v8'] = write_bag(tmp_path / 'm8', run, 'mcap', 8)
    bags['mcap_v9'] = write_bag(tmp_path / 'm9', run, 'mcap', 9)
    bags['bare_mcap'] = bare_mcap(write_bag(tmp_path / 'bare', run, 'mcap'),
                                  tmp_path / 'bare.mcap')
    bags['sim_stamps'] = write_bag(tmp_path / 'sim', synthetic_run(n=12, stamp0_ns=7 * 10**9),
                                   'mcap')
    return bags


def test_every_bag_format_plays_byte_for_byte(format_bags):
    for name, bag in format_bags.items():
        ros = RosHarness()
        try:
            expected = _bag_contents(bag)
            got = _listen(ros, bag)
            stats = _play(ros, bag, rate=4.0).stats
            assert {t: [d for _, d in v] for t, v in got.items()} == expected, name
            assert stats.total == 24, name
        finally:
            ros.close()


def test_clock_follows_sim_time_stamps_of_a_wall_clock_bag(ros, format_bags):
    clocks: list[int] = []
    ros.node('clock_probe').create_subscription(
        Clock, '/clock', lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    stats = _play(ros, format_bags['sim_stamps'], rate=2.0, clock=True).stats
    assert stats.total == 24
    assert clocks[0] >= 7 * 10**9 and max(clocks) == 7 * 10**9 + 11 * 50_000_000 + 1_000_000
    assert clocks == sorted(clocks)


def test_player_options_topics_remap_offset_loop(ros, format_bags):
    bag = format_bags['mcap_v9']
    got: list[bytes] = []
    ros.node('remap_probe').create_subscription(
        message_class('geometry_msgs/msg/Twist'), '/robot1/cmd_vel', got.append, 100, raw=True)
    stats = _play(ros, bag, rate=0.0, topics='cmd_vel', remap='/cmd_vel:=/robot1/cmd_vel',
                  start_offset=0.3, loop=False).stats
    # 12 cmd_vel at 1 ms + k*50 ms; the offset keeps those at or after 300 ms
    assert stats.counts == {'/cmd_vel': 6} and len(got) == 6


def test_bad_bags_and_requests_fail_loudly(ros, tmp_path, format_bags):
    bag = format_bags['mcap_v9']
    with pytest.raises(BagTopicError, match='scan not in the bag'):
        PlayerNode(context=ros.context, parameter_overrides=[
            P('bag', value=str(bag)), P('topics', value='odom,scan')])
    with pytest.raises(BagEmptyError, match='requested window'):
        _play(ros, bag, start_offset=100.0)
    store = next(format_bags['sqlite_v7'].glob('*.db3'))
    store.write_bytes(store.read_bytes()[:1000])
    with pytest.raises(BagReadError):
        PlayerNode(context=ros.context, parameter_overrides=[
            P('bag', value=str(format_bags['sqlite_v7']))]).play(ros.executor)


def _ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return env


def _script(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


@pytest.mark.multiprocess
def test_player_process_exits_nonzero_with_a_clear_message(tmp_path):
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(b'\x89MCAP0\r\n' + b'\0' * 40)
    proc = subprocess.run([_script('player'), '--ros-args', '-p', f'bag:={broken}'],
                          env=_ros_env(82), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert f'bag {broken}: cannot be opened' in proc.stderr


@pytest.mark.multiprocess
def test_recorder_stopped_by_sigint_or_sigterm_leaves_a_readable_bag(tmp_path):
    env = _ros_env(81)
    sim = subprocess.Popen([_script('simulator'), '--ros-args', '-p', f'world:={WORLD}'],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    recs = {sig: subprocess.Popen(
        [_script('recorder'), '--ros-args', '-r', f'__node:=rec_{sig.name}',
         '-p', f'output:={tmp_path / sig.name}', '-p', 'topics:=odom'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        time.sleep(6.0)                                  # start-up, discovery, recording
        for sig, proc in recs.items():
            proc.send_signal(sig)
        for sig, proc in recs.items():
            assert proc.wait(timeout=30) == 0, proc.stderr.read()
    finally:
        sim.send_signal(signal.SIGTERM)
        sim.wait(timeout=30)
        for proc in recs.values():
            if proc.poll() is None:
                proc.kill()
    for sig in recs:
        with BagReader(tmp_path / sig.name) as reader:
            info = reader.info()
            assert info.metadata_version == 9 and info.problems == ()
            assert info.topics[0].count > 10
            assert sum(1 for _ in reader.messages(['odom'])) == info.topics[0].count


def test_evaluate_reproduces_the_recorded_closed_loop_and_shows_parameter_changes(recorded):
    for bag in recorded.values():
        same = evaluate_bag(bag, profile('robot'))
        diff = same.command_difference()
        # exact when the recorder saw inputs in the node's order; under load one odometry
        # message may swap sides of a tick (a few mm/s), see REPRODUCTION_TOLERANCE
        assert diff['compared_ticks'] >= 60
        assert diff['max'] < REPRODUCTION_TOLERANCE and diff['rms'] < REPRODUCTION_TOLERANCE / 4
        recorded_ticks = [t for t in same.ticks if t.recorded_mode is not None]
        assert sum(t.mode != t.recorded_mode for t in recorded_ticks) <= 2
        assert same.jumps()['D1a'] == same.recorded_jumps['D1a'] >= 1
    slower = evaluate_bag(recorded['mcap'], profile('robot', v_max=0.2))
    changed = slower.command_difference()
    assert changed['max'] == pytest.approx(0.1, abs=REPRODUCTION_TOLERANCE)   # 0.3 → 0.2
    assert changed['first_divergence']['recomputed_mode'] == 'GO_TO_GOAL'
    later = evaluate_bag(recorded['mcap'], profile('robot', c0=0.4))   # smaller detection
    first_avoid = [k for k, t in enumerate(same.ticks) if t.mode == 'AVOIDING'][0]
    assert later.ticks[first_avoid].mode == 'GO_TO_GOAL'


def _with_unknown_type(tmp_path: Path) -> Path:
    """A bag with cmd_vel and a topic of a type this machine does not have installed."""
    from test.bags.factory import TS, twist_bytes

    from rosbags.rosbag2 import StoragePlugin, Writer
    path = tmp_path / 'unknown'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        cmd = writer.add_connection('/cmd_vel', 'geometry_msgs/msg/Twist', typestore=TS)
        thing = writer.add_connection('/thing', 'acme_msgs/msg/Thing', msgdef='int32 x',
                                      rihs01='RIHS01_' + '0' * 64)
        for i in range(5):
            writer.write(cmd, 1_000_000_000 + i * 10_000_000, twist_bytes(0.1 * i))
            writer.write(thing, 1_000_000_001 + i * 10_000_000, b'\0\1\0\0\7\0\0\0')
    return path


def test_player_skips_unknown_types_or_fails_on_request(ros, tmp_path):
    bag = _with_unknown_type(tmp_path)
    got: list[bytes] = []
    ros.node('skip_probe').create_subscription(
        message_class('geometry_msgs/msg/Twist'), '/cmd_vel', got.append, 100, raw=True)
    player = _play(ros, bag, rate=0.0)
    assert player.stats.counts == {'/cmd_vel': 5} and len(got) == 5
    assert player.stats.skipped == {'/thing': 'acme_msgs/msg/Thing not installed'}
    assert 'skipped /thing' in player.stats.text() and not player.stats.unacked
    with pytest.raises(BagTypeError, match='acme_msgs/msg/Thing'):
        PlayerNode(context=ros.context, parameter_overrides=[
            P('bag', value=str(bag)), P('fail_on_unknown_type', value=True)])
    with pytest.raises(BagTypeError, match='no topic can be played'):
        PlayerNode(context=ros.context, parameter_overrides=[
            P('bag', value=str(bag)), P('topics', value='thing')])


def test_player_waits_for_a_late_subscriber_and_for_acks(ros, format_bags):
    bag = format_bags['mcap_v9']
    player = ros.add(PlayerNode(context=ros.context, parameter_overrides=[
        P('bag', value=str(bag)), P('delay', value=0.0), P('rate', value=0.0),
        P('topics', value='cmd_vel'), P('wait_for_subscribers_s', value=10.0)]))
    got: list[bytes] = []
    late = ros.node('late_probe')
    t0 = time.monotonic()
    # the subscriber appears 1 s after the player started waiting: nothing may be lost
    timer = late.create_timer(1.0, lambda: (timer.cancel(), late.create_subscription(
        message_class('geometry_msgs/msg/Twist'), '/cmd_vel', got.append,
        QoSProfile(depth=100), raw=True)))
    stats = player.play(ros.executor)
    waited = time.monotonic() - t0
    ros.spin_for(0.2)
    assert stats.counts == {'/cmd_vel': 12} and len(got) == 12
    assert not stats.unacked
    assert 0.9 < waited < 10.0
    missing = PlayerNode(context=ros.context, parameter_overrides=[
        P('bag', value=str(bag)), P('topics', value='odom'),
        P('wait_for_subscribers_s', value=0.3)]).wait_for_subscribers(ros.executor)
    assert missing == ['/odom']


@pytest.mark.multiprocess
def test_recorder_killed_with_sigkill_leaves_a_readable_bag(tmp_path):
    """SIGKILL cannot be handled: what was flushed (all but <= flush_period_s) must read."""
    env = _ros_env(83)
    sim = subprocess.Popen([_script('simulator'), '--ros-args', '-p', f'world:={WORLD}'],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    bag = tmp_path / 'killed'
    rec = subprocess.Popen(
        [_script('recorder'), '--ros-args', '-p', f'output:={bag}', '-p', 'topics:=odom',
         '-p', 'flush_period_s:=0.5'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        meta = bag / 'metadata.yaml'
        deadline = time.monotonic() + 30.0            # start-up and discovery
        while time.monotonic() < deadline and not (
                meta.is_file() and 'message_count: 0' not in meta.read_text()):
            time.sleep(0.2)
        time.sleep(3.0)                                # a few seconds of traffic
        rec.kill()
        rec.wait(timeout=30)
        killed_at = time.monotonic()
    finally:
        sim.send_signal(signal.SIGTERM)
        sim.wait(timeout=30)
        if rec.poll() is None:
            rec.kill()
    assert (bag / 'metadata.yaml').is_file()
    with BagReader(bag) as reader:
        info = reader.info()
        times = [m.log_time_ns for m in reader.messages(['odom'])]
    assert any('no MCAP footer' in p for p in info.problems)
    assert len(times) > 20                              # simulator odom runs at >= 20 Hz
    # bounded tail: the last message kept was received < flush_period_s (+ margin) before
    wall_at_kill = time.time() - (time.monotonic() - killed_at)
    assert 0.0 <= wall_at_kill - times[-1] / 1e9 < 1.5
    assert main_cli(['bag-recover', str(bag), '-o', str(tmp_path / 'rec')]) in (0, 1)
    with BagReader(tmp_path / 'rec') as reader:
        assert reader.info().problems == ()
        assert sum(1 for _ in reader.messages(['odom'])) == len(times)
