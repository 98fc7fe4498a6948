"""The package's dependency rule, read from the import statements of every module.

* ``control/`` and ``perception/`` (the code that runs on a robot) never import simulation,
  planning, baselines, bench, bags, tools or nodes;
* ``sim/``, ``planning/`` and ``baselines/`` may use the controller's and perception's types but
  never bench, bags, tools or nodes;
* only ``nodes/`` and the ROS latency bench import rclpy (or any ROS message package).

The rule is checked on the syntax tree (``ast``), so an import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'hybrid_nav_ros'
NAME = PACKAGE.name

#: Subpackage → the subpackages of hybrid_nav_ros it must never import.
FORBIDDEN = {
    'control': {'sim', 'planning', 'baselines', 'bench', 'bags', 'tools', 'nodes'},
    'perception': {'sim', 'planning', 'baselines', 'bench', 'bags', 'tools', 'nodes'},
    'sim': {'bench', 'bags', 'tools', 'nodes'},
    'planning': {'bench', 'bags', 'tools', 'nodes'},
    'baselines': {'bench', 'bags', 'tools', 'nodes'},
}
#: Top-level packages of ROS 2 itself (rclpy and the message packages).
ROS_PACKAGES = {'rclpy', 'rosidl_runtime_py', 'builtin_interfaces', 'geometry_msgs', 'nav_msgs',
                'sensor_msgs', 'std_msgs', 'visualization_msgs', 'rosgraph_msgs',
                'diagnostic_msgs', 'rcl_interfaces', 'tf2_msgs', 'action_msgs'}
#: Modules outside nodes/ allowed to import ROS (they measure or drive the nodes).
ROS_ALLOWED = {'bench/latency.py'}


def imported_modules(path: Path) -> set[str]:
    """Absolute dotted names of every module that ``path`` imports (relative ones resolved)."""
    module = [NAME, *path.relative_to(PACKAGE).with_suffix('').parts]
    package = module[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            name = '.'.join([*base, node.module] if node.module else base)
            found.add(name)
            found.update(f'{name}.{alias.name}' for alias in node.names)
    return found


def violations(path: Path) -> list[str]:
    """The rule's violations by one module, as readable strings."""
    rel = path.relative_to(PACKAGE)
    top = rel.parts[0] if len(rel.parts) > 1 else ''
    out = []
    for name in sorted(imported_modules(path)):
        parts = name.split('.')
        if parts[0] == NAME and len(parts) > 1 and parts[1] in FORBIDDEN.get(top, ()):
            out.append(f'{rel} imports {name} ({top}/ must not use {parts[1]}/)')
        if parts[0] in ROS_PACKAGES and top != 'nodes' and rel.as_posix() not in ROS_ALLOWED:
            out.append(f'{rel} imports {name} (only nodes/ may use ROS)')
    return out


def modules() -> list[Path]:
    """Every Python module of the package."""
    return sorted(PACKAGE.rglob('*.py'))


def test_the_package_keeps_its_dependency_rule() -> None:
    problems = [v for path in modules() for v in violations(path)]
    assert not problems, '\n'.join(problems)


@pytest.mark.parametrize('top, statement, expected', [
    ('control', 'from ..sim.worlds import World\n', 'control/ must not use sim/'),
    ('perception', 'import hybrid_nav_ros.baselines\n', 'perception/ must not use baselines/'),
    ('control', 'def f():\n    from ..nodes import bringup\n', 'control/ must not use nodes/'),
    ('sim', 'from ..tools.offline import main\n', 'sim/ must not use tools/'),
    ('sim', 'import rclpy\n', 'only nodes/ may use ROS'),
    ('control', 'from geometry_msgs.msg import Twist\n', 'only nodes/ may use ROS'),
])
def test_the_rule_catches_a_forbidden_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             top: str, statement: str, expected: str) -> None:
    fake = tmp_path / NAME
    (fake / top).mkdir(parents=True)
    module = fake / top / 'intruder.py'
    module.write_text(statement, encoding='utf-8')
    monkeypatch.setitem(globals(), 'PACKAGE', fake)
    assert any(expected in v for v in violations(module))


def test_allowed_imports_pass(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / NAME
    (fake / 'sim').mkdir(parents=True)
    module = fake / 'sim' / 'ok.py'
    module.write_text('from ..control.geometry import Obstacles\nimport numpy\n', encoding='utf-8')
    monkeypatch.setitem(globals(), 'PACKAGE', fake)
    assert violations(module) == []
