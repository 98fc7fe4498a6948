"""Many robots on one machine: namespaced simulator + range_sensor + controller triples.

``python -m hybrid_nav_ros.nodes.fleet --count 10 --duration 30`` starts ``count`` robots
``/robot1`` … ``/robotN`` in the world (default ``robot_1_single``), each its own simulator
(only the first publishes ``/clock``; every other node follows it with ``use_sim_time``),
sends each controller the world's target, watches every ``cmd_vel`` and ``~/state`` for
``duration`` seconds of wall time once all controllers publish, and prints per robot: the
cmd_vel rate per wall second, the largest wall gap between two cmd_vel receipts, the largest
gap between two control ticks in sim time (the ``t`` of ``~/state``), the final mode and the
collisions. Every process runs in a fresh ``ROS_DOMAIN_ID`` (``--domain``) with LOCALHOST
discovery and is stopped with SIGTERM by pid at the end. Exit 0 when every process was still
alive at the end, 1 otherwise, 2 on bad arguments. A measurement tool, not a test: run it
alone (the figures of the note were taken under ``flock /tmp/dds.lock``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Sequence

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String, UInt32

from ..errors import HybridNavError
from ..sim.worlds import load_world

#: Wall time allowed for every controller to publish its first cmd_vel.
STARTUP_S = 120.0
MODULES = ('simulator_node', 'range_sensor_node', 'controller_node')


@dataclass
class RobotWatch:
    """What the observer saw of one robot."""

    ns: str
    cmd_wall: list[float] = field(default_factory=list)
    ticks: list[tuple[float, float]] = field(default_factory=list)   # (wall receipt, t)
    mode: str | None = None
    has_goal: bool = False
    collisions: int = 0

    def on_state(self, msg: String) -> None:
        state = json.loads(msg.data)
        self.ticks.append((time.monotonic(), state['t']))
        self.mode, self.has_goal = state['mode'], state.get('goal') is not None

    def summary(self, since: float) -> str:
        """One report line over the cmd_vel receipts after wall time ``since``."""
        wall = [w for w in self.cmd_wall if w >= since]
        span = wall[-1] - wall[0] if len(wall) > 1 else math.nan
        gap = max((b - a for a, b in zip(wall, wall[1:])), default=math.nan)
        ticks = [t for w, t in self.ticks if w >= since]
        tick_gap = max((b - a for a, b in zip(ticks, ticks[1:])), default=math.nan)
        return (f'{self.ns:>9}: {len(wall) / span:5.1f} cmd_vel/s (wall), max gap '
                f'{gap:.3f} s (wall), max tick gap {tick_gap:.3f} s (sim), mode {self.mode}, '
                f'collisions {self.collisions}')


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line; bad values exit 2 naming the option."""
    parser = argparse.ArgumentParser(prog='fleet', description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=10, help='robots (1-50)')
    parser.add_argument('--duration', type=float, default=30.0, help='wall seconds (1-600)')
    parser.add_argument('--world', default='robot_1_single', help='world name or path')
    parser.add_argument('--domain', type=int, default=80, help='ROS_DOMAIN_ID (0-101)')
    args = parser.parse_args(argv)
    if not 1 <= args.count <= 50:
        parser.error(f'--count must be in 1..50, got {args.count}')
    if not (math.isfinite(args.duration) and 1.0 <= args.duration <= 600.0):
        parser.error(f'--duration must be in [1, 600] s, got {args.duration}')
    if not 0 <= args.domain <= 101:
        parser.error(f'--domain must be in 0..101, got {args.domain}')
    return args


def start_robot(ns: str, world: str, env: dict[str, str], clock: bool) -> list[subprocess.Popen]:
    """The simulator, range sensor and controller of one robot, each in its own process."""
    params = {'simulator_node': [f'world:={world}', f'publish_clock:={str(clock).lower()}'],
              'range_sensor_node': [f'world:={world}', 'use_sim_time:=true'],
              'controller_node': ['use_sim_time:=true']}
    procs = []
    for module in MODULES:
        cmd = [sys.executable, '-m', f'hybrid_nav_ros.nodes.{module}', '--ros-args',
               '-r', f'__ns:={ns}']
        for p in params[module]:
            cmd += ['-p', p]
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
    return procs


def stop_all(procs: list[subprocess.Popen]) -> None:
    """SIGTERM every child by pid, wait, SIGKILL only one that ignores it."""
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def watch(node: Node, robots: list[RobotWatch]) -> dict[str, object]:
    """Subscriptions of the observer; returns the goal publishers by namespace."""
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    goals = {}
    for robot in robots:
        node.create_subscription(Twist, f'{robot.ns}/cmd_vel',
                                 lambda m, r=robot: r.cmd_wall.append(time.monotonic()), 100)
        node.create_subscription(String, f'{robot.ns}/controller/state', robot.on_state, 100)
        node.create_subscription(UInt32, f'{robot.ns}/simulator/collisions',
                                 lambda m, r=robot: setattr(r, 'collisions', m.data), latched)
        goals[robot.ns] = node.create_publisher(PoseStamped, f'{robot.ns}/goal_pose', 5)
    return goals


def goal_message(target: Sequence[float]) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = 'odom'
    msg.pose.position.x, msg.pose.position.y = float(target[0]), float(target[1])
    msg.pose.orientation.w = 1.0
    return msg


def run(args: argparse.Namespace) -> int:
    """Start the fleet, observe it for ``args.duration`` s, print the report."""
    world = load_world(args.world)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    context = Context()
    rclpy.init(context=context, domain_id=args.domain)
    node = Node('fleet_observer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    robots = [RobotWatch(f'/robot{k + 1}') for k in range(args.count)]
    goals = watch(node, robots)
    procs: list[subprocess.Popen] = []
    try:
        for k, robot in enumerate(robots):
            procs += start_robot(robot.ns, args.world, env, clock=k == 0)
        started = time.monotonic()
        end = started + STARTUP_S
        last_goal = 0.0
        while not all(r.cmd_wall and r.has_goal for r in robots):
            if time.monotonic() > end:
                print('fleet: not every controller started within '
                      f'{STARTUP_S:g} s', file=sys.stderr)
                return 1
            if time.monotonic() - last_goal > 1.0:
                for robot in robots:
                    if not robot.has_goal:
                        goals[robot.ns].publish(goal_message(world.target))
                last_goal = time.monotonic()
            executor.spin_once(timeout_sec=0.05)
        since = time.monotonic()
        print(f'fleet: {args.count} robots up after {since - started:.1f} s; observing '
              f'{args.duration:g} s', flush=True)
        while time.monotonic() < since + args.duration:
            executor.spin_once(timeout_sec=0.05)
        alive = all(p.poll() is None for p in procs)
        for robot in robots:
            print(robot.summary(since))
        print(f'fleet: every process alive at the end: {alive}')
        return 0 if alive else 1
    finally:
        stop_all(procs)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; exit 2 for bad arguments or a bad world."""
    args = parse_args(argv)
    try:
        return run(args)
    except HybridNavError as err:
        print(f'fleet: error: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
