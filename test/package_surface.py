"""What the package offers to ``ros2 run``/``ros2 launch``, read from the sources.

Used by the launch-file and README checks, which cannot run ``launch`` or ``ros2`` here:

* :func:`console_scripts` — the executables of ``setup.py`` (parsed with :mod:`ast`).
* :func:`node_topics` — the topic names each node module passes to ``create_publisher`` /
  ``create_subscription`` (parsed with :mod:`ast`, so a new topic needs no edit here).
* :func:`node_parameters` — every parameter name a node declares: the fields of its parameter
  dataclasses (with their prefixes) plus the few it declares by hand, plus ``use_sim_time``.
  The dataclasses are imported from the node modules (which imports rclpy's Python modules,
  but starts nothing).
* :func:`exec_depends` and :func:`data_file_globs` — package.xml and setup.py data_files.
"""

from __future__ import annotations

import ast
import dataclasses
import re
from functools import cache
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'hybrid_nav_ros'

#: Parameters every rclpy node has.
BUILTIN_PARAMETERS = frozenset({'use_sim_time'})


def _controller_sets() -> list[tuple[str, Any]]:
    from hybrid_nav_ros.nodes import controller_node
    return controller_node.parameter_sets('robot', 'unicycle')


def _simulator_sets() -> list[tuple[str, Any]]:
    from hybrid_nav_ros.nodes import simulator_node
    return [('', simulator_node.SimulatorParams()), ('unicycle.', simulator_node.UnicycleParams())]


def _range_sensor_sets() -> list[tuple[str, Any]]:
    from hybrid_nav_ros.nodes import range_sensor_node
    return [('', range_sensor_node.RangeSensorParams()),
            ('', range_sensor_node.SensedWorldParams())]


def _player_sets() -> list[tuple[str, Any]]:
    from hybrid_nav_ros.nodes import player_node
    return [('', player_node.PlayerParams())]


def _planner_sets() -> list[tuple[str, Any]]:
    from hybrid_nav_ros.nodes import planner_node
    return [('', planner_node.PlannerNodeSettings()), ('', planner_node.PlannerParams())]


def _recorder_sets() -> list[tuple[str, Any]]:
    from hybrid_nav_ros.nodes import recorder_node
    return [('', recorder_node.RecorderParams())]


#: executable → (prefix, dataclass instance) of every DataclassParameters.declare call.
PARAMETER_SETS: dict[str, Callable[[], list[tuple[str, Any]]]] = {
    'controller': _controller_sets,
    'simulator': _simulator_sets,
    'range_sensor': _range_sensor_sets,
    'player': _player_sets,
    'recorder': _recorder_sets,
    'planner': _planner_sets,
}
#: Names declared with ``declare_parameter`` directly (the controller's goal is an f-string,
#: ``goal_{axis}``; the literal names are also found by :func:`_literal_declarations`).
EXTRA_PARAMETERS: dict[str, frozenset[str]] = {
    'controller': frozenset({'goal_x', 'goal_y'}),
}


def setup_tree() -> ast.Module:
    """The parsed setup.py."""
    return ast.parse((ROOT / 'setup.py').read_text())


@cache
def console_scripts() -> dict[str, str]:
    """Executable name → ``module:function`` from setup.py's console_scripts."""
    for node in ast.walk(setup_tree()):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = ast.literal_eval(value)
                    return dict(tuple(part.strip() for part in e.split('=', 1))
                                for e in entries)
    raise AssertionError('setup.py has no console_scripts')


def data_file_globs() -> dict[str, list[str]]:
    """Install directory (relative to share/<pkg>) → the glob patterns setup.py installs."""
    out: dict[str, list[str]] = {}
    for node in ast.walk(setup_tree()):
        if not (isinstance(node, ast.Tuple) and len(node.elts) == 2):
            continue
        target, sources = node.elts
        if isinstance(sources, ast.Call) and getattr(sources.func, 'id', '') == 'glob':
            parts = [e.value for e in getattr(target, 'args', []) if isinstance(e, ast.Constant)]
            if parts[:1] == ['share']:
                out.setdefault('/'.join(parts[1:]), []).append(sources.args[0].value)
    return out


def installed(path: str) -> bool:
    """Whether a repository path is installed into share/<pkg> by a setup.py glob."""
    return any(Path(path).match(pattern) and Path(path).parent == Path(pattern).parent
               for patterns in data_file_globs().values() for pattern in patterns)


def exec_depends() -> set[str]:
    """The ``<exec_depend>`` keys of package.xml."""
    return set(re.findall(r'<exec_depend>([^<]+)</exec_depend>',
                          (ROOT / 'package.xml').read_text()))


def node_module_path(executable: str) -> Path:
    """Source file of a console script's module."""
    module = console_scripts()[executable].split(':')[0]
    return ROOT / (module.replace('.', '/') + '.py')


#: Calls that create a publisher / subscription: rclpy's, and the nodes' own wrappers of them
#: (same (msg_type, topic, ...) arguments, e.g. the controller's QoS-overridable helpers).
PUBLISHERS = ('create_publisher', '_publisher')
SUBSCRIPTIONS = ('create_subscription', '_subscription')


def _calls(tree: ast.AST, method: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Attribute) and n.func.attr == method]


@cache
def node_topics(executable: str) -> frozenset[str]:
    """Topic names (as written: relative, ``~/x`` or absolute) a node publishes or takes."""
    tree = ast.parse(node_module_path(executable).read_text())
    topics = set()
    for method in PUBLISHERS + SUBSCRIPTIONS:
        for call in _calls(tree, method):
            if len(call.args) > 1 and isinstance(call.args[1], ast.Constant):
                topics.add(call.args[1].value)
    return frozenset(topics)


@cache
def node_published_topics(executable: str, node_name: str) -> frozenset[str]:
    """Absolute names (no namespace) of what a node named ``node_name`` publishes."""
    tree = ast.parse(node_module_path(executable).read_text())
    return frozenset(_absolute(call.args[1].value, node_name)
                     for method in PUBLISHERS for call in _calls(tree, method)
                     if len(call.args) > 1 and isinstance(call.args[1], ast.Constant))


def _absolute(topic: str, node_name: str) -> str:
    if topic.startswith('~/'):
        return f'/{node_name}/{topic[2:]}'
    return topic if topic.startswith('/') else '/' + topic


def _literal_declarations(executable: str) -> set[str]:
    tree = ast.parse(node_module_path(executable).read_text())
    return {call.args[0].value for call in _calls(tree, 'declare_parameter')
            if call.args and isinstance(call.args[0], ast.Constant)}


@cache
def node_parameters(executable: str) -> frozenset[str]:
    """Every parameter name the node of ``executable`` declares (empty if it is no node)."""
    if executable not in PARAMETER_SETS:
        return frozenset()
    names = set(BUILTIN_PARAMETERS) | EXTRA_PARAMETERS.get(executable, frozenset())
    names |= _literal_declarations(executable)
    for prefix, defaults in PARAMETER_SETS[executable]():
        names |= {prefix + f.name for f in dataclasses.fields(defaults)}
    return frozenset(names)


def params_file_names(path: Path) -> set[str]:
    """Flattened parameter names (``scan.laser_x_m``) of every node section of a params file."""
    import yaml
    data = yaml.safe_load(path.read_text())
    names: set[str] = set()

    def flatten(prefix: str, mapping: dict) -> None:
        for key, value in mapping.items():
            if isinstance(value, dict):
                flatten(f'{prefix}{key}.', value)
            else:
                names.add(prefix + key)

    for section in data.values():
        flatten('', section['ros__parameters'])
    return names
