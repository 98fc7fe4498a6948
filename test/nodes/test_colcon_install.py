"""colcon build of the package, then ``ros2 run``-style start of the installed controller.

Builds the package as the README's workspace recipe lays it out (the repository root as
``src/hybrid_nav_ros``: here a copy of the git-tracked files, which is what ``git clone .``
gives, but with their working-tree content) with the venv's colcon in a temporary workspace
(build, install and log folders there; the source tree is not touched), checks that colcon
took it as ``ros.ament_python`` (docs/controller.md §8.1) and installed the launch files and
the RViz config, sources ``install/setup.sh`` with ``AMENT_PREFIX_PATH`` pre-set to the venv,
resolves ``controller`` exactly as ros2run does (:mod:`hybrid_nav_ros.tools.ros2run`) and runs
it with the installed params file in namespace ``/r1``. The test feeds odom, an empty obstacle
list and a goal, sees a moving command on ``/r1/cmd_vel``, sends SIGTERM and receives the zero
Twist (§8.8).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import PoseArray, PoseStamped, Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from test.nodes.conftest import RosHarness

#: colcon build, then a cold start that compiles the kernels: more than the suite's 180 s
#: may pass on a loaded machine
pytestmark = [pytest.mark.multiprocess, pytest.mark.timeout(600)]

SOURCE = Path(__file__).resolve().parents[2]
VENV = Path(sys.executable).parent.parent
DOMAIN = 73
WAIT_S = 60.0
#: Wait for the installed controller's first state [s]: a fresh install compiles its kernels
#: before the node subscribes (about 35 s; over 60 s seen on this 2-core machine when loaded).
COLD_START_S = 300.0


@pytest.fixture(scope='module')
def workspace(tmp_path_factory) -> Path:
    """A colcon workspace with the package built and installed (one build per module)."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    pkg = ws / 'src' / 'hybrid_nav_ros'
    for name in tracked_files():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(SOURCE / name, pkg / name)
    env = dict(os.environ, PATH=f'{VENV / "bin"}:{os.environ["PATH"]}')
    build = subprocess.run(
        [str(VENV / 'bin' / 'colcon'), '--log-base', 'log', 'build', '--base-paths', 'src',
         '--build-base', 'build', '--install-base', 'install'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    return ws


def tracked_files() -> list[str]:
    """The repository's git-tracked files that exist in the working tree."""
    out = subprocess.run(['git', 'ls-files', '-z'], cwd=SOURCE, capture_output=True,
                         check=True, timeout=60).stdout.decode()
    return [name for name in out.split('\0') if name and (SOURCE / name).is_file()]


def sourced_env(ws: Path) -> dict[str, str]:
    """The environment after ``. install/setup.sh`` with AMENT_PREFIX_PATH = the venv first."""
    env = dict(os.environ, AMENT_PREFIX_PATH=str(VENV))
    out = subprocess.run(['sh', '-c', '. ./install/setup.sh && env -0'], cwd=ws, env=env,
                         capture_output=True, timeout=60, check=True).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


def resolve(env: dict[str, str], executable: str) -> str:
    """Path from the ros2run-equivalent lookup, run under ``env``."""
    code = ('from hybrid_nav_ros.tools.ros2run import find_executable; '
            f'print(find_executable("hybrid_nav_ros", "{executable}"))')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_colcon_builds_ament_python_type(workspace: Path) -> None:
    log = (workspace / 'log' / 'latest_build' / 'logger_all.log').read_text()
    assert "with type 'ros.ament_python'" in log
    install = workspace / 'install' / 'hybrid_nav_ros'
    for exe in ('controller', 'simulator', 'range_sensor', 'bringup'):
        assert os.access(install / 'lib' / 'hybrid_nav_ros' / exe, os.X_OK), exe
    assert (install / 'share' / 'hybrid_nav_ros' / 'config' / 'controller_robot.yaml').is_file()
    assert (install / 'share' / 'hybrid_nav_ros' / 'config' / 'worlds' /
            'robot_2_two.yaml').is_file()
    share = install / 'share' / 'hybrid_nav_ros'
    for name in ('sim_loop', 'two_robots', 'turtlebot4'):
        assert (share / 'launch' / f'{name}.launch.py').is_file(), name
    assert (share / 'rviz' / 'hybrid_nav.rviz').is_file()


def test_installed_controller_runs_namespaced_and_stops_with_zero(workspace: Path,
                                                                  monkeypatch) -> None:
    env = sourced_env(workspace)
    install = workspace / 'install' / 'hybrid_nav_ros'
    path = resolve(env, 'controller')
    assert Path(path) == install / 'lib' / 'hybrid_nav_ros' / 'controller'
    params = install / 'share' / 'hybrid_nav_ros' / 'config' / 'controller_robot.yaml'
    env.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    proc = subprocess.Popen(
        [path, '--ros-args', '--params-file', str(params), '-r', '__ns:=/r1',
         '-p', 'obstacle_source:=obstacles'],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    feeder = Feeder()
    try:
        if not feeder.spin_until(lambda: feeder.states, timeout=COLD_START_S):
            proc.kill()
            pytest.fail('no /r1/controller/state; controller log:\n'
                        + proc.communicate(timeout=30)[1].decode()[-2000:])
        assert feeder.spin_until(lambda: feeder.moving()), feeder.states[-1:]
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        feeder.stop_feeding = True
        log = proc.stderr.read().decode()[-2000:]
        assert feeder.spin_until(feeder.stopped, timeout=5.0), (feeder.cmds[-1], log)
        assert proc.returncode == 0, log
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        feeder.close()


class Feeder:
    """Publishes odom at the origin, an empty obstacle list and a goal; records cmd_vel."""

    def __init__(self) -> None:
        self.ros = RosHarness(domain_id=DOMAIN)
        self.node = self.ros.node('feeder')
        self.cmds: list[Twist] = []
        self.states: list[dict] = []
        self.stop_feeding = False
        self.node.create_subscription(Twist, '/r1/cmd_vel', self.cmds.append, 50)
        self.node.create_subscription(
            String, '/r1/controller/state', lambda m: self.states.append(json.loads(m.data)), 50)
        self._odom = self.node.create_publisher(Odometry, '/r1/odom', 10)
        self._obstacles = self.node.create_publisher(PoseArray, '/r1/obstacles', 10)
        self._goal = self.node.create_publisher(PoseStamped, '/r1/goal_pose', 5)
        self.node.create_timer(0.05, self._feed)

    def _feed(self) -> None:
        if self.stop_feeding:
            return
        odom = Odometry()
        odom.header.frame_id, odom.child_frame_id = 'odom', 'base_link'
        odom.pose.pose.orientation.w = 1.0
        self._odom.publish(odom)
        self._obstacles.publish(PoseArray(header=odom.header))
        if not (self.states and self.states[-1].get('goal')):
            goal = PoseStamped()
            goal.header.frame_id = 'odom'
            goal.pose.position.x, goal.pose.orientation.w = 2.0, 1.0
            self._goal.publish(goal)

    def moving(self) -> bool:
        return bool(self.cmds) and self.cmds[-1].linear.x > 0.0

    def stopped(self) -> bool:
        """The last command received is exactly zero."""
        last = self.cmds[-1]
        return (last.linear.x, last.linear.y, last.angular.z) == (0.0, 0.0, 0.0)

    def spin_until(self, predicate, timeout: float = WAIT_S) -> bool:
        return self.ros.spin_until(predicate, timeout)

    def close(self) -> None:
        self.ros.close()
