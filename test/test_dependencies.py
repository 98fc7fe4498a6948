"""Every third-party module the package and its tests import is a declared dependency.

A module that is only present as someone else's dependency (``ruamel.yaml`` comes with
rosbags) may vanish with that package's next release, so it must be declared or not used.
"""

from __future__ import annotations

import ast
import re
import sys

from test.package_surface import ROOT

#: import name → requirements.txt line (ROS Python packages come with the ros-jazzy wheels).
REQUIREMENT_OF = {
    'numpy': 'numpy', 'yaml': 'pyyaml', 'matplotlib': 'matplotlib', 'rosbags': 'rosbags',
    'numba': 'numba', 'pytest': 'pytest', 'hypothesis': 'hypothesis', 'mcap': 'mcap',
    'shapely': 'shapely', 'networkx': 'networkx', 'pytest_timeout': 'pytest-timeout',
    'rclpy': 'ros-jazzy-rclpy', 'rcl_interfaces': 'ros-jazzy-rclpy',
    'builtin_interfaces': 'ros-jazzy-rclpy', 'rosgraph_msgs': 'ros-jazzy-rclpy',
    'ament_index_python': 'ros-jazzy-rclpy',
    'geometry_msgs': 'ros-jazzy-common-interfaces', 'nav_msgs': 'ros-jazzy-common-interfaces',
    'sensor_msgs': 'ros-jazzy-common-interfaces', 'std_msgs': 'ros-jazzy-common-interfaces',
    'visualization_msgs': 'ros-jazzy-common-interfaces',
    'diagnostic_msgs': 'ros-jazzy-common-interfaces',
}
#: Imported only by the launch files, which run on a Jazzy install (package.xml exec_depend).
LAUNCH_ONLY = {'launch', 'launch_ros'}
OWN = {'hybrid_nav_ros', 'test', 'setuptools'}


def imported_modules() -> dict[str, set[str]]:
    """Top-level module name → files importing it (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in [*ROOT.glob('hybrid_nav_ros/**/*.py'), *ROOT.glob('test/**/*.py'),
                 *ROOT.glob('launch/*.py'), ROOT / 'setup.py']:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                found.setdefault(name.split('.')[0], set()).add(str(path.relative_to(ROOT)))
    return found


def requirements() -> set[str]:
    """Distribution names in requirements.txt (extras and pins stripped)."""
    lines = (ROOT / 'requirements.txt').read_text().splitlines()
    return {re.split(r'[\[=<>~ ]', line.strip())[0].lower() for line in lines
            if line.strip() and not line.startswith('#')}


def test_every_third_party_import_is_declared() -> None:
    declared = requirements()
    undeclared = {}
    for module, files in imported_modules().items():
        if module in sys.stdlib_module_names or module in OWN | LAUNCH_ONLY:
            continue
        if REQUIREMENT_OF.get(module) not in declared:
            undeclared[module] = sorted(files)
    assert undeclared == {}


def test_launch_modules_are_exec_depends() -> None:
    from test.package_surface import exec_depends
    assert LAUNCH_ONLY <= exec_depends()


def test_the_scan_sees_a_known_import() -> None:
    """The scanner works: yaml is imported (bags/reader.py) and pyyaml is required."""
    assert 'hybrid_nav_ros/bags/reader.py' in imported_modules()['yaml']
    assert 'pyyaml' in requirements()
