"""Controller node hardening (issue 11): unused sources unsubscribed, size caps before decoding,
the scan frame, and the steady-clock watchdog under a stopped ``/clock`` (in-process).

Process-level checks (SIGTERM without ``/clock``, a killed ``/clock``, the cmd_vel budget
under hostile inputs over DDS) are in ``test_hardening_multiprocess.py``.
"""

from __future__ import annotations

import math
import time
from test.nodes.test_controller_node import DT, Rig, _speed

import pytest
from geometry_msgs.msg import Pose, PoseArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan

pytestmark = pytest.mark.ros


def test_pose_array_is_not_even_subscribed_with_the_scan_source(ros):
    rig = Rig(ros, source='scan')
    assert rig.probe.count_subscribers('obstacles') == 0
    assert rig.probe.count_subscribers('scan') == 1
    rig = Rig(ros, source='obstacles')
    assert rig.probe.count_subscribers('scan') == 1          # only the first rig's


def test_scan_in_the_wrong_frame_stops(ros):
    rig = Rig(ros, source='scan')
    assert rig.odom(0.0, 0.0, 0.0) is None
    assert rig.scan([math.inf] * 360) is None
    rig.goal(3.0, 0.0)
    assert _speed(rig.tick()) > 0.0
    msg = LaserScan(angle_min=0.0, angle_increment=2 * math.pi / 360, range_min=0.05,
                    range_max=8.0, angle_max=2 * math.pi * 359 / 360, ranges=[math.inf] * 360)
    msg.header.frame_id = 'base_link'
    pipe = rig.ctl.pipeline
    rig.scan_pub.publish(msg)
    assert ros.spin_until(lambda: pipe.scan_failure != '')
    assert "frame 'base_link' is not laser_frame_id 'laser'" in pipe.scan_failure
    assert _speed(rig.tick()) == 0.0


def test_oversized_scan_is_rejected_by_size_before_decoding(ros):
    rig = Rig(ros, source='scan')
    assert rig.odom(0.0, 0.0, 0.0) is None
    assert rig.scan([math.inf] * 360) is None
    rig.goal(3.0, 0.0)
    assert _speed(rig.tick()) > 0.0
    beams = 20_000
    msg = LaserScan(angle_min=0.0, angle_increment=2 * math.pi / beams, range_min=0.05,
                    range_max=8.0, angle_max=2 * math.pi, ranges=[1.0] * beams,
                    intensities=[1.0] * beams)
    msg.header.frame_id = 'laser'
    pipe = rig.ctl.pipeline
    rig.scan_pub.publish(msg)
    assert ros.spin_until(lambda: 'undecoded' in pipe.scan_failure)
    assert 'max_scan_beams = 4096' in pipe.scan_failure
    assert _speed(rig.tick()) == 0.0


def test_oversized_pose_array_is_rejected_by_size_before_decoding(ros):
    rig = Rig(ros)
    rig.start_moving()
    assert _speed(rig.tick()) > 0.0
    msg = PoseArray(poses=[Pose() for _ in range(2_000)])
    msg.header.frame_id = 'odom'
    pipe = rig.ctl.pipeline
    rig.obstacles_pub.publish(msg)
    assert ros.spin_until(lambda: 'undecoded' in pipe.pose_array_failure)
    assert 'max_pose_array_poses = 256' in pipe.pose_array_failure
    assert _speed(rig.tick()) == 0.0
    rig.obstacles([])
    assert _speed(rig.tick()) > 0.0


def test_steady_watchdog_stops_when_the_clock_stops(ros):
    timeout = 0.3
    rig = Rig(ros, [Parameter('clock_timeout_s', value=timeout)])
    rig.start_moving()
    assert _speed(rig.tick()) > 0.0
    last_tick = time.monotonic()                  # /clock now stops: no tick any more
    n = len(rig.cmds)
    assert ros.spin_until(lambda: len(rig.cmds) > n)
    late = time.monotonic() - last_tick
    assert _speed(rig.cmds[-1]) == 0.0
    assert 'no control tick' in rig.ctl.pipeline.last_command.stop_reason
    assert late >= timeout
    print(f'\nsteady watchdog: zero {late:.3f} s after the last tick '
          f'(clock_timeout_s {timeout} + period {DT})')
    assert _speed(rig.tick()) > 0.0               # the clock resumes: ticks resume
