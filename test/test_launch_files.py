"""Static checks of launch/*.launch.py and rviz/hybrid_nav.rviz (``launch`` is not installable).

Each launch file is parsed with :mod:`ast` (never imported). For every ``Node(...)`` call of
this package the executable must be a console script, every parameter name (dict keys and
the entries of the params files it loads) one the node declares, every remapped topic one the
node uses; other packages' nodes (rviz2) must be exec_depends; every file a launch file takes
from the package share (``PathJoinSubstitution([share, 'config', ...])``) must exist and be
installed by setup.py. The checker is itself tested on broken copies of a launch file.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

from test import package_surface as surface

LAUNCH_FILES = sorted((surface.ROOT / 'launch').glob('*.launch.py'))
RVIZ = surface.ROOT / 'rviz' / 'hybrid_nav.rviz'


@dataclass
class NodeCall:
    """What a ``Node(...)`` call in a launch file asks for."""

    line: int
    package: str | None
    executable: str | None
    parameter_names: set[str] = field(default_factory=set)
    params_files: list[str] = field(default_factory=list)
    remapped: list[str] = field(default_factory=list)


class LaunchSource:
    """One parsed launch file: its Node calls and the share paths it names."""

    def __init__(self, text: str) -> None:
        self.tree = ast.parse(text)
        self._assigned = {t.id: n.value for n in ast.walk(self.tree) if isinstance(n, ast.Assign)
                          for t in n.targets if isinstance(t, ast.Name)}
        self._defaults = {}
        for call in self._calls('DeclareLaunchArgument'):
            default = _keyword(call, 'default_value')
            if call.args and default is not None:
                self._defaults[call.args[0].value] = default

    def _calls(self, name: str) -> list[ast.Call]:
        return [n for n in ast.walk(self.tree) if isinstance(n, ast.Call)
                and (getattr(n.func, 'id', None) == name or getattr(n.func, 'attr', None) == name)]

    def _resolve(self, node: ast.AST) -> ast.AST:
        """Follow a variable to its assignment (module or function scope)."""
        while isinstance(node, ast.Name) and node.id in self._assigned:
            node = self._assigned[node.id]
        return node

    def share_path(self, node: ast.AST) -> str | None:
        """The package-relative path of a PathJoinSubstitution (through LaunchConfiguration)."""
        node = self._resolve(node)
        if not isinstance(node, ast.Call):
            return None
        name = getattr(node.func, 'id', None)
        if name == 'LaunchConfiguration' and node.args:
            default = self._defaults.get(node.args[0].value)
            return None if default is None else self.share_path(default)
        if name == 'PathJoinSubstitution' and node.args:
            parts = self._resolve(node.args[0])
            return '/'.join(e.value for e in parts.elts
                            if isinstance(e, ast.Constant) and isinstance(e.value, str))
        return None

    def share_paths(self) -> list[str]:
        """Every package-relative path any PathJoinSubstitution names."""
        return [p for p in (self.share_path(c) for c in self._calls('PathJoinSubstitution'))
                if p]

    def nodes(self) -> list[NodeCall]:
        """Every ``Node(...)`` call."""
        return [self._node(call) for call in self._calls('Node')]

    def _node(self, call: ast.Call) -> NodeCall:
        out = NodeCall(call.lineno, _constant(self._resolve(_keyword(call, 'package'))),
                       _constant(self._resolve(_keyword(call, 'executable'))))
        parameters = self._resolve(_keyword(call, 'parameters') or ast.List(elts=[]))
        for item in getattr(parameters, 'elts', []):
            item = self._resolve(item)
            if isinstance(item, ast.Dict):
                out.parameter_names |= {k.value for k in item.keys if isinstance(k, ast.Constant)}
            else:
                out.params_files.append(self.share_path(item))
        remappings = self._resolve(_keyword(call, 'remappings') or ast.List(elts=[]))
        out.remapped = [_constant(pair.elts[0]) for pair in getattr(remappings, 'elts', [])]
        return out


def _keyword(call: ast.Call, name: str) -> ast.AST | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def _constant(node: ast.AST | None):
    return node.value if isinstance(node, ast.Constant) else None


def problems(source: LaunchSource) -> list[str]:
    """Every mismatch between a launch file and the package; empty when it is right."""
    found = []
    for paths in source.share_paths():
        if not (surface.ROOT / paths).is_file() or not surface.installed(paths):
            found.append(f'{paths}: not in the repository or not installed by setup.py')
    for node in source.nodes():
        where = f'line {node.line}'
        if node.package != surface.PACKAGE:
            if node.package not in surface.exec_depends():
                found.append(f'{where}: package {node.package!r} is not an exec_depend')
            continue
        if node.executable not in surface.console_scripts():
            found.append(f'{where}: executable {node.executable!r} is not a console script')
            continue
        declared = surface.node_parameters(node.executable)
        names = set(node.parameter_names)
        for path in node.params_files:
            if path is None or not (surface.ROOT / path).is_file():
                found.append(f'{where}: params file {path!r} not found')
            else:
                names |= surface.params_file_names(surface.ROOT / path)
        found += [f'{where}: {node.executable} declares no parameter {n!r}'
                  for n in sorted(names - declared)]
        topics = surface.node_topics(node.executable)
        found += [f'{where}: {node.executable} uses no topic {t!r}'
                  for t in node.remapped if t not in topics]
    return found


def test_there_are_the_three_launch_files() -> None:
    names = {p.name for p in LAUNCH_FILES}
    assert {'sim_loop.launch.py', 'two_robots.launch.py', 'turtlebot4.launch.py'} <= names


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_matches_the_package(path: Path) -> None:
    source = LaunchSource(path.read_text())
    assert source.nodes(), 'no Node(...) call found'
    assert problems(source) == []


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_is_installed(path: Path) -> None:
    assert surface.installed(f'launch/{path.name}')


def test_two_robots_share_one_clock() -> None:
    """Two namespaced robots; exactly one simulator publishes /clock."""
    source = LaunchSource((surface.ROOT / 'launch' / 'two_robots.launch.py').read_text())
    (simulator,) = [n for n in source.nodes() if n.executable == 'simulator']
    assert 'publish_clock' in simulator.parameter_names
    robots = {call.args[0].value: _keyword(call, 'publish_clock').value
              for call in source._calls('robot')}
    assert robots == {'robot1': True, 'robot2': False}


def test_turtlebot_launch_remaps_to_the_robot_and_stamps_cmd_vel() -> None:
    source = LaunchSource((surface.ROOT / 'launch' / 'turtlebot4.launch.py').read_text())
    (controller,) = [n for n in source.nodes() if n.executable == 'controller']
    assert {'scan', 'odom', 'cmd_vel'} <= set(controller.remapped)
    assert 'enable_stamped_cmd_vel' in controller.parameter_names
    assert controller.params_files == ['config/controller_turtlebot.yaml']
    assert source._defaults['stamped'].value == 'true'
    for topic in ('scan', 'odom', 'cmd_vel'):
        assert source._defaults[f'{topic}_topic'].value == f'/{topic}'


@pytest.mark.parametrize('broken, expected', [
    (("executable='controller'", "executable='controler'"), "'controler' is not a console"),
    (("'goal_x':", "'goal_xx':"), "declares no parameter 'goal_xx'"),
    (("('odom', L", "('odometry', L"), "uses no topic 'odometry'"),
    (("'controller_turtlebot.yaml'", "'controller_tb.yaml'"), 'config/controller_tb.yaml'),
    (("package='rviz2'", "package='rviz3'"), "'rviz3' is not an exec_depend"),
])
def test_checker_rejects_a_wrong_name(broken: tuple[str, str], expected: str) -> None:
    text = (surface.ROOT / 'launch' / 'turtlebot4.launch.py').read_text()
    assert broken[0] in text
    found = problems(LaunchSource(text.replace(broken[0], broken[1], 1)))
    assert any(expected in p for p in found), found


def test_checker_reads_params_file_names() -> None:
    """A params file's entries are checked too (a stale name in the YAML is caught)."""
    names = surface.params_file_names(surface.ROOT / 'config' / 'controller_turtlebot.yaml')
    assert {'profile', 'k', 'scan.laser_x_m', 'unicycle.v_max'} <= names
    assert names <= surface.node_parameters('controller')
    assert 'unicycle.v_max' not in surface.node_parameters('range_sensor')


def _rviz_topics(config: dict) -> list[str]:
    manager = config['Visualization Manager']
    entries = manager['Displays'] + manager['Tools']
    return [e['Topic']['Value'] for e in entries if isinstance(e.get('Topic'), dict)]


def test_rviz_config_parses_and_shows_what_the_nodes_publish() -> None:
    config = yaml.safe_load(RVIZ.read_text())
    assert config['Visualization Manager']['Global Options']['Fixed Frame'] == 'odom'
    classes = {d['Class'] for d in config['Visualization Manager']['Displays']}
    assert {'rviz_default_plugins/LaserScan', 'rviz_default_plugins/Odometry',
            'rviz_default_plugins/MarkerArray'} <= classes
    published = set()
    for exe in surface.PARAMETER_SETS:
        published |= surface.node_published_topics(exe, exe)
    goal = '/goal_pose'                  # RViz publishes it; the controller subscribes
    assert 'goal_pose' in surface.node_topics('controller')
    topics = _rviz_topics(config)
    assert '/controller/markers' in topics and goal in topics
    assert [t for t in topics if t not in published | {goal}] == []
    assert surface.installed('rviz/hybrid_nav.rviz')


@pytest.mark.parametrize('name, pairs', [
    ('sim_loop.launch.py', [('world', 'goal_x', 'goal_y')]),
    ('two_robots.launch.py', [('world1', 'goal1_x', 'goal1_y'), ('world2', 'goal2_x', 'goal2_y')]),
])
def test_default_goals_are_the_default_worlds_targets(name: str, pairs: list) -> None:
    defaults = LaunchSource((surface.ROOT / 'launch' / name).read_text())._defaults
    for world, gx, gy in pairs:
        path = surface.ROOT / 'config' / 'worlds' / f'{defaults[world].value}.yaml'
        target = yaml.safe_load(path.read_text())['target']
        assert [float(defaults[gx].value), float(defaults[gy].value)] == target
