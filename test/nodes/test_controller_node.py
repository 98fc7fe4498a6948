"""Controller node: parameters, watchdogs, bad inputs, output types, frames, shutdown.

In-process tests run the node with ``use_sim_time`` and a test-driven ``/clock``
(:class:`SimClock`), so every control tick happens exactly when the test advances time.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path
from test.nodes.conftest import RosHarness, SimClock, sim_time_override

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from hybrid_nav_ros.control.params import profile, robot_model_of
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.errors import ParameterError
from hybrid_nav_ros.nodes.controller_node import ControllerNode
from hybrid_nav_ros.tools.param_files import SHIPPED_PROFILES, file_name, render

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config'
DT = profile('robot').dt
V_MAX = profile('robot').v_max
TB_V_MAX = profile('turtlebot').v_max
UNICYCLE = (Parameter('profile', value='turtlebot'), Parameter('robot_model', value='unicycle'))


class Rig:
    """A controller under test plus a probe node that feeds it and records its output."""

    def __init__(self, ros: RosHarness, overrides=(), cli_args=None, stamped=False,
                 source='obstacles') -> None:
        # the test drives ROS time; a slow setup must not look like a lost /clock
        params = [sim_time_override(), Parameter('obstacle_source', value=source),
                  Parameter('enable_stamped_cmd_vel', value=stamped), *overrides]
        if not any(p.name == 'clock_timeout_s' for p in overrides):
            params.append(Parameter('clock_timeout_s', value=5.0))
        self.ros = ros
        self.ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=params,
                                          cli_args=cli_args))
        probe = self.probe = ros.node('probe')
        self.cmds: list = []
        self.states: list[dict] = []
        probe.create_subscription(TwistStamped if stamped else Twist, 'cmd_vel',
                                  self.cmds.append, 10)
        probe.create_subscription(String, 'controller/state',
                                  lambda m: self.states.append(json.loads(m.data)), 10)
        self.odom_pub = probe.create_publisher(Odometry, 'odom', 10)
        self.goal_pub = probe.create_publisher(PoseStamped, 'goal_pose', 5)
        self.obstacles_pub = probe.create_publisher(PoseArray, 'obstacles', 10)
        self.scan_pub = probe.create_publisher(LaserScan, 'scan', qos_profile_sensor_data)
        self.clock = SimClock(ros)
        self.clock.watch(self.ctl)
        self.clock.set(self.clock.now_s)
        self.inputs: list[tuple[str, object]] = []
        self._spy('on_odom')
        self._spy('on_scan')

    def _spy(self, method: str) -> None:
        """Record what the pipeline answered to each input (None = accepted)."""
        real = getattr(self.ctl.pipeline, method)

        def wrapper(*args, **kwargs):
            reason = real(*args, **kwargs)
            self.inputs.append((method, reason))
            return reason
        setattr(self.ctl.pipeline, method, wrapper)

    def _deliver(self, publish, predicate) -> None:
        publish()
        assert self.ros.spin_until(predicate), 'message not delivered'

    def odom(self, x: float, y: float, yaw: float) -> object:
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = \
            math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        n = len(self.inputs)
        self._deliver(lambda: self.odom_pub.publish(msg), lambda: len(self.inputs) > n)
        return self.inputs[-1][1]

    def scan(self, ranges, angle_max=None) -> object:
        inc = 2.0 * math.pi / 360
        msg = LaserScan(angle_min=0.0, angle_increment=inc, range_min=0.05, range_max=8.0,
                        angle_max=359 * inc if angle_max is None else angle_max,
                        ranges=[float(r) for r in ranges])
        msg.header.frame_id = 'laser'
        n = len(self.inputs)
        self._deliver(lambda: self.scan_pub.publish(msg), lambda: len(self.inputs) > n)
        return self.inputs[-1][1]

    def obstacles(self, centres, frame='odom') -> None:
        msg = PoseArray(poses=[Pose() for _ in centres])
        msg.header.frame_id = frame
        for pose, (x, y) in zip(msg.poses, centres):
            pose.position.x, pose.position.y = float(x), float(y)
        pipe = self.ctl.pipeline
        before = pipe.pose_array
        self._deliver(lambda: self.obstacles_pub.publish(msg),
                      lambda: pipe.pose_array is not before)

    def goal(self, x: float, y: float, frame='odom') -> None:
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = x, y
        self.goal_pub.publish(msg)
        self.ros.spin_until(lambda: self.ctl.pipeline.goal == (x, y), timeout=1.0)

    def tick(self):
        """Advance the sim clock by one control period and return the command it produced."""
        n = len(self.cmds)
        self.clock.advance(DT)
        assert self.ros.spin_until(lambda: len(self.cmds) > n), 'no command after a tick'
        return self.cmds[-1]

    def start_moving(self) -> None:
        """Fresh odom at the origin, empty obstacle list, goal (3, 0)."""
        assert self.odom(0.0, 0.0, 0.0) is None
        self.obstacles([])
        self.goal(3.0, 0.0)


def _speed(cmd) -> float:
    twist = cmd.twist if isinstance(cmd, TwistStamped) else cmd
    return math.hypot(twist.linear.x, twist.linear.y)


def _set(rig: Rig, name: str, value):
    (result,) = rig.ctl.set_parameters([Parameter(name, value=value)])
    return result


# -- motion, frames, output types -----------------------------------------------------------
@pytest.mark.ros
def test_moves_toward_goal_and_reports_state(ros):
    rig = Rig(ros)
    rig.start_moving()
    cmd = rig.tick()
    assert cmd.linear.x == pytest.approx(V_MAX) and cmd.linear.y == pytest.approx(0.0)
    assert cmd.angular.z == 0.0
    assert ros.spin_until(lambda: rig.states and rig.states[-1]['mode'] == 'GO_TO_GOAL')
    assert rig.states[-1]['goal'] == [3.0, 0.0] and rig.states[-1]['q'] == 1


@pytest.mark.ros
def test_body_frame_rotation_yawed_90_degrees(ros):
    rig = Rig(ros)
    rig.start_moving()
    rig.odom(0.0, 0.0, math.pi / 2)
    cmd = rig.tick()
    assert cmd.linear.x == pytest.approx(0.0, abs=1e-9)
    assert cmd.linear.y == pytest.approx(-V_MAX)


@pytest.mark.ros
def test_twist_stamped_mode(ros):
    rig = Rig(ros, stamped=True)
    rig.start_moving()
    cmd = rig.tick()
    assert isinstance(cmd, TwistStamped) and cmd.header.frame_id == 'base_link'
    stamp = cmd.header.stamp.sec + cmd.header.stamp.nanosec * 1e-9
    assert stamp == pytest.approx(rig.clock.now_s, abs=1e-6)
    assert cmd.twist.linear.x == pytest.approx(V_MAX)


@pytest.mark.ros
def test_goal_in_wrong_frame_rejected(ros):
    rig = Rig(ros)
    rig.odom(0.0, 0.0, 0.0)
    rig.obstacles([])
    rig.goal(3.0, 0.0, frame='map')
    assert rig.ctl.pipeline.goal is None
    assert _speed(rig.tick()) == 0.0


@pytest.mark.ros
def test_obstacles_in_wrong_frame_rejected(ros):
    rig = Rig(ros)
    rig.start_moving()
    msg = PoseArray(poses=[Pose()])
    msg.header.frame_id = 'map'
    rig.obstacles_pub.publish(msg)
    ros.spin_for(0.2)
    assert len(rig.ctl.pipeline.pose_array.value) == 0


# -- watchdogs and bad inputs ---------------------------------------------------------------
@pytest.mark.ros
def test_stale_odom_stops_within_one_period_and_resumes(ros):
    timeout = 0.3
    rig = Rig(ros, [Parameter('odom_timeout_s', value=timeout),
                    Parameter('obstacles_timeout_s', value=10.0)])
    rig.start_moving()
    t_odom = rig.ctl.pipeline.pose.t
    samples = []
    for _ in range(int(2 * timeout / DT)):
        speed = _speed(rig.tick())
        samples.append((rig.clock.now_s, speed))
    assert all(s > 0.0 for t, s in samples if t < t_odom + timeout - DT / 2)
    assert all(s == 0.0 for t, s in samples if t >= t_odom + timeout + DT)
    assert rig.ctl.pipeline.last_command.stop_reason.startswith('odometry stale')
    rig.odom(0.0, 0.0, 0.0)
    assert _speed(rig.tick()) > 0.0


@pytest.mark.ros
def test_nan_pose_never_moves_and_last_good_pose_is_kept(ros):
    rig = Rig(ros)
    rig.obstacles([])
    rig.goal(3.0, 0.0)
    assert 'finite' in rig.odom(math.nan, 0.0, 0.0)
    assert _speed(rig.tick()) == 0.0
    assert rig.odom(1.0, 0.0, 0.0) is None
    assert 'finite' in rig.odom(0.0, math.inf, 0.0)
    assert rig.ctl.pipeline.pose.value == (1.0, 0.0, 0.0)


@pytest.mark.ros
def test_bad_scans_never_crash_and_never_move(ros):
    rig = Rig(ros, source='scan')
    rig.goal(3.0, 0.0)
    rig.odom(0.0, 0.0, 0.0)
    free = np.full(360, math.inf)
    assert rig.scan(free) is None
    assert _speed(rig.tick()) > 0.0
    for ranges, angle_max, needle in [(np.full(360, math.nan), None, 'sensor failure'),
                                      ([], None, 'rays do not fit'),        # truncated
                                      (free[:10], None, 'rays do not fit'),
                                      ([], 0.0, 'empty scan')]:             # consistent, empty
        rig.odom(0.0, 0.0, 0.0)
        assert needle in rig.scan(ranges, angle_max)
        assert _speed(rig.tick()) == 0.0
        assert needle in rig.ctl.pipeline.last_command.stop_reason
    rig.odom(0.0, 0.0, 0.0)
    assert rig.scan(free) is None
    assert _speed(rig.tick()) > 0.0


@pytest.mark.ros
def test_scan_obstacle_drives_avoidance_and_markers(ros):
    rig = Rig(ros, source='scan')
    markers: list[MarkerArray] = []
    rig.probe.create_subscription(MarkerArray, 'controller/markers', markers.append, 10)
    assert ros.spin_until(lambda: rig.ctl._marker_pub.get_subscription_count() > 0)
    rig.goal(3.0, 0.0)
    rig.odom(0.0, 0.0, 0.0)
    ranges = np.full(360, math.inf)
    inc = 2.0 * math.pi / 360
    for k in range(360):         # a disk of radius b_o at (1.0, 0.1): exact ray hits
        d = np.array([math.cos(k * inc), math.sin(k * inc)])
        m = np.array([1.0, 0.1])
        disc = (m @ d) ** 2 - (m @ m - 0.5 ** 2)
        if disc >= 0.0 and m @ d > 0.0:
            ranges[k] = m @ d - math.sqrt(disc)
    assert rig.scan(ranges) is None
    rig.tick()
    assert rig.ctl.pipeline.last_command.mode in ('AVOIDING', 'ESCAPE')
    assert ros.spin_until(lambda: markers)
    assert {m.ns for m in markers[-1].markers} == {'target', 'detection', 'velocity', 'ell',
                                                   'wedge', 'obstacles'}
    assert all(m.header.frame_id == 'odom' for m in markers[-1].markers)


@pytest.mark.ros
def test_diagnostics_report_rate_ages_and_rejections(ros):
    rig = Rig(ros)
    diags: list[DiagnosticArray] = []
    rig.probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    rig.start_moving()
    assert not _set(rig, 'lam', 0.5).successful
    for _ in range(int(2.0 / DT)):
        rig.tick()
    assert ros.spin_until(lambda: diags)
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert float(values['control_rate_hz']) == pytest.approx(1.0 / DT, rel=0.15)
    assert values['mode'] == 'STOPPED' and "'lam'" in values['last_rejected_parameter_update']
    assert float(values['odom_age_s']) > 0.5 and values['scan_age_s'] == 'never'


# -- parameters -----------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.parametrize('name, value, needle', [
    ('lam', 0.25, 'needs 0 < lambda < mu - 1'),          # cross-field: h = mu - lam > 1
    ('mu', 1.05, 'needs 0 < lambda < mu - 1'),
    ('v_max', 1.0, 'c_min > v_max*dt'),
    ('v_max', -0.1, "'v_max': must lie in (0, inf)"),
    ('beta', 1.0, "'beta': must lie in (0, 1)"),
    ('scan.track_gain', 0.0, "'scan.track_gain'"),
    ('obstacle_source', 'both', 'read-only'),
    # safety cannot be switched off at run time (issue 11), absurd perception values neither
    ('odom_timeout_s', 0.0, "'odom_timeout_s': must lie in (0, 5]"),
    ('scan_timeout_s', 0.0, "'scan_timeout_s': must lie in (0, 5]"),
    ('obstacles_timeout_s', 0.0, "'obstacles_timeout_s': must lie in (0, 10]"),
    ('clock_timeout_s', 1e6, 'clock_timeout_s out of range'),   # ROS range text
    ('min_valid_fraction', 0.0, "'min_valid_fraction'"),
    ('max_scan_beams', 2 ** 62, 'max_scan_beams out of range'),
    ('max_pose_array_poses', 0, 'max_pose_array_poses out of range'),
    ('scan.min_cluster_points', 2 ** 62, 'scan.min_cluster_points out of range'),
    ('laser_frame_id', 'laser', 'read-only'),
    ('c0', 0.1, 'read-only'),
    ('control_rate_hz', 50.0, 'read-only'),
    ('enable_stamped_cmd_vel', True, 'read-only'),
])
def test_invalid_updates_rejected_with_reason_and_nothing_changes(ros, name, value, needle):
    rig = Rig(ros)
    rig.start_moving()
    before = rig.ctl.get_parameter(name).value
    params_before = rig.ctl.pipeline.params
    result = _set(rig, name, value)
    assert not result.successful and needle in result.reason
    assert rig.ctl.get_parameter(name).value == before
    assert _speed(rig.tick()) == pytest.approx(V_MAX)
    assert rig.ctl.pipeline.params == params_before


@pytest.mark.ros
def test_live_v_max_change_through_parameter_service_changes_command(ros):
    rig = Rig(ros)
    rig.start_moving()
    assert _speed(rig.tick()) == pytest.approx(V_MAX)
    client = AsyncParameterClient(rig.probe, 'controller')
    assert ros.spin_until(lambda: client.services_are_ready())
    future = client.set_parameters([Parameter('v_max', value=0.2)])
    assert ros.spin_until(future.done)
    assert future.result().results[0].successful
    assert _speed(rig.tick()) == pytest.approx(0.2)


@pytest.mark.ros
def test_integer_for_double_accepted_live(ros):
    rig = Rig(ros)
    assert _set(rig, 'k', 2).successful
    assert rig.ctl.get_parameter('k').type_ == Parameter.Type.DOUBLE
    rig.start_moving()
    rig.tick()
    assert rig.ctl.pipeline.params.k == 2.0


@pytest.mark.ros
@pytest.mark.parametrize('name', SHIPPED_PROFILES)
def test_shipped_params_file_loads_in_a_namespace(ros, name):
    args = ['--ros-args', '--params-file', str(CONFIG / file_name(name)), '-r', '__ns:=/r1']
    rig = Rig(ros, cli_args=args)
    assert rig.ctl.get_namespace() == '/r1'
    assert rig.ctl.pipeline.params == profile(name)
    assert rig.ctl.get_parameter('profile').value == name
    unicycle = robot_model_of(name) == 'unicycle'
    assert rig.ctl.pipeline.robot == (UnicycleParams() if unicycle else None)


@pytest.mark.ros
def test_params_file_overrides_profile_and_bad_file_fails_clearly(ros, tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text("/**/controller:\n  ros__parameters:\n    profile: 'paper'\n    k: 2\n"
                    '    scan:\n      min_cluster_points: 4\n')
    rig = Rig(ros, cli_args=['--ros-args', '--params-file', str(good)])
    assert rig.ctl.pipeline.params == profile('paper', k=2.0)
    assert rig.ctl.pipeline.scan_params.min_cluster_points == 4
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/controller:\n  ros__parameters:\n    c0: 0.1\n')
    with pytest.raises(ParameterError, match="'c0'.*sqrt"):
        ControllerNode(context=ros.context, cli_args=['--ros-args', '--params-file', str(bad)])


@pytest.mark.ros
def test_initial_goal_parameters(ros):
    rig = Rig(ros, [Parameter('goal_x', value=2.0), Parameter('goal_y', value=1.0)])
    assert rig.ctl.pipeline.goal == (2.0, 1.0)


# -- generated parameter files --------------------------------------------------------------
@pytest.mark.parametrize('name', SHIPPED_PROFILES)
def test_committed_param_files_equal_generated(name):
    assert (CONFIG / file_name(name)).read_text() == render(name), \
        'regenerate: python -m hybrid_nav_ros.tools.param_files config/'


@pytest.mark.ros
@pytest.mark.parametrize('name', ['robot', 'turtlebot'])
def test_param_file_keys_match_declared_parameters(ros, name):
    node = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('robot_model', value=robot_model_of(name))]))
    data = yaml.safe_load(render(name))['/**/controller']['ros__parameters']
    sections = ('scan', 'unicycle', 'carrot', 'progress', 'recovery', 'gate', 'moving')
    keys = {f'{section}.{k}' for section in sections
            for k in data.pop(section, {})} | set(data)
    declared = set(node.list_parameters([], 0).names) - {
        'use_sim_time', 'start_type_description_service', 'goal_x', 'goal_y'}
    # qos_overrides.<resolved topic>.* depend on the namespace: not in the files
    assert keys == {n for n in declared if not n.startswith('qos_overrides.')}
    assert all(isinstance(v, float) for k, v in data.items()
               if node.get_parameter(k).type_ == Parameter.Type.DOUBLE)


# -- unicycle robot model (controller.md §7) ------------------------------------------------------
def _only_v_and_omega(cmd: Twist) -> bool:
    return (cmd.linear.y, cmd.linear.z, cmd.angular.x, cmd.angular.y) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.ros
def test_unicycle_publishes_linear_x_and_angular_z_within_limits(ros):
    rig = Rig(ros, UNICYCLE)
    robot = rig.ctl.pipeline.robot
    assert isinstance(robot, UnicycleParams) and robot.mapping == 'lookahead'
    rig.start_moving()
    ahead = rig.tick()
    assert _only_v_and_omega(ahead)
    assert ahead.linear.x == pytest.approx(TB_V_MAX) and ahead.angular.z == pytest.approx(0.0)
    for yaw in (math.pi / 2, math.pi, -2.0):
        rig.odom(0.0, 0.0, yaw)
        cmd = rig.tick()
        assert _only_v_and_omega(cmd) and cmd.angular.z != 0.0
        assert abs(cmd.linear.x) <= robot.v_max and abs(cmd.angular.z) <= robot.omega_max
        state = rig.ctl.pipeline.state_dict(rig.clock.now_s)
        assert state['twist'] == [cmd.linear.x, cmd.angular.z]


@pytest.mark.ros
def test_unicycle_live_limit_change_and_read_only_structure(ros):
    rig = Rig(ros, UNICYCLE)
    rig.start_moving()
    assert rig.tick().linear.x == pytest.approx(TB_V_MAX)
    assert _set(rig, 'unicycle.v_max', 0.1).successful
    assert rig.tick().linear.x == pytest.approx(0.1)
    for name, value, needle in [('unicycle.mapping', 'heading', 'read-only'),
                                ('unicycle.lookahead_m', 0.3, 'read-only'),
                                ('robot_model', 'holonomic', 'read-only'),
                                ('unicycle.omega_max', -1.0, "'unicycle.omega_max'")]:
        result = _set(rig, name, value)
        assert not result.successful and needle in result.reason
    assert rig.ctl.pipeline.robot.omega_max == UnicycleParams().omega_max


@pytest.mark.ros
def test_heading_mapping_node_turns_before_driving(ros):
    rig = Rig(ros, [*UNICYCLE, Parameter('unicycle.mapping', value='heading')])
    rig.start_moving()
    rig.odom(0.0, 0.0, math.pi)                    # facing away from the goal
    cmd = rig.tick()
    assert _only_v_and_omega(cmd)
    assert cmd.linear.x == pytest.approx(0.0, abs=1e-9) and abs(cmd.angular.z) > 1.0


@pytest.mark.ros
def test_bad_robot_model_and_infeasible_lookahead_fail_clearly(ros):
    with pytest.raises(ParameterError, match="'robot_model'.*choose one of"):
        ControllerNode(context=ros.context,
                       parameter_overrides=[Parameter('robot_model', value='dubins')])
    with pytest.raises(ParameterError, match="'c0'.*look-ahead"):
        ControllerNode(context=ros.context, parameter_overrides=[
            *UNICYCLE, Parameter('c0', value=0.25), Parameter('unicycle.lookahead_m', value=0.3)])


@pytest.mark.ros
def test_publish_stop_returns_once_the_zero_command_is_acknowledged(ros):
    rig = Rig(ros)
    rig.start_moving()
    assert _speed(rig.tick()) > 0.0
    n = len(rig.cmds)
    assert rig.ctl.publish_stop() is True          # the probe's reliable reader acked it
    assert ros.spin_until(lambda: len(rig.cmds) > n)
    assert _speed(rig.cmds[-1]) == 0.0 and rig.cmds[-1].angular.z == 0.0


# -- process level: zero twist on SIGTERM ---------------------------------------------------
@pytest.mark.multiprocess
def test_sigterm_publishes_a_final_zero_twist(monkeypatch):
    domain = 43
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    cmd = [sys.executable, '-m', 'hybrid_nav_ros.nodes.controller_node', '--ros-args',
           '-p', 'obstacle_source:=obstacles', '-p', 'goal_x:=3.0', '-p', 'goal_y:=0.0',
           '-p', 'odom_timeout_s:=5.0', '-p', 'obstacles_timeout_s:=10.0']
    proc = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    ros = RosHarness(domain_id=domain)
    try:
        probe = ros.node('listener')
        speeds: list[float] = []
        probe.create_subscription(Twist, 'cmd_vel', lambda m: speeds.append(_speed(m)), 10)
        odom_pub = probe.create_publisher(Odometry, 'odom', 10)
        obstacles_pub = probe.create_publisher(PoseArray, 'obstacles', 10)

        def feed_until_moving() -> bool:
            odom = Odometry()
            odom.header.frame_id, odom.pose.pose.orientation.w = 'odom', 1.0
            odom_pub.publish(odom)
            obstacles = PoseArray()
            obstacles.header.frame_id = 'odom'
            obstacles_pub.publish(obstacles)
            ros.spin_for(0.1)
            return bool(speeds) and speeds[-1] > 0.0
        assert ros.spin_until(feed_until_moving, timeout=30.0), proc.stderr.read1().decode()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20.0) == 0
        assert ros.spin_until(lambda: speeds[-1] == 0.0, timeout=5.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        ros.close()


# -- nothing executes the commands; QoS overrides (issue 13) ------------------------------------
def _logged(capfd, needle: str) -> int:
    """How often the node's log output (stderr, throttling applied) contained ``needle``."""
    return capfd.readouterr().err.count(needle)


#: Domain of the one controller test that needs discovery between two participants.
MISMATCH_DOMAIN = 70


@pytest.mark.multiprocess
def test_twist_publisher_facing_a_twist_stamped_base_warns_naming_the_setting(
        monkeypatch, capfd):
    """A real mismatch: the base subscribes TwistStamped in another participant (one
    participant cannot hold both types of one topic), discovered over localhost DDS."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ros, base = RosHarness(MISMATCH_DOMAIN), RosHarness(MISMATCH_DOMAIN)
    try:
        rig = Rig(ros, overrides=[Parameter('no_subscriber_timeout_s', value=0.2)])
        (twist_sub,) = [s for s in rig.probe.subscriptions if s.topic_name == '/cmd_vel']
        rig.probe.destroy_subscription(twist_sub)
        base.node('base').create_subscription(TwistStamped, 'cmd_vel', lambda m: None, 10)
        assert ros.spin_until(lambda: [i.topic_type for i in rig.ctl.
                                       get_subscriptions_info_by_topic('/cmd_vel')]
                              == ['geometry_msgs/msg/TwistStamped'])
        assert rig.ctl._cmd_pub.get_subscription_count() == 0            # DDS matched nothing
        rig.start_moving()
        for _ in range(8):                                       # 0.4 s of commanded motion
            rig.odom(0.0, 0.0, 0.0)
            rig.clock.advance(DT)
        err = capfd.readouterr().err
        assert err.count('matched no subscriber') == 1          # throttled: once per 5 s
        (line,) = [w for w in err.splitlines() if 'matched no subscriber' in w]
        assert 'geometry_msgs/msg/TwistStamped' in line and 'enable_stamped_cmd_vel:=true' in line
    finally:
        ros.close()
        base.close()


@pytest.mark.ros
def test_matched_base_whose_odometry_never_moves_warns(ros, capfd):
    rig = Rig(ros, overrides=[Parameter('stall_timeout_s', value=0.5)])
    rig.start_moving()
    for _ in range(round(0.4 / DT)):
        rig.odom(0.0, 0.0, 0.0)                               # the base does not move
        assert _speed(rig.tick()) > 0.0
    assert _logged(capfd, 'odometry has not moved') == 0     # not yet 0.5 s
    for _ in range(round(0.3 / DT)):
        rig.odom(0.0, 0.0, 0.0)
        rig.tick()
    err = capfd.readouterr().err
    assert err.count('odometry has not moved') == 1          # throttled: once per 5 s
    assert err.count('matched no subscriber') == 0           # the probe takes the Twist


@pytest.mark.ros
def test_moving_robot_gives_no_watch_warning(ros, capfd):
    rig = Rig(ros, overrides=[Parameter('stall_timeout_s', value=0.2)])
    rig.start_moving()
    x = 0.0
    for _ in range(10):
        x += _speed(rig.tick()) * DT
        rig.odom(x, 0.0, 0.0)
    err = capfd.readouterr().err
    assert err.count('has not moved') == err.count('no subscriber') == 0


def _best_effort_odometry(rig: Rig):
    """A best-effort odometry publisher (Nav2's / a TurtleBot's odom can be) replaces the
    probe's reliable one."""
    rig.probe.destroy_publisher(rig.odom_pub)
    rig.odom_pub = rig.probe.create_publisher(Odometry, 'odom', qos_profile_sensor_data)
    return rig.odom_pub


@pytest.mark.ros
def test_qos_override_lets_a_best_effort_odometry_source_drive_the_controller(ros):
    name = 'qos_overrides./odom.subscription.reliability'
    rig = Rig(ros, overrides=[Parameter(name, value='best_effort')])
    assert rig.ctl.get_parameter(name).value == 'best_effort'
    assert rig.ctl.describe_parameters([name])[0].read_only
    # the rig's source is the PoseArray: only the topics the node uses are declared
    for topic, side in (('/cmd_vel', 'publisher'), ('/obstacles', 'subscription'),
                        ('/controller/state', 'publisher')):
        for policy in ('history', 'depth', 'reliability'):
            assert rig.ctl.has_parameter(f'qos_overrides.{topic}.{side}.{policy}')
    pub = _best_effort_odometry(rig)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
    (info,) = [i for i in rig.probe.get_subscriptions_info_by_topic('/odom')
               if i.node_name == 'controller']
    assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    rig.start_moving()
    assert _speed(rig.tick()) == pytest.approx(V_MAX)


@pytest.mark.ros
def test_without_the_override_a_best_effort_odometry_source_is_not_heard(ros):
    rig = Rig(ros)
    assert rig.ctl.get_parameter('qos_overrides./odom.subscription.reliability').value == \
        'reliable'
    pub = _best_effort_odometry(rig)
    ros.spin_for(0.3)
    assert pub.get_subscription_count() == 0                  # reliable reader: no match
