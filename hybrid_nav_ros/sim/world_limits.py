"""Limits and checks for world files: bounded reading, bounded YAML, typed fields.

A world file is input from anywhere (a download, a typo'd path pointing at a secret), so
reading it must take bounded time and memory, and every failure must be a
:class:`~hybrid_nav_ros.errors.WorldError` that names the field and never repeats the
file's content (values are described by type, strings are never shown). The limits:

- the file: a regular file of at most :data:`MAX_FILE_BYTES`, UTF-8 text;
- the YAML: no anchors or aliases (an "alias bomb" of 1 KB expands to gigabytes), nesting
  at most :data:`MAX_DEPTH` levels, at most :data:`MAX_NODES` nodes, no duplicate keys;
  syntax errors report line and column only;
- the fields: text fields are strings of bounded length, mapping keys are strings, numbers
  are finite ints/floats inside ±:data:`MAX_COORDINATE_M` (so squares and sums of
  coordinates stay far inside float range), lists at most a stated count
  (:data:`MAX_OBSTACLES` obstacles), and a horizon of at most :data:`MAX_TICKS` control
  ticks (``max_time_s × control_rate_hz``) and :data:`MAX_OBSTACLE_TICKS` ticks × obstacles.

The checks are plain functions ``check_*(value, field, source)`` so that every world key
(and new ones) validates the same way; each returns the checked value.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any, Collection, Mapping

import yaml

from ..errors import WorldError

#: Largest world file read [bytes]; a 2,000-obstacle world is about 60 KB.
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of YAML collections (a world needs 4; new shape keys perhaps 6).
MAX_DEPTH = 16
#: Most YAML nodes (scalars and collections) in one file.
MAX_NODES = 50_000
#: Most obstacles in one world (bounds the per-tick work of the controller and simulator).
MAX_OBSTACLES = 2_000
#: Longest simulation horizon in control ticks (``max_time_s × control_rate_hz``).
MAX_TICKS = 100_000
#: Most control ticks × obstacles in one run (binds above 200 obstacles: 2,000 obstacles
#: allow 10,000 ticks). The controller's tick grows with the obstacles: 100,000 ticks among
#: 2,000 took 314 s on the shared 2-core machine, 100,000 in an empty world 3.8 s.
MAX_OBSTACLE_TICKS = 20_000_000
#: Largest |coordinate| and radius [m] (1000 km): squares stay far below float overflow.
MAX_COORDINATE_M = 1e6
#: Longest free text (``description``) and name [characters].
MAX_TEXT_CHARS = 4_096
MAX_NAME_CHARS = 100

_QUOTED = re.compile(r"'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\"")
_TOKEN = re.compile(r"<[a-z ]+>|[-,:?\[\]{}]")
_PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]{0,39}")


class _LimitError(yaml.MarkedYAMLError):
    """A limit of :class:`BoundedSafeLoader` was exceeded at ``problem_mark``."""


class BoundedSafeLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader without anchors/aliases, with depth, node-count and key rules.

    Anchors are refused where they are declared, so no alias can expand; depth and node
    count are counted while composing, before anything is constructed. Values that the
    safe constructors cannot build (an integer of 5,000 digits, 30 February) become YAML
    errors at their position instead of escaping as ValueError.
    """

    def __init__(self, stream: str, max_depth: int = MAX_DEPTH,
                 max_nodes: int = MAX_NODES) -> None:
        super().__init__(stream)
        self._max_depth = max_depth
        self._max_nodes = max_nodes
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or event.anchor is not None:
            raise _LimitError(problem='anchors and aliases (& and *) are not allowed',
                              problem_mark=event.start_mark)
        self._nodes += 1
        if self._nodes > self._max_nodes:
            raise _LimitError(problem=f'more than {self._max_nodes} YAML nodes',
                              problem_mark=event.start_mark)
        self._depth += 1
        try:
            if self._depth > self._max_depth:
                raise _LimitError(problem=f'nested deeper than {self._max_depth} levels',
                                  problem_mark=event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as exc:
            if isinstance(exc, yaml.YAMLError):
                raise
            raise _LimitError(problem=f'value cannot be represented ({type(exc).__name__})',
                              problem_mark=node.start_mark) from None

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        mapping = super().construct_mapping(node, deep)
        if len(mapping) != len(node.value):
            seen: set = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node)
                if key in seen:
                    raise _LimitError(problem=f'duplicate key {_key_text(key)}',
                                      problem_mark=key_node.start_mark)
                seen.add(key)
        return mapping


def read_text_file(path: str | os.PathLike, source: str | None = None,
                   max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` (never blocks on a FIFO)."""
    src = str(path) if source is None else source
    p = Path(path)
    try:
        regular = p.is_file()
    except (OSError, ValueError):       # name too long, an embedded NUL byte
        regular = False
    if not regular:
        raise WorldError(src, 'file', 'not a regular file')
    try:
        with p.open('rb') as stream:
            data = stream.read(max_bytes + 1)
    except OSError as exc:
        raise WorldError(src, 'file', f'cannot read ({exc.strerror or type(exc).__name__})'
                         ) from None
    if len(data) > max_bytes:
        raise WorldError(src, 'file', f'larger than the limit of {max_bytes} bytes')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise WorldError(src, 'file', f'not UTF-8 text (invalid byte at offset {exc.start})'
                         ) from None


def parse_yaml(text: str, source: str = '<memory>', max_depth: int = MAX_DEPTH,
               max_nodes: int = MAX_NODES) -> Any:
    """One YAML document through :class:`BoundedSafeLoader`; errors give line/column only."""
    loader = None
    try:
        loader = BoundedSafeLoader(text, max_depth, max_nodes)   # checks printable characters
        return loader.get_single_data()
    except yaml.MarkedYAMLError as exc:
        raise WorldError(source, 'file', f'not valid YAML{_where(exc.problem_mark)}: '
                         f'{_sanitise(exc.problem or exc.context)}') from None
    except yaml.reader.ReaderError as exc:    # text input: ``character`` is a code point
        raise WorldError(source, 'file', 'not valid YAML: non-printable character '
                         f'#x{exc.character:04x} at offset {exc.position}') from None
    except yaml.YAMLError as exc:
        raise WorldError(source, 'file', f'not valid YAML ({type(exc).__name__})') from None
    finally:
        if loader is not None:
            loader.dispose()


def safe_load_yaml(path: str | os.PathLike, source: str | None = None) -> Any:
    """Read a bounded YAML file (see the module docstring for every limit)."""
    src = str(path) if source is None else source
    return parse_yaml(read_text_file(path, src), src)


def describe_value(value: Any) -> str:
    """What a value is, for an error message, without showing text from the file."""
    if value is None:
        return 'null'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        digits = len(str(abs(value))) if abs(value) < 10 ** 30 else None
        return repr(value) if digits is not None else 'an integer of more than 30 digits'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return f'a string of {len(value)} characters'
    if isinstance(value, (list, tuple)):
        return f'a list of {len(value)} items'
    if isinstance(value, dict):
        return f'a mapping of {len(value)} keys'
    return f'a {type(value).__name__}'


def check_number(value: Any, field: str, source: str = '<memory>', *,
                 low: float | None = -MAX_COORDINATE_M, high: float | None = MAX_COORDINATE_M,
                 low_open: bool = False, high_open: bool = False) -> float:
    """A finite int or float (not bool) in [low, high] (open ends on request), as float."""
    number = _as_float(value)
    too_low = low is not None and number is not None and (
        number <= low if low_open else number < low)
    too_high = high is not None and number is not None and (
        number >= high if high_open else number > high)
    if number is None or too_low or too_high:
        raise WorldError(source, field, f'expected a finite number in '
                         f'{_interval(low, high, low_open, high_open)}, got '
                         f'{describe_value(value)}')
    return number


def check_positive(value: Any, field: str, source: str = '<memory>',
                   high: float = MAX_COORDINATE_M) -> float:
    """A finite number in (0, high]."""
    number = _as_float(value)
    if number is None or not 0.0 < number <= high:
        raise WorldError(source, field, f'expected a finite number > 0 (at most {high:g}), '
                         f'got {describe_value(value)}')
    return number


def check_point(value: Any, field: str, source: str = '<memory>') -> tuple[float, float]:
    """``[x, y]``: two numbers within ±MAX_COORDINATE_M."""
    limit = _interval(-MAX_COORDINATE_M, MAX_COORDINATE_M, False, False)
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise WorldError(source, field, f'expected [x, y] with two finite numbers in {limit}, '
                         f'got {describe_value(value)}')
    x, y = (_as_float(v) for v in value)
    if x is None or y is None or max(abs(x), abs(y)) > MAX_COORDINATE_M:
        shown = ', '.join(describe_value(v) for v in value)
        raise WorldError(source, field, f'expected [x, y] with two finite numbers in {limit}, '
                         f'got [{shown}]')
    return (x, y)


def check_text(value: Any, field: str, source: str = '<memory>',
               max_chars: int = MAX_TEXT_CHARS) -> str:
    """A string of at most ``max_chars`` characters."""
    if not isinstance(value, str):
        raise WorldError(source, field, f'expected a string, got {describe_value(value)}')
    if len(value) > max_chars:
        raise WorldError(source, field, f'longer than {max_chars} characters')
    return value


def check_name(value: Any, field: str, source: str = '<memory>') -> str:
    """A name that is safe inside a file name: no path separator, control character, ``..``."""
    name = check_text(value, field, source, MAX_NAME_CHARS)
    if (not name.strip() or name in ('.', '..') or '/' in name or '\\' in name
            or any(ord(ch) < 32 or ord(ch) == 127 for ch in name)):
        raise WorldError(source, field, 'expected a non-empty name without path separators, '
                         'control characters or "..", usable in a file name')
    return name


def check_choice(value: Any, field: str, source: str = '<memory>', *,
                 choices: Collection[str]) -> str:
    """One of ``choices`` (the value is not echoed; the choices are)."""
    text = check_text(value, field, source, MAX_NAME_CHARS)
    if text not in choices:
        raise WorldError(source, field, f'expected one of {", ".join(sorted(choices))}')
    return text


def check_mapping(value: Any, field: str, source: str = '<memory>',
                  max_keys: int | None = None) -> dict[str, Any]:
    """A mapping whose keys are all strings of at most MAX_NAME_CHARS characters (and at most
    ``max_keys`` of them)."""
    if not isinstance(value, dict):
        raise WorldError(source, field, f'expected a mapping, got {describe_value(value)}')
    for key in value:
        if not isinstance(key, str):
            raise WorldError(source, field, f'keys must be strings, got {describe_value(key)}')
        if len(key) > MAX_NAME_CHARS:
            raise WorldError(source, field, f'a key is longer than {MAX_NAME_CHARS} characters')
    if max_keys is not None and len(value) > max_keys:
        raise WorldError(source, field, f'more than {max_keys} keys')
    return value


def check_count(value: Any, field: str, source: str = '<memory>',
                limit: int = MAX_OBSTACLES) -> list:
    """A list of at most ``limit`` items."""
    if not isinstance(value, list):
        raise WorldError(source, field, f'expected a list, got {describe_value(value)}')
    if len(value) > limit:
        raise WorldError(source, field, f'{len(value)} items, more than the limit of {limit}')
    return value


def check_bool(value: Any, field: str, source: str = '<memory>') -> bool:
    """``true`` or ``false`` (YAML booleans only; 0/1 and strings are refused)."""
    if not isinstance(value, bool):
        raise WorldError(source, field, f'expected true or false, got {describe_value(value)}')
    return value


def check_scalar_parameter(value: Any, field: str, source: str = '<memory>') -> float | bool:
    """A parameter value from a file: a bool, or a finite number within float range."""
    if isinstance(value, bool):
        return value
    return check_number(value, field, source, low=None, high=None)


def check_horizon(max_time_s: float, rate_hz: float, field: str, source: str = '<memory>',
                  max_ticks: int = MAX_TICKS, obstacles: int = 0) -> int:
    """Ticks of a horizon ``max_time_s`` at ``rate_hz``: at most ``max_ticks``, and at most
    :data:`MAX_OBSTACLE_TICKS` ticks × obstacles (the controller's work per tick grows with
    the obstacles; the product bounds a whole run to a few minutes on a slow machine)."""
    ticks = max_time_s * rate_hz
    if not (math.isfinite(ticks) and ticks <= max_ticks):
        raise WorldError(source, field, f'{max_time_s:g} s at {rate_hz:g} Hz is more than '
                         f'{max_ticks} control ticks (seconds × control_rate_hz); '
                         f'at this rate the horizon is at most {max_ticks / rate_hz:g} s')
    if ticks * obstacles > MAX_OBSTACLE_TICKS:
        raise WorldError(source, field, f'{max_time_s:g} s at {rate_hz:g} Hz with {obstacles} '
                         f'obstacles is more than {MAX_OBSTACLE_TICKS:.0e} obstacle-ticks; '
                         f'with these obstacles the horizon is at most '
                         f'{MAX_OBSTACLE_TICKS / obstacles / rate_hz:g} s')
    return int(math.ceil(ticks))


def check_keys(data: Mapping[str, Any], required: Collection[str], optional: Collection[str],
               source: str = '<memory>') -> None:
    """Every required key present, no key outside required ∪ optional."""
    for key in required:
        if key not in data:
            raise WorldError(source, key, 'missing required key')
    unknown = sorted(set(data) - set(required) - set(optional))
    if unknown:
        raise WorldError(source, _key_text(unknown[0]), 'unknown key')


def _as_float(value: Any) -> float | None:
    """``float(value)`` for a finite int/float within float range, else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:               # an int beyond ±1.8e308
        return None
    return number if math.isfinite(number) else None


def _interval(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    left = '(-inf' if low is None else ('(' if low_open else '[') + f'{low:g}'
    right = 'inf)' if high is None else f'{high:g}' + (')' if high_open else ']')
    return f'{left}, {right}'


def _key_text(key: Any) -> str:
    """A key for a message: strings shortened to 40 characters, other types described."""
    if isinstance(key, str):
        return key if _PLAIN_KEY.fullmatch(key) else repr(key[:40] + '…' * (len(key) > 40))
    return describe_value(key)


def _where(mark: Any) -> str:
    return '' if mark is None else f' at line {mark.line + 1}, column {mark.column + 1}'


def _sanitise(problem: str | None) -> str:
    """PyYAML's problem text with quoted file content (tags, characters) blanked out.

    Quoted token names (``'<block end>'``) and single punctuation marks (``']'``) are
    PyYAML's own words and stay; any other quoted text may come from the file.
    """
    return _QUOTED.sub(lambda m: m[0] if _TOKEN.fullmatch(m[0][1:-1]) else "'…'",
                       problem or 'syntax error')
