"""The README's shell commands work as written, or name things that exist.

Every fenced ``bash`` block is split into commands (continuations joined, ``;``/``&&`` split,
comments kept aside). Then, by executable:

* ``hybrid-nav VERB``: ``hybrid-nav VERB --help`` exits 0 and lists every ``--option`` the
  README gives (in the command or its comment); a ``run``/``figures`` command without
  placeholders is run for real in a temporary folder (marked ``slow``, a few seconds).
* a console script of setup.py: with ``--ros-args``, every ``-p name`` is a parameter the node
  declares and every ``--params-file`` exists; otherwise ``EXE --help`` lists its options.
* ``ros2 run``/``ros2 launch``/``colcon build`` (Jazzy only): the executable, launch file and
  launch arguments, parameters, params file and package name exist.
* ``scripts/...``: exists, is executable and parses (``bash -n``).
* the workspace recipe (``mkdir ... && git clone . ~/ws/src/hybrid_nav_ros ...``) is run with
  a temporary HOME and must leave the package root (package.xml, setup.py) in
  ``~/ws/src/hybrid_nav_ros``.

An executable the check does not know fails the test, so new README commands get checked.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

from test import package_surface as surface
from test.test_launch_files import LaunchSource

README = surface.ROOT / 'README.md'
BIN = Path(sys.executable).parent
#: Shell built-ins and plain tools the README uses around the package's commands.
PLAIN = {'mkdir', 'cd', 'source', 'ln'}
#: Verbs of hybrid-nav that are run for real when they carry no placeholder.
RUNNABLE_VERBS = {'run', 'figures'}


@dataclass(frozen=True)
class Command:
    """One command of a README block: its words and the comment on its line."""

    words: tuple[str, ...]
    comment: str
    line: int

    @property
    def has_placeholder(self) -> bool:
        """True when a word is a stand-in (``BAG``, ``<date>``, ``[--quick]``)."""
        return any(re.fullmatch(r'[A-Z][A-Z_=]*', w) or '<' in w or '[' in w
                   for w in self.words[1:])

    def options(self) -> set[str]:
        """``--options`` of the command and of its comment (brackets stripped)."""
        text = ' '.join(self.words) + ' ' + self.comment
        return set(re.findall(r'(?<![\w-])(--[a-z][\w-]*)', text)) - {'--ros-args', '--help'}


def commands() -> list[Command]:
    """Every command of the README's ``bash`` blocks."""
    out = []
    lines = README.read_text().splitlines()
    inside = False
    pending, start = '', 0
    for number, line in enumerate(lines, 1):
        if line.startswith('```'):
            inside = line.strip() == '```bash' if not inside else False
            continue
        if not inside:
            continue
        if not pending:
            start = number
        if line.rstrip().endswith('\\'):
            pending += line.rstrip()[:-1] + ' '
            continue
        out += _split(pending + line, start)
        pending = ''
    return out


def _split(line: str, number: int) -> list[Command]:
    code, _, comment = line.partition('#') if not line.lstrip().startswith('#') else ('', '', line)
    words = shlex.split(code)
    found, current = [], []
    for word in words + [';']:
        if word in (';', '&&'):
            if current:
                found.append(Command(tuple(current), comment, number))
            current = []
        else:
            current.append(word)
    return found


@cache
def help_text(*argv: str) -> str:
    """``argv --help`` output; asserts exit status 0."""
    proc = subprocess.run([*argv, '--help'], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ, MPLBACKEND='Agg'))
    assert proc.returncode == 0, (argv, proc.stderr[-2000:])
    return proc.stdout


def ros_arguments(words: tuple[str, ...]) -> tuple[list[str], list[str]]:
    """(parameter names of ``-p``, files of ``--params-file``) after ``--ros-args``."""
    names, files = [], []
    rest = list(words[words.index('--ros-args') + 1:]) if '--ros-args' in words else []
    for flag, value in zip(rest, rest[1:]):
        if flag == '-p':
            names.append(value.split(':=')[0])
        elif flag == '--params-file':
            files.append(value)
    return names, files


def repo_path(path: str) -> Path:
    """A path as written in the README, mapped into the repository (install → source)."""
    share = 'install/hybrid_nav_ros/share/hybrid_nav_ros/'
    return surface.ROOT / (path[len(share):] if path.startswith(share) else path)


def check_node_command(exe: str, words: tuple[str, ...]) -> list[str]:
    """Problems of a node start (console script or ``ros2 run``) with ``--ros-args``."""
    problems = []
    if exe not in surface.console_scripts():
        return [f'{exe} is not a console script']
    names, files = ros_arguments(words)
    declared = surface.node_parameters(exe)
    problems += [f'{exe} declares no parameter {n}' for n in names if n not in declared]
    for path in files:
        if not repo_path(path).is_file() or not surface.installed(str(
                repo_path(path).relative_to(surface.ROOT))):
            problems.append(f'params file {path} missing or not installed')
    return problems


def check_launch(words: tuple[str, ...]) -> list[str]:
    """Problems of a ``ros2 launch hybrid_nav_ros FILE name:=value ...`` command."""
    package, name, *arguments = words[2:]
    path = surface.ROOT / 'launch' / name
    if package != surface.PACKAGE or not path.is_file():
        return [f'no launch file {package}/{name}']
    declared = set(LaunchSource(path.read_text())._defaults)
    return [f'{name} declares no argument {a}' for a in arguments
            if a.split(':=')[0] not in declared]


def static_problems(cmd: Command) -> list[str]:
    """What is wrong with a command, checked without running anything heavy."""
    exe, args = cmd.words[0], cmd.words[1:]
    if exe == 'hybrid-nav':
        listed = help_text(str(BIN / 'hybrid-nav'), args[0])
        return [f'hybrid-nav {args[0]} has no {o}' for o in cmd.options() if o not in listed]
    if exe in surface.console_scripts():
        if '--ros-args' in args:
            return check_node_command(exe, cmd.words)
        listed = help_text(str(BIN / exe))
        return [f'{exe} has no {o}' for o in cmd.options() if o not in listed]
    if exe.startswith('scripts/'):
        path = surface.ROOT / exe
        ok = path.is_file() and os.access(path, os.X_OK) and subprocess.run(
            ['bash', '-n', str(path)], timeout=30).returncode == 0
        problems = [] if ok else [f'{exe} missing, not executable or not valid bash']
        if exe == 'scripts/demo':                 # extra arguments go to bringup
            listed = help_text(str(BIN / 'bringup'))
            problems += [f'bringup has no {o}' for o in cmd.options() if o not in listed]
        return problems
    if exe == 'ros2' and args[0] == 'run':
        if args[1] != surface.PACKAGE:
            return [f'ros2 run of package {args[1]}']
        return check_node_command(args[2], cmd.words)
    if exe == 'ros2' and args[0] == 'launch':
        return check_launch(cmd.words)
    if exe == 'colcon':
        selected = args[args.index('--packages-select') + 1]
        name = re.search(r'<name>([^<]+)</name>', (surface.ROOT / 'package.xml').read_text())
        return [] if args[0] == 'build' and selected == name.group(1) else ['colcon command']
    if exe == 'git':
        return [] if cmd.words[:3] == ('git', 'clone', '.') else ['git command']
    if exe in PLAIN:
        return []
    return [f'the README check does not know {exe!r}']


ALL = commands()


def test_the_readme_has_commands_of_every_kind() -> None:
    first = {c.words[0] for c in ALL}
    assert {'hybrid-nav', 'bringup', 'controller', 'ros2', 'colcon', 'scripts/demo'} <= first
    assert any(c.words[:2] == ('ros2', 'launch') for c in ALL)


@pytest.mark.parametrize('cmd', ALL, ids=lambda c: f'L{c.line}-{"_".join(c.words[:2])}')
def test_command_names_what_exists(cmd: Command) -> None:
    assert static_problems(cmd) == []


def test_a_wrong_name_is_caught() -> None:
    """The checks have teeth: a misspelt parameter, option, launch argument or executable."""
    bad = [Command(('controller', '--ros-args', '-p', 'use_sim_tme:=true'), '', 0),
           Command(('hybrid-nav', 'run', 'paper_1_single', '--jsn'), '', 0),
           Command(('ros2', 'launch', 'hybrid_nav_ros', 'sim_loop.launch.py', 'wrld:=x'), '', 0),
           Command(('ros2', 'run', 'hybrid_nav_ros', 'controler'), '', 0),
           Command(('controller', '--ros-args', '--params-file', 'config/nope.yaml'), '', 0),
           Command(('rm', '-rf', 'x'), '', 0)]
    assert all(static_problems(c) for c in bad)


def test_parameter_order_is_params_file_then_overrides() -> None:
    """-p after --params-file everywhere (the later one wins; README explains it once)."""
    for cmd in ALL:
        words = list(cmd.words)
        if '--params-file' in words and '-p' in words:
            assert words.index('--params-file') < words.index('-p'), cmd
    assert README.read_text().count('the one given later') == 1


def test_workspace_recipe_puts_the_package_root_in_src(tmp_path: Path) -> None:
    (line,) = [ln for ln in README.read_text().splitlines()
               if ln.startswith('mkdir') and 'git clone' in ln]
    proc = subprocess.run(['bash', '-c', line], cwd=surface.ROOT, capture_output=True,
                          text=True, timeout=120, env=dict(os.environ, HOME=str(tmp_path)))
    assert proc.returncode == 0, proc.stderr
    package = tmp_path / 'ws' / 'src' / 'hybrid_nav_ros'
    for name in ('package.xml', 'setup.py', 'setup.cfg', 'launch', 'hybrid_nav_ros'):
        assert (package / name).exists(), name


def test_python_module_commands_exist() -> None:
    modules = re.findall(r'python -m ([\w.]+)', README.read_text())
    assert modules and all(importlib.util.find_spec(m) is not None for m in modules)


RUNNABLE = [c for c in ALL if c.words[0] == 'hybrid-nav' and c.words[1] in RUNNABLE_VERBS
            and not c.has_placeholder]


@pytest.mark.slow
@pytest.mark.parametrize('cmd', RUNNABLE, ids=lambda c: '_'.join(c.words[1:3]))
def test_offline_command_runs(cmd: Command, tmp_path: Path) -> None:
    proc = subprocess.run([str(BIN / 'hybrid-nav'), *cmd.words[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, MPLBACKEND='Agg'))
    assert proc.returncode == 0, proc.stderr[-2000:]
    for word in cmd.words:
        if word.startswith('out/'):
            assert (tmp_path / word).exists(), word
