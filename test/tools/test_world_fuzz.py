"""Fuzzing ``hybrid-nav run`` with world files: exit 0, or exit 2 with a message; nothing else.

Three generators: random YAML structures around a valid world (typed values of every kind in
every key, extra keys), random bytes, and byte-level mutations of the shipped worlds. The CLI
runs in-process through :func:`hybrid_nav_ros.cli.main`, so any exception other than its
return (a traceback) fails the example; hypothesis' ``deadline`` turns a hang or runaway
(alias expansion, quadratic checks, unbounded horizons) into a failure too.
"""

import contextlib
import io
import math
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from hybrid_nav_ros.cli import main
from hybrid_nav_ros.sim.worlds import OPTIONAL_KEYS, REQUIRED_KEYS, default_worlds_dir

#: Text placed in every generated string value: it must never appear in an error message.
CANARY = 'Zq7canary'
#: Per example: far above the ~1 s a run of a valid world takes, far below a hang.
DEADLINE_MS = 20_000
SHIPPED = sorted(default_worlds_dir().glob('*.yaml'))
FUZZ = settings(deadline=DEADLINE_MS, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)


def run_cli(content: bytes) -> tuple[int, str]:
    """``hybrid-nav run FILE --max-time 2`` in-process; (exit status, stderr)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'fuzz.yaml'
        path.write_bytes(content)
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            status = main(['run', str(path), '--max-time', '2', '--json'])
    return status, err.getvalue()


def assert_clean_outcome(status: int, err: str) -> None:
    assert status in (0, 2), status
    if status == 2:
        assert err.startswith('hybrid-nav run: ') and len(err.strip()) > len('hybrid-nav run:')
    assert 'Traceback' not in err


numbers = st.one_of(
    st.integers(-10, 10), st.integers(), st.integers(-10 ** 400, 10 ** 400),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-20, 20))
texts = st.text(max_size=12).map(lambda s: s + CANARY)
scalars = st.one_of(st.none(), st.booleans(), numbers, texts)
keys = st.one_of(st.sampled_from(REQUIRED_KEYS + OPTIONAL_KEYS + ('centre', 'radius', 'k')),
                 st.text(max_size=6), st.integers(-3, 3), st.none())
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=4)), max_leaves=20)
points = st.one_of(st.lists(numbers, min_size=2, max_size=2), values)
obstacle = st.one_of(points, st.fixed_dictionaries(
    {'centre': points}, optional={'radius': numbers, 'extra': values}))


@st.composite
def structured_worlds(draw: st.DrawFn) -> dict:
    """A valid-looking world whose keys are each, maybe, replaced by anything."""
    world = {'start': [0.0, 0.0], 'target': [4.0, 0.0], 'obstacle_radius': 0.5,
             'obstacles': [[2.0, 0.3]]}
    generated = {
        'start': points, 'target': points, 'obstacle_radius': numbers,
        'obstacles': st.one_of(st.lists(obstacle, max_size=6), values),
        'name': st.one_of(texts, values), 'description': st.one_of(texts, values),
        'profile': st.one_of(st.sampled_from(['robot', 'paper', 'turtlebot']), values),
        'parameters': st.one_of(st.dictionaries(st.sampled_from(['k', 'mu', 'v_max', 'x']),
                                                numbers, max_size=3), values),
        'max_time_s': numbers,
    }
    for key in draw(st.sets(st.sampled_from(sorted(generated)), max_size=4)):
        world[key] = draw(generated[key])
    for key in draw(st.sets(st.sampled_from(REQUIRED_KEYS), max_size=1)):
        del world[key]
    if draw(st.booleans()) and draw(st.booleans()):
        world[draw(keys)] = draw(values)
    return world


def dump(data: dict) -> bytes:
    return yaml.safe_dump(data, allow_unicode=True, sort_keys=False).encode('utf-8')


@settings(FUZZ, max_examples=120)
@given(structured_worlds())
def test_random_yaml_structures_exit_0_or_2_without_echo(world):
    status, err = run_cli(dump(world))
    assert_clean_outcome(status, err)
    assert CANARY not in err


@settings(FUZZ, max_examples=80)
@given(st.binary(max_size=600))
def test_random_bytes_exit_0_or_2(content):
    assert_clean_outcome(*run_cli(content))


@st.composite
def mutated_shipped_world(draw: st.DrawFn) -> bytes:
    """A shipped world with up to 6 byte edits: flip, insert, delete, duplicate a slice."""
    data = bytearray(draw(st.sampled_from(SHIPPED)).read_bytes())
    for _ in range(draw(st.integers(1, 6))):
        at = draw(st.integers(0, len(data)))
        kind = draw(st.sampled_from(['flip', 'insert', 'delete', 'duplicate', 'token']))
        if kind == 'flip' and at < len(data):
            data[at] = draw(st.integers(0, 255))
        elif kind == 'insert':
            data[at:at] = draw(st.binary(min_size=1, max_size=4))
        elif kind == 'token':           # YAML punctuation, anchors, big numbers, tags
            data[at:at] = draw(st.sampled_from(
                [b'&a ', b'*a', b'[', b']', b'{', b'}', b': ', b'\n- ', b'!!str ', b'!!binary ',
                 b'9' * 400, b'.inf', b'.nan', b'-', b'\t', b'"', b"'", b'\n  ', b'<<: ']))
        elif kind in ('delete', 'duplicate'):
            end = min(len(data), at + draw(st.integers(1, 40)))
            data[at:end] = b'' if kind == 'delete' else data[at:end] * 2
    return bytes(data)


@settings(FUZZ, max_examples=120)
@given(mutated_shipped_world())
def test_mutated_shipped_worlds_exit_0_or_2(content):
    assert_clean_outcome(*run_cli(content))


def test_the_fuzzers_reach_both_outcomes():
    """The generators are not all-invalid: a valid structure runs, a broken one exits 2."""
    ok = run_cli(dump({'start': [0, 0], 'target': [4, 0], 'obstacle_radius': 0.5,
                       'obstacles': [[2, 0.3]], 'description': CANARY}))
    assert ok[0] == 0
    bad = run_cli(dump({'start': [0, 0], 'target': [4, 0], 'obstacle_radius': math.inf,
                        'obstacles': []}))
    assert bad[0] == 2 and 'obstacle_radius' in bad[1]
