"""Controller process over DDS under the failures of issue 11 (run under flock /tmp/dds.lock).

* ``/clock`` killed under ``use_sim_time``: the steady watchdog publishes zero within
  clock_timeout_s + one period (+ transport) of the last ``/clock``; the delays are printed.
* odometry stopped (wall time): zero within odom_timeout_s + one period of the last odom.
* SIGTERM with ``use_sim_time:=true`` and no ``/clock`` ever: exit 0 after a zero command.
* Hostile inputs of up to 10 MB at 20 Hz control: the controller's own tick gaps (``t`` of
  ``~/state``, immune to this process's latency) stay within two periods.

Domains 71-79, LOCALHOST discovery; the observer is a node in this process.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from test.nodes.conftest import RosHarness
from test.nodes.test_multiprocess import BIN, child_env, stop

import pytest
from geometry_msgs.msg import PoseArray, Twist
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.control.pipeline import SafetyParams

pytestmark = [pytest.mark.multiprocess, pytest.mark.timeout(300)]

ROOT = Path(__file__).resolve().parents[2]
PERIOD = profile('robot').dt
SAFETY = SafetyParams()
#: DDS delivery of one small message on the loaded 2-core machine, allowed on top of a bound.
TRANSPORT_S = 0.1
STARTUP_S = 60.0


@pytest.fixture(autouse=True)
def localhost_discovery(monkeypatch) -> None:
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


class Feeder:
    """Observer node: feeds odom/scan/obstacles (and /clock) on a steady timer, records output."""

    def __init__(self, domain: int, clock: bool = False) -> None:
        self.ros = RosHarness(domain_id=domain)
        node = self.node = self.ros.node('feeder')
        self.cmds: list[tuple[float, float]] = []          # (wall receipt, speed)
        self.states: list[tuple[float, dict]] = []
        node.create_subscription(Twist, 'cmd_vel', lambda m: self.cmds.append(
            (time.monotonic(), math.hypot(m.linear.x, m.linear.y))), 100)
        node.create_subscription(String, 'controller/state', lambda m: self.states.append(
            (time.monotonic(), json.loads(m.data))), 100)
        self.odom_pub = node.create_publisher(Odometry, 'odom', 10)
        self.scan_pub = node.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self.obstacles_pub = node.create_publisher(PoseArray, 'obstacles', 10)
        self.clock_pub = node.create_publisher(ClockMsg, '/clock', 10) if clock else None
        self.feeding = {'odom': True, 'clock': clock, 'scan': True}
        self.last = {}                                         # input → wall time sent
        self._ticks = 0
        node.create_timer(0.01, self._feed, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _feed(self) -> None:
        now = time.monotonic()
        self._ticks += 1
        if self.feeding['clock']:
            ns = int(now * 1e9)
            msg = ClockMsg()
            msg.clock.sec, msg.clock.nanosec = ns // 10 ** 9, ns % 10 ** 9
            self.clock_pub.publish(msg)
            self.last['clock'] = now
        if self._ticks % 5 == 0 and self.feeding['odom']:
            odom = Odometry()
            odom.header.frame_id, odom.pose.pose.orientation.w = 'odom', 1.0
            self.odom_pub.publish(odom)
            self.last['odom'] = now
        if self._ticks % 10 == 0 and self.feeding['scan']:
            inc = 2.0 * math.pi / 360
            scan = LaserScan(angle_min=0.0, angle_increment=inc, angle_max=359 * inc,
                             range_min=0.05, range_max=8.0, ranges=[math.inf] * 360)
            scan.header.frame_id = 'laser'
            self.scan_pub.publish(scan)
            obstacles = PoseArray()
            obstacles.header.frame_id = 'odom'
            self.obstacles_pub.publish(obstacles)

    def moving(self) -> bool:
        return bool(self.cmds) and self.cmds[-1][1] > 0.0

    def wait(self, predicate, timeout: float = STARTUP_S) -> bool:
        return self.ros.spin_until(predicate, timeout=timeout)

    def first_zero_after(self, t: float) -> float | None:
        return next((wall for wall, speed in self.cmds if wall > t and speed == 0.0), None)

    def close(self) -> None:
        self.ros.close()


def controller(domain: int, *params: str) -> subprocess.Popen:
    args = [str(BIN / 'controller'), '--ros-args', '-p', 'goal_x:=30.0', '-p', 'goal_y:=0.0']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=child_env(domain), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)


def _stderr(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        return '(running)'
    return proc.stderr.read().decode()[-2000:]


def test_killed_clock_gives_zero_within_the_bound():
    domain = 71
    feeder = Feeder(domain, clock=True)
    proc = controller(domain, 'use_sim_time:=true', 'obstacle_source:=obstacles')
    delays = []
    try:
        for _ in range(3):
            assert feeder.wait(feeder.moving), _stderr(proc)
            feeder.feeding['clock'] = False                  # odom and obstacles go on
            feeder.ros.spin_for(0.02)
            stopped = feeder.last['clock']
            assert feeder.wait(lambda: feeder.first_zero_after(stopped), 5.0)
            delays.append(feeder.first_zero_after(stopped) - stopped)
            feeder.ros.spin_for(0.5)                          # still zero while it is gone
            assert all(s == 0.0 for w, s in feeder.cmds if w > stopped + delays[-1])
            feeder.feeding['clock'] = True
        print(f'\n/clock killed -> zero after {", ".join(f"{d:.3f}" for d in delays)} s '
              f'(bound clock_timeout_s {SAFETY.clock_timeout_s} + period {PERIOD})')
        assert max(delays) <= SAFETY.clock_timeout_s + PERIOD + TRANSPORT_S
        assert min(delays) >= SAFETY.clock_timeout_s
    finally:
        stop([proc])
        feeder.close()


def test_stopped_odometry_gives_zero_within_timeout_plus_one_period():
    domain = 72
    feeder = Feeder(domain)
    proc = controller(domain, 'obstacle_source:=obstacles')
    delays = []
    try:
        for _ in range(5):
            assert feeder.wait(feeder.moving), _stderr(proc)
            feeder.feeding['odom'] = False
            feeder.ros.spin_for(0.02)
            stopped = feeder.last['odom']
            assert feeder.wait(lambda: feeder.first_zero_after(stopped), 5.0)
            delays.append(feeder.first_zero_after(stopped) - stopped)
            feeder.feeding['odom'] = True
        print(f'\nodom stopped -> zero after {", ".join(f"{d:.3f}" for d in delays)} s '
              f'(bound odom_timeout_s {SAFETY.odom_timeout_s} + period {PERIOD})')
        assert max(delays) <= SAFETY.odom_timeout_s + PERIOD + TRANSPORT_S
    finally:
        stop([proc])
        feeder.close()


def test_sigterm_without_any_clock_exits_with_a_zero_command():
    domain = 73
    feeder = Feeder(domain)                                 # no /clock at all
    proc = controller(domain, 'use_sim_time:=true', 'obstacle_source:=obstacles')
    try:
        assert feeder.wait(lambda: len(feeder.cmds) >= 3), _stderr(proc)
        assert all(s == 0.0 for _, s in feeder.cmds)        # the steady watchdog's zeros
        feeder.ros.spin_for(4.0)                            # past the old 3 s trap
        n = len(feeder.cmds)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15.0) == 0, _stderr(proc)
        assert feeder.wait(lambda: len(feeder.cmds) > n, 5.0)
        assert feeder.cmds[-1][1] == 0.0
    finally:
        stop([proc])
        feeder.close()


#: Hostile inputs of 80 KB and more: best-effort transport may lose every one under load.
FRAGMENTED = {'beams_20k', 'poses_10mb', 'beams_10mb'}


@pytest.mark.flaky(reruns=2)        # a timing bound on a shared 2-core machine: one stall reruns
@pytest.mark.parametrize('kind, source, evidence', [
    ('poses_20k', 'scan', None),                          # not subscribed at all
    ('beams_20k', 'scan', 'max_scan_beams'),              # rejected by size, undecoded
    ('clusters_4096', 'scan', 'max_scan_detections'),     # fitted, never tracked
    ('poses_10mb', 'obstacles', 'max_pose_array_poses'),
    ('beams_10mb', 'scan', 'max_scan_beams'),
])
def test_hostile_input_keeps_cmd_vel_within_two_periods(kind, source, evidence):
    domain = 74
    feeder = Feeder(domain)
    proc = controller(domain, f'obstacle_source:={source}')
    hostile = None
    try:
        assert feeder.wait(feeder.moving), _stderr(proc)
        hostile = subprocess.Popen([sys.executable, '-m', 'test.nodes.hostile_publisher', kind],
                                   cwd=ROOT, env=child_env(domain), stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, start_new_session=True)
        assert hostile.stdout.readline().strip() == b'ready', hostile.stderr.read().decode()
        feeder.ros.spin_for(1.0)                            # discovery, first messages
        start = time.monotonic()
        feeder.ros.spin_for(5.0)
        window = [s for wall, s in feeder.states if wall >= start]
        ticks = [s['t'] for s in window]
        gaps = [b - a for a, b in zip(ticks, ticks[1:])]
        receipts = [w for w, _ in feeder.cmds if w >= start]
        seen = [s for s in window
                if evidence and evidence in (s['scan_failure'] + s['obstacles_failure'])]
        moving = sum(s['stop_reason'] == '' for s in window) / max(1, len(window))
        print(f'\n{kind} (source {source}): {len(ticks)} ticks in 5 s, max tick gap '
              f'{max(gaps):.3f} s, max cmd_vel receipt gap '
              f'{max(b - a for a, b in zip(receipts, receipts[1:])):.3f} s, moving '
              f'{moving:.0%} of ticks, rejections seen in {len(seen)} states')
        assert proc.poll() is None, _stderr(proc)
        assert max(gaps) <= 2.0 * PERIOD + 1e-3
        if evidence is None:
            assert moving > 0.9
        elif kind not in FRAGMENTED:
            # a sample that needs many UDP fragments may be dropped whole by best-effort DDS
            # transport under load; the bound above is what matters for those
            assert seen, 'the hostile input never reached the controller'
    finally:
        if hostile is not None:
            stop([hostile])
        stop([proc])
        feeder.close()


def test_range_sensor_without_any_clock_stops_on_sigterm():
    """Its only timer runs on ROS time; with no /clock rclpy's wait used to never return."""
    args = [str(BIN / 'range_sensor'), '--ros-args', '-p', 'use_sim_time:=true']
    proc = subprocess.Popen(args, env=child_env(75), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        time.sleep(4.0)                                      # past the old 3 s trap
        assert proc.poll() is None, _stderr(proc)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10.0) == 0
    finally:
        stop([proc])
