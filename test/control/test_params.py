"""Parameter dataclass: profiles, ranges and the cross-field rules of controller.md §2/§3.5."""

import math

import pytest

from hybrid_nav_ros.control.params import (PROFILES, ControllerParams, coerce_values, describe,
                                           profile)
from hybrid_nav_ros.errors import ParameterError


def test_profiles_match_spec_table():
    robot, paper = profile('robot'), profile('paper')
    assert (robot.obstacle_radius, robot.delta, robot.c0, robot.v_max, robot.dt) == \
        (0.5, 0.1, 0.6, 0.3, 0.05)
    assert (paper.obstacle_radius, paper.delta, paper.c0, paper.v_max, paper.dt) == \
        (0.3, 0.03, 0.3, 0.5, 0.01)
    assert robot.barrier_scale() == pytest.approx((0.5 + 0.6) / math.sqrt(2) - 0.6)   # 0.178
    assert paper.barrier_scale() == pytest.approx(0.0943, abs=1e-4)
    assert robot.max_reductions == 32 and robot.max_jumps_per_tick == 36
    assert robot.hysteresis == pytest.approx(1.1)
    assert set(PROFILES) >= {'robot', 'paper'}


@pytest.mark.parametrize('change, name, rule', [
    ({'lam': 0.2}, 'lam', 'mu - 1'),                       # h = 1: no hysteresis
    ({'mu': 1.0}, 'mu', 'must lie in'),
    ({'c0': 0.3}, 'c0', 'sqrt(2)'),                        # 0.8 < sqrt(2)*0.6
    ({'c_min': 0.01}, 'c_min', 'v_max*dt'),                # 0.01 < 0.3*0.05
    ({'c_min': 0.7}, 'c_min', 'c_min < c0'),
    ({'eta': 1.0}, 'eta', 'must lie in'),
    ({'beta': 0.0}, 'beta', 'must lie in'),
    ({'k': -1.0}, 'k', 'must lie in'),
    ({'v_max': math.nan}, 'v_max', 'finite'),
    ({'delta': math.inf}, 'delta', 'finite'),
])
def test_invalid_combinations_name_the_parameter_and_rule(change, name, rule):
    with pytest.raises(ParameterError) as err:
        ControllerParams().replace(**change)
    assert err.value.name == name and rule in str(err.value)


def test_coercion_and_unknown_names():
    assert coerce_values({'k': '2', 'mu': 3}) == {'k': 2.0, 'mu': 3.0}
    with pytest.raises(ParameterError, match="'kk'.*unknown"):
        coerce_values({'kk': 1})
    with pytest.raises(ParameterError, match='expected a float'):
        coerce_values({'k': 'fast'})
    with pytest.raises(ParameterError, match='expected a float'):
        coerce_values({'k': True})
    with pytest.raises(ParameterError, match='unknown profile'):
        profile('nope')


def test_metadata_covers_every_field():
    infos = describe()
    assert [i.name for i in infos] == list(ControllerParams().to_dict())
    assert all(i.unit and i.description for i in infos)
    read_only = {i.name for i in infos if not i.dynamic}
    assert {'obstacle_radius', 'c0', 'control_rate_hz'} <= read_only
    assert {'k', 'v_max', 'mu', 'lam'}.isdisjoint(read_only)


def test_unchecked_allows_deliberate_rule_breaking_only():
    p = ControllerParams.unchecked(lam=0.2)
    assert p.hysteresis == pytest.approx(1.0)
    with pytest.raises(ParameterError):
        p.validate()
