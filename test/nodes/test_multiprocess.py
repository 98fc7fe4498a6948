"""The three executables as separate processes over DDS close the loop (controller.md §8.10).

Each test uses its own ROS_DOMAIN_ID (50–69) and LOCALHOST discovery. An observer node in the
test process sends the goal, watches ``controller/state`` and ``simulator/collisions``, and
prints the measured control rate and odom→cmd_vel latency (figures, not assertions).

Two robots: one simulator per robot, each in its own namespace. ``/clock`` is global, so only
the first simulator publishes it (``publish_clock:=false`` on the second); both robots'
controllers and sensors follow that one clock, and so does the second simulator: it steps
and stamps its odometry by ``/clock`` (sim.clock_follower), so both robots share one time.
Every process stays up until both robots are done, since the second robot needs the clock.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from test.nodes.conftest import RosHarness

import pytest
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String, UInt32

from hybrid_nav_ros.nodes.fleet import stop_all as stop  # SIGTERM, wait, kill a straggler
from hybrid_nav_ros.nodes.simulator_node import LATCHED
from hybrid_nav_ros.sim.worlds import load_world

#: Up to RUN_WALL_S per run plus start-up and SIGTERM waits, beyond setup.cfg's timeout.
pytestmark = [pytest.mark.multiprocess, pytest.mark.timeout(400)]

BIN = Path(sys.executable).parent
WORLD = 'robot_1_single'
REAL_TIME_FACTOR = 2.0
#: Wall budget per run: 21 s of simulated time at >= 1x plus start-up, on a loaded machine.
RUN_WALL_S = 120.0


def child_env(domain: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def start(executable: str, ns: str, domain: int, *params: str) -> subprocess.Popen:
    """One node process in namespace ``ns`` with ``-p`` parameters."""
    args = [str(BIN / executable), '--ros-args', '-r', f'__ns:={ns}']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=child_env(domain), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)


def robot_processes(ns: str, domain: int, publish_clock: bool) -> list[subprocess.Popen]:
    world = f'world:={WORLD}'
    clock = f'publish_clock:={"true" if publish_clock else "false"}'
    return [
        start('simulator', ns, domain, world, clock, f'real_time_factor:={REAL_TIME_FACTOR}'),
        start('range_sensor', ns, domain, world, 'use_sim_time:=true', 'scan_rate_hz:=20.0'),
        start('controller', ns, domain, 'use_sim_time:=true'),
    ]


@dataclass
class Watch:
    """What the observer saw of one robot."""

    ns: str
    states: list[dict] = field(default_factory=list)
    collisions: int = 0
    odom_wall: dict[float, float] = field(default_factory=dict)    # stamp -> wall receipt
    state_wall: list[float] = field(default_factory=list)
    cmd_wall: list[float] = field(default_factory=list)

    def on_state(self, msg: String) -> None:
        self.state_wall.append(time.monotonic())
        self.states.append(json.loads(msg.data))

    def on_odom(self, msg: Odometry) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.odom_wall[round(stamp, 6)] = time.monotonic()

    @property
    def mode(self) -> str | None:
        return self.states[-1]['mode'] if self.states else None

    @property
    def has_goal(self) -> bool:
        return bool(self.states) and self.states[-1].get('goal') is not None


class Observer:
    """In-test node (own context, same domain) watching the robots and sending goals."""

    def __init__(self, domain: int, namespaces: list[str]) -> None:
        self.ros = RosHarness(domain_id=domain)
        self.node = self.ros.node('observer')
        self.watches = {ns: Watch(ns) for ns in namespaces}
        self.goal_pubs = {}
        for ns, w in self.watches.items():
            self.node.create_subscription(String, f'{ns}/controller/state', w.on_state, 50)
            self.node.create_subscription(
                UInt32, f'{ns}/simulator/collisions',
                lambda m, w=w: setattr(w, 'collisions', m.data), LATCHED)
            self.node.create_subscription(Odometry, f'{ns}/odom', w.on_odom, 50)
            self.node.create_subscription(
                Twist, f'{ns}/cmd_vel', lambda m, w=w: w.cmd_wall.append(time.monotonic()), 50)
            self.goal_pubs[ns] = self.node.create_publisher(PoseStamped, f'{ns}/goal_pose', 5)

    def run_until_done(self, target: tuple[float, float]) -> bool:
        """Send goals until each controller has one; spin until all reached or failed."""
        end = time.monotonic() + RUN_WALL_S
        last_goal = 0.0
        while time.monotonic() < end:
            if all(w.mode in ('REACHED', 'BLOCKED') or w.collisions for w in
                   self.watches.values()):
                return True
            if time.monotonic() - last_goal > 1.0:
                for ns, w in self.watches.items():
                    if not w.has_goal:
                        self.goal_pubs[ns].publish(goal_message(target))
                last_goal = time.monotonic()
            self.ros.executor.spin_once(timeout_sec=0.05)
        return False

    def close(self) -> None:
        self.ros.close()


def goal_message(target: tuple[float, float]) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = 'odom'
    msg.pose.position.x, msg.pose.position.y = target
    msg.pose.orientation.w = 1.0
    return msg


def report(w: Watch) -> str:
    """Control rate (per sim and wall second) and odom→tick latency of one robot.

    The controller ticks at sim time T right after the simulator's step to T, using the odom
    stamped T; its cmd_vel and then ``~/state`` (t = T) follow. So the wall time from
    receiving odom(T) to receiving state(T) bounds the odom→cmd_vel latency from above.
    """
    moving = [s for s in w.states if s['mode'] not in (None, 'IDLE')]
    sim_span = moving[-1]['t'] - moving[0]['t'] if len(moving) > 1 else float('nan')
    wall_span = w.cmd_wall[-1] - w.cmd_wall[0] if len(w.cmd_wall) > 1 else float('nan')
    gaps = [wall - w.odom_wall[round(s['t'], 6)] for s, wall in zip(w.states, w.state_wall)
            if round(s['t'], 6) in w.odom_wall]
    latency = statistics.median(gaps) * 1e3 if gaps else float('nan')
    return (f'{w.ns}: {len(moving) / sim_span:.1f} ticks per sim s, '
            f'{len(w.cmd_wall) / wall_span:.1f} cmd_vel per wall s, odom(T)->state(T) '
            f'latency median {latency:.1f} ms, 90% {_quantile(gaps, 0.9) * 1e3:.1f} ms over '
            f'{len(gaps)} ticks (wall)')


def _quantile(values: list[float], q: float) -> float:
    return sorted(values)[int(q * (len(values) - 1))] if values else float('nan')


def run_robots(domain: int, namespaces: list[str]) -> dict[str, Watch]:
    procs: list[subprocess.Popen] = []
    observer = Observer(domain, namespaces)
    try:
        for k, ns in enumerate(namespaces):
            procs += robot_processes(ns, domain, publish_clock=k == 0)
        done = observer.run_until_done(load_world(WORLD).target)
        for proc in procs:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        assert done, {ns: w.mode for ns, w in observer.watches.items()}
        return observer.watches
    finally:
        stop(procs)
        observer.close()


@pytest.fixture(autouse=True)
def localhost_discovery(monkeypatch) -> None:
    """The observer in this process must discover the children (conftest defaults to OFF)."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def test_three_processes_close_the_loop() -> None:
    watches = run_robots(57, ['/robot1'])
    w = watches['/robot1']
    assert w.mode == 'REACHED' and w.collisions == 0
    final = w.states[-1]
    target = load_world(WORLD).target
    assert abs(final['x'][0] - target[0]) < 0.1 and abs(final['x'][1] - target[1]) < 0.1
    print('\n' + report(w))


def test_two_robots_in_two_namespaces() -> None:
    watches = run_robots(58, ['/robot1', '/robot2'])
    for w in watches.values():
        assert w.mode == 'REACHED' and w.collisions == 0, (w.ns, w.mode)
        print('\n' + report(w))
