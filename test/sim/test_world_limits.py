"""World-file limits: bounded reading and YAML, typed fields, caps; errors never echo content."""

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from hybrid_nav_ros.errors import WorldError
from hybrid_nav_ros.sim import world_limits as wl
from hybrid_nav_ros.sim.worlds import first_overlap, load_world, world_from_dict

HEAD = 'start: [0, 0]\ntarget: [5, 0]\nobstacle_radius: 0.5\nobstacles: []\n'
GOOD = yaml.safe_load(HEAD)
SECRET = 'hunter2-s3cr3t'


def _error(text: str, tmp_path, name: str = 'w.yaml', binary: bytes | None = None) -> WorldError:
    path = tmp_path / name
    if binary is None:
        path.write_text(text)
    else:
        path.write_bytes(binary)
    with pytest.raises(WorldError) as err:
        load_world(path)
    return err.value


def alias_bomb(levels: int = 9) -> str:
    """The classic "billion laughs": 9 levels of 9 aliases, about 1 KB of YAML."""
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for k in range(1, levels):
        lines.append(f'a{k}: &a{k} [' + ','.join([f'*a{k - 1}'] * 9) + ']')
    return HEAD + '\n'.join(lines) + f'\nname: *a{levels - 1}\n'


def test_alias_bomb_is_refused_before_expansion(tmp_path):
    text = alias_bomb()
    assert len(text) < 1200
    err = _error(text, tmp_path)
    assert err.field == 'file' and 'aliases' in err.problem and 'line 5' in err.problem


@pytest.mark.parametrize('text', ['x: &anchor 1\n', 'x: &a [1]\ny: 2\n', '<<: {a: 1}\nb: *c\n'])
def test_any_anchor_or_alias_is_refused(text):
    with pytest.raises(WorldError, match='aliases'):
        wl.parse_yaml(text)


def test_nesting_depth_is_bounded_for_flow_and_block_collections(tmp_path):
    deep_flow = HEAD + 'description: ' + '[' * 100_000 + ']' * 100_000 + '\n'
    assert 'nested deeper than' in _error(deep_flow, tmp_path).problem
    block = ''.join('  ' * i + f'k{i}:\n' for i in range(wl.MAX_DEPTH + 2)) + '  ' * 40 + 'x\n'
    with pytest.raises(WorldError, match='nested deeper'):
        wl.parse_yaml(block)
    ok = '[' * (wl.MAX_DEPTH - 1) + ']' * (wl.MAX_DEPTH - 1)
    assert wl.parse_yaml(ok) is not None


def test_node_count_file_size_and_regular_file_limits(tmp_path):
    with pytest.raises(WorldError, match=f'more than {wl.MAX_NODES} YAML nodes'):
        wl.parse_yaml('[' + '0,' * wl.MAX_NODES + '0]')
    big = HEAD + '#' * wl.MAX_FILE_BYTES
    assert 'larger than the limit' in _error(big, tmp_path).problem
    (tmp_path / 'd.yaml').mkdir()
    with pytest.raises(WorldError, match='not a regular file'):
        load_world(tmp_path / 'd.yaml')
    with pytest.raises(WorldError, match='not a regular file'):
        wl.read_text_file('/dev/zero')           # would never end without the check


def test_non_utf8_file_names_the_offset(tmp_path):
    err = _error('', tmp_path, binary=HEAD.encode() + b'name: "\xff\xfe"\n')
    assert err.field == 'file' and f'offset {len(HEAD) + 7}' in err.problem


@pytest.mark.parametrize('text', ['a: \x00\n', '\x07', 'a: "\ufffe"\n'])
def test_non_printable_characters_are_yaml_errors_with_their_offset(text):
    with pytest.raises(WorldError, match='non-printable character #x'):
        wl.parse_yaml(text)


def test_duplicate_keys_are_refused_with_their_line():
    with pytest.raises(WorldError, match='line 2, column 1: duplicate key start'):
        wl.parse_yaml('start: [0, 0]\nstart: [1, 1]\n')
    assert wl.parse_yaml('a: 1\nb: 1\n') == {'a': 1, 'b': 1}


@pytest.mark.parametrize('text', ['start: 2001-02-30\n', 'k: ' + '1' * 5000 + '\n'])
def test_values_the_constructors_cannot_build_are_yaml_errors(text):
    with pytest.raises(WorldError, match=r'line 1, column \d+: value cannot be represented'):
        wl.parse_yaml(text)


@pytest.mark.parametrize('secret_file', [
    f'password: {SECRET}: x\n',                               # syntax error on the secret line
    f'token = "{SECRET}\n',                                   # unterminated quote
    f'{{"private_key": "{SECRET}", "type": "x"}}\n',           # a JSON credential
    f'-----BEGIN PRIVATE KEY-----\n{SECRET}\n-----END PRIVATE KEY-----\n',
    f'API_KEY={SECRET}\n',
    f'!{SECRET} x\n',                                          # unknown tag from the file
    f'\t{SECRET}\n',
    f'start: {SECRET}\ntarget: [1, 1]\nobstacle_radius: 1\nobstacles: []\n',
    HEAD + f'profile: {SECRET}\n',
    HEAD + f'name: [{SECRET}]\n',
    HEAD + f'parameters: {{k: {SECRET}}}\n',
])
def test_errors_never_echo_file_content(tmp_path, secret_file):
    err = _error(secret_file, tmp_path)
    assert SECRET not in str(err)


def test_yaml_syntax_errors_give_line_and_column_only(tmp_path):
    err = _error('start: [0, 0\n', tmp_path)
    assert err.problem.startswith('not valid YAML at line 2, column 1: expected')


@pytest.mark.parametrize('key, value, field, text', [
    ('name', ['a'], 'name', 'expected a string, got a list of 1 items'),
    ('name', '../../etc/cron.d/x', 'name', 'path separators'),
    ('name', 'x' * 101, 'name', 'longer than 100'),
    ('description', {'a': 1}, 'description', 'expected a string, got a mapping'),
    ('description', 'x' * (wl.MAX_TEXT_CHARS + 1), 'description', 'longer than'),
    ('profile', ['paper'], 'profile', 'expected a string, got a list'),
    ('profile', {'a': 1}, 'profile', 'expected a string, got a mapping'),
    ('profile', 'warp', 'profile', 'expected one of paper, robot, turtlebot'),
    ('parameters', {1: 2.0}, 'parameters', 'keys must be strings, got 1'),
    ('parameters', {None: 2.0}, 'parameters', 'keys must be strings, got null'),
    ('parameters', {'k': '2'}, 'parameters.k', 'got a string of 1 characters'),
    ('parameters', {'k': 10 ** 400}, 'parameters.k', 'more than 30 digits'),
    ('parameters', [1], 'parameters', 'expected a mapping'),
    ('parameters', {'k' * 101: 1}, 'parameters', 'a key is longer than 100'),
    ('start', [10 ** 400, 0], 'start', 'more than 30 digits'),
    ('start', [math.inf, 0], 'start', 'got [inf, 0]'),
    ('start', [2e6, 0], 'start', '[-1e+06, 1e+06]'),
    ('target', [True, 0], 'target', 'got [true, 0]'),
    ('obstacle_radius', 10 ** 309, 'obstacle_radius', '> 0'),
    ('obstacle_radius', math.nan, 'obstacle_radius', 'got nan'),
    ('obstacles', {'a': 1}, 'obstacles', 'expected a list'),
    ('obstacles', [{1: 2}], 'obstacles[0]', 'keys must be strings'),
    ('max_time_s', -1, 'max_time_s', '> 0'),
    ('max_time_s', 1e9, 'max_time_s', 'more than 100000 control ticks'),
    ('max_time_s', 10 ** 400, 'max_time_s', '> 0'),
])
def test_typed_fields_name_the_field(key, value, field, text):
    data = {**GOOD, key: value}
    with pytest.raises(WorldError) as err:
        world_from_dict(data, 'w.yaml')
    assert err.value.field == field and text in err.value.problem


def test_non_string_top_level_keys_are_refused_not_a_type_error():
    with pytest.raises(WorldError, match='keys must be strings'):
        world_from_dict({**GOOD, 1: 2})


def test_horizon_cap_depends_on_the_control_rate():
    # robot profile: 20 Hz, so 5000 s is exactly 100,000 ticks; the paper profile's 100 Hz
    # allows 1000 s
    assert world_from_dict({**GOOD, 'max_time_s': 5000}).max_time_s == 5000
    with pytest.raises(WorldError, match='at most 1000 s'):
        world_from_dict({**GOOD, 'max_time_s': 5000, 'profile': 'paper'})
    with pytest.raises(WorldError, match='control ticks'):
        world_from_dict({**GOOD, 'max_time_s': 5000}, overrides={'control_rate_hz': 40})
    world = world_from_dict({**GOOD, 'max_time_s': 5000})
    with pytest.raises(WorldError, match='control ticks'):
        world.with_params(world.params.replace(control_rate_hz=40.0))


def test_horizon_among_many_obstacles_is_bounded_by_obstacle_ticks():
    # 2,000 obstacles at 20 Hz: 2e7 obstacle-ticks are 10,000 ticks, i.e. 500 s
    assert world_from_dict({**grid_world(2000), 'max_time_s': 500}).max_time_s == 500
    with pytest.raises(WorldError) as err:
        world_from_dict({**grid_world(2000), 'max_time_s': 501})
    assert err.value.field == 'max_time_s' and 'at most 500 s' in err.value.problem
    assert world_from_dict({**grid_world(200), 'max_time_s': 5000}).max_time_s == 5000


def grid_world(n: int) -> dict:
    side = math.ceil(math.sqrt(n))
    obstacles = [[2.0 + 2.0 * (k % side), 2.0 * (k // side)] for k in range(n)]
    return {**GOOD, 'start': [-3, -3], 'target': [-3, 3], 'obstacles': obstacles}


def test_obstacle_cap_is_stated_and_enforced():
    assert len(world_from_dict(grid_world(wl.MAX_OBSTACLES)).obstacles) == wl.MAX_OBSTACLES
    with pytest.raises(WorldError) as err:
        world_from_dict(grid_world(wl.MAX_OBSTACLES + 1))
    assert err.value.field == 'obstacles' and 'more than the limit of 2000' in str(err.value)


def test_ten_thousand_obstacles_stop_at_the_cap(tmp_path):
    lines = ''.join(f'  - [{2 * (k % 100)}, {2 * (k // 100)}]\n' for k in range(10_000))
    err = _error('start: [-3, -3]\ntarget: [-3, 3]\nobstacle_radius: 0.5\nobstacles:\n' + lines,
                 tmp_path)
    assert err.field == 'obstacles' and '10000 items' in err.problem


def first_overlap_by_loops(centres, radii):
    """The reference: the loop over k, then j < k, that the vectorised check replaces."""
    for k in range(len(radii)):
        for j in range(k):
            if math.hypot(*(centres[k] - centres[j])) - radii[k] - radii[j] <= 0.0:
                return f'obstacles[{k}]', f'overlaps obstacles[{j}]'
    return None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(-20, 20), st.integers(-20, 20),
                          st.sampled_from([0.25, 0.35, 0.5])), min_size=0, max_size=40))
def test_vectorised_overlap_check_finds_the_same_first_pair(disks):
    disks = [(x / 2, y / 2, r) for x, y, r in disks]
    data = {**GOOD, 'start': [100, 100], 'target': [120, 100],
            'obstacles': [{'centre': [x, y], 'radius': r} for x, y, r in disks]}
    centres = np.array([[x, y] for x, y, _ in disks], dtype=float).reshape(-1, 2)
    expected = first_overlap_by_loops(centres, [r for *_, r in disks])
    try:
        world_from_dict(data)
        found = None
    except WorldError as exc:
        found = (exc.field, exc.problem.split(' (')[0])
    assert found == expected
    small_blocks = first_overlap(centres, np.array([r for *_, r in disks]), block=7)
    assert small_blocks == (None if expected is None else tuple(
        int(text.split('[')[1].rstrip(']')) for text in expected))


@pytest.mark.parametrize('check, args, text', [
    (wl.check_text, (3, 'f'), 'expected a string, got 3'),
    (wl.check_count, ([1, 2, 3], 'f', 's', 2), '3 items, more than the limit of 2'),
    (wl.check_mapping, ({'a': 1, 'b': 2}, 'f', 's', 1), 'more than 1 keys'),
    (wl.check_positive, (0, 'f'), '> 0'),
    (wl.check_scalar_parameter, ([1], 'f'), 'got a list of 1 items'),
    (wl.check_bool, (1, 'f'), 'expected true or false, got 1'),
])
def test_reusable_checks_raise_world_errors_naming_the_field(check, args, text):
    with pytest.raises(WorldError) as err:
        check(*args)
    assert err.value.field == 'f' and text in err.value.problem


def test_reusable_checks_return_the_checked_value():
    assert wl.check_number(3, 'f', low=0.0, high=3.0) == 3.0
    assert wl.check_point([1, 2.5], 'p') == (1.0, 2.5)
    assert wl.check_scalar_parameter(True, 'p') is True
    assert wl.check_bool(False, 'p') is False
    assert wl.check_choice('b', 'f', choices={'a', 'b'}) == 'b'
    assert wl.check_horizon(10.0, 20.0, 'f') == 200
