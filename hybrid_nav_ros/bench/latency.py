"""Suite 5: odom→cmd_vel latency and jitter of the controller node vs a bare rclpy echo node.

Both nodes run their command timer on ROS time (``use_sim_time``), so a driver node makes
every tick happen when it chooses: it publishes ``odom`` and then ``/clock`` advanced by one
control period, and measures the wall time until the node's ``cmd_vel`` arrives. The figure
is therefore message transport + executor dispatch + one control step, without the random
phase of a free-running timer. The driver paces the samples at the control rate in wall
time (20/50/100 Hz).

* The controller is :class:`~..nodes.controller_node.ControllerNode` (robot profile, a goal,
  one obstacle from a ``PoseArray``, watchdogs off so that every tick runs the hybrid).
* The echo node (:class:`EchoNode`) has the same structure with no work: a ROS-time timer
  at the same rate publishing a Twist from the latest odom. latency(controller) /
  latency(echo) is the overhead ratio.
* ``in-process``: driver and node on one SingleThreadedExecutor. ``cross-process``: the node
  runs in a child process (``python -m``), discovery limited to localhost on an own domain.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseArray, Twist
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from ..nodes.controller_node import ControllerNode

LATENCY_DOMAIN_ID = 87
RATES_HZ = (20.0, 50.0, 100.0)
WARMUP_TIMEOUT_S = 30.0
REPLY_TIMEOUT_S = 2.0
GOAL = (5.0, 0.0)
OBSTACLE = (2.5, 0.3)


def controller_overrides(rate: float) -> dict[str, Any]:
    """Controller node parameters for the measurement.

    The bench drives ROS time sample by sample, so the input timeouts and the steady-clock
    watchdog get their largest values (they cannot be switched off): a pause between samples
    must not stop the robot or put a watchdog zero among the replies.
    """
    return {'use_sim_time': True, 'control_rate_hz': rate, 'goal_x': GOAL[0],
            'goal_y': GOAL[1], 'obstacle_source': 'obstacles', 'odom_timeout_s': 5.0,
            'obstacles_timeout_s': 10.0, 'clock_timeout_s': 5.0}


def run_latency(quick: bool) -> tuple[list[dict], str]:
    """Rows of the latency table and a note on how they were measured."""
    rates = RATES_HZ[:1] if quick else RATES_HZ
    samples = 40 if quick else 200
    modes = ('in-process',) if quick else ('in-process', 'cross-process')
    rows = []
    for mode in modes:
        for rate in rates:
            measured = {kind: _measure(mode, kind, rate, samples)
                        for kind in ('controller', 'echo')}
            ctl, echo = measured['controller'], measured['echo']
            rows.append({'mode': mode, 'rate [Hz]': f'{rate:g}', 'samples': len(ctl),
                         'controller median [ms]': float(np.median(ctl)),
                         'controller p99 [ms]': float(np.percentile(ctl, 99)),
                         'controller jitter σ [ms]': float(np.std(ctl)),
                         'echo median [ms]': float(np.median(echo)),
                         'echo jitter σ [ms]': float(np.std(echo)),
                         'ratio (median)': float(np.median(ctl) / np.median(echo))})
            _progress(f'latency {mode} {rate:g} Hz: controller {np.median(ctl):.2f} ms, '
                      f'echo {np.median(echo):.2f} ms')
    note = ('Latency = wall time from publishing odom (followed at once by /clock one '
            'period later) to receiving the node\'s cmd_vel; jitter = standard deviation. '
            f'{samples} samples per cell after a warm-up; Fast DDS; the machine is shared, '
            'so tails include preemption.')
    return rows, note


def _progress(text: str) -> None:
    sys.stderr.write(text + '\n')
    sys.stderr.flush()


def _measure(mode: str, kind: str, rate: float, samples: int) -> np.ndarray:
    """Latencies [ms] of one node kind at one rate, in-process or across processes."""
    cross = mode == 'cross-process'
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST' if cross else 'OFF'
    ctx = Context()
    rclpy.init(context=ctx, domain_id=LATENCY_DOMAIN_ID)
    executor = SingleThreadedExecutor(context=ctx)
    child = None
    nodes = []
    try:
        driver = _Driver(ctx, kind)
        nodes.append(driver)
        if cross:
            child = _spawn(kind, rate)
        else:
            nodes.append(_make_node(kind, rate, ctx))
        for node in nodes:
            executor.add_node(node)
        driver.warm_up(executor, rate)
        return driver.sample(executor, rate, samples)
    finally:
        if child is not None:
            child.terminate()
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=ctx)


def _make_node(kind: str, rate: float, ctx: Context) -> Node:
    if kind == 'echo':
        return EchoNode(rate, context=ctx, namespace='echo',
                        parameter_overrides=[Parameter('use_sim_time', value=True)])
    overrides = [Parameter(k, value=v) for k, v in controller_overrides(rate).items()]
    return ControllerNode(context=ctx, namespace='ctl', parameter_overrides=overrides)


def _spawn(kind: str, rate: float) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(LATENCY_DOMAIN_ID),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if kind == 'echo':
        cmd = [sys.executable, '-m', 'hybrid_nav_ros.bench.latency', '--echo', str(rate)]
    else:
        params = []
        for k, v in controller_overrides(rate).items():
            params += ['-p', f'{k}:={str(v).lower() if isinstance(v, bool) else v}']
        cmd = [sys.executable, '-m', 'hybrid_nav_ros.nodes.controller_node', '--ros-args',
               '-r', '__ns:=/ctl', *params]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


class _Driver(Node):
    """Publishes odom, obstacles and /clock; times the reply on cmd_vel."""

    def __init__(self, ctx: Context, kind: str) -> None:
        super().__init__(f'latency_driver_{kind}', context=ctx)
        ns = 'echo' if kind == 'echo' else 'ctl'
        self._odom_pub = self.create_publisher(Odometry, f'/{ns}/odom', 10)
        self._obstacle_pub = self.create_publisher(PoseArray, f'/{ns}/obstacles', 10)
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.create_subscription(Twist, f'/{ns}/cmd_vel', self._on_cmd, 10)
        self.replies = 0
        self._t_ns = 0
        self._k = 0

    def _on_cmd(self, _msg: Any) -> None:
        self.replies += 1

    def _publish_inputs(self, rate: float) -> None:
        self._k += 1
        self._t_ns += int(round(1e9 / rate))
        stamp = Time(sec=self._t_ns // 1_000_000_000, nanosec=self._t_ns % 1_000_000_000)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, 'odom', 'base_link'
        odom.pose.pose.position.x = 0.001 * (self._k % 500)
        odom.pose.pose.orientation.w = 1.0
        self._odom_pub.publish(odom)
        if self._k % 10 == 1:
            obstacles = PoseArray()
            obstacles.header.stamp, obstacles.header.frame_id = stamp, 'odom'
            pose = Pose()
            pose.position.x, pose.position.y = OBSTACLE
            obstacles.poses = [pose]
            self._obstacle_pub.publish(obstacles)
        self._clock_pub.publish(Clock(clock=stamp))

    def warm_up(self, executor: SingleThreadedExecutor, rate: float) -> None:
        """Tick until replies flow (discovery, first /clock), then a few more."""
        end = time.monotonic() + WARMUP_TIMEOUT_S
        while self.replies < 5:
            if time.monotonic() > end:
                raise RuntimeError('latency bench: no cmd_vel from the node under test')
            self._publish_inputs(rate)
            _spin_for(executor, 1.0 / rate)

    def sample(self, executor: SingleThreadedExecutor, rate: float, samples: int
               ) -> np.ndarray:
        """``samples`` latencies [ms], one per tick, paced at ``rate`` in wall time."""
        out = []
        period = 1.0 / rate
        _spin_for(executor, 0.2)
        next_tick = time.perf_counter()
        while len(out) < samples:
            wait = next_tick - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            next_tick += period
            before = self.replies
            t0 = time.perf_counter()
            self._publish_inputs(rate)
            deadline = t0 + REPLY_TIMEOUT_S
            while self.replies == before and time.perf_counter() < deadline:
                executor.spin_once(timeout_sec=0.0005)
            if self.replies > before:
                out.append((time.perf_counter() - t0) * 1e3)
        return np.asarray(out)


def _spin_for(executor: SingleThreadedExecutor, seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        executor.spin_once(timeout_sec=0.001)


class EchoNode(Node):
    """Bare rclpy reference: a ROS-time timer publishing a Twist from the latest odom."""

    def __init__(self, rate: float, **kwargs: Any) -> None:
        super().__init__('echo', **kwargs)
        self._x = 0.0
        self._pub = self.create_publisher(Twist, 'cmd_vel', 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.create_timer(1.0 / rate, self._on_tick)

    def _on_odom(self, msg: Any) -> None:
        self._x = msg.pose.pose.position.x

    def _on_tick(self) -> None:
        twist = Twist()
        twist.linear.x = self._x
        self._pub.publish(twist)


def echo_main(rate: float) -> int:
    """Child-process entry of the echo node (cross-process measurement)."""
    rclpy.init()
    node = EchoNode(rate, namespace='echo',
                    parameter_overrides=[Parameter('use_sim_time', value=True)])
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    parser = argparse.ArgumentParser(description='echo node for the latency benchmark')
    parser.add_argument('--echo', type=float, required=True, metavar='HZ')
    sys.exit(echo_main(parser.parse_args().echo))
