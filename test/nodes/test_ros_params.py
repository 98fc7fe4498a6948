"""The dataclass ↔ ROS parameter bridge: declaration, start-up values, live validation."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from hybrid_nav_ros.control.params import ControllerParams, param_field, profile
from hybrid_nav_ros.errors import ParameterError
from hybrid_nav_ros.nodes.ros_params import DataclassParameters

pytestmark = pytest.mark.ros


@dataclass(frozen=True)
class _Extra:
    """A second parameter set with int, bool and str fields, as a prefix test subject."""

    count: int = param_field(3, '1', 'points per cluster', low=1, high=50)
    enabled: bool = param_field(True, '', 'switch')
    source: str = param_field('scan', '', "'scan' | 'obstacles'", dynamic=False)
    gain: float = param_field(0.5, '1', 'a gain', low=0.0, low_open=True)

    def __post_init__(self) -> None:
        if self.source not in ('scan', 'obstacles'):
            raise ParameterError('source', "must be 'scan' or 'obstacles'", self.source)


def _make(ros, overrides=(), cli_args=None) -> tuple[Node, DataclassParameters]:
    node = ros.node('bridge_test', parameter_overrides=list(overrides), cli_args=cli_args)
    return node, DataclassParameters(node)


def test_descriptors_carry_unit_range_and_read_only(ros):
    node, params = _make(ros)
    params.declare(ControllerParams())
    eta, bo, k = node.describe_parameters(['eta', 'obstacle_radius', 'k'])
    assert eta.type == ParameterType.PARAMETER_DOUBLE
    assert (eta.floating_point_range[0].from_value, eta.floating_point_range[0].to_value) == \
        (0.0, 1.0)
    assert '(0, 1)' in eta.description and eta.read_only
    assert bo.read_only and '[m]' in bo.description and not bo.floating_point_range
    assert not k.read_only and '[1/s]' in k.description and '(0, inf)' in k.description


def test_declared_values_follow_base_profile_and_overrides(ros):
    node, params = _make(ros, [Parameter('k', value=2.5), Parameter('obstacle_radius', value=0.3)])
    binding = params.declare(profile('paper'))
    assert binding.value == profile('paper', k=2.5)
    assert node.get_parameter('v_max').value == profile('paper').v_max
    assert binding.take_update() is None


def test_integer_override_for_double_is_widened(ros):
    node, params = _make(ros, [Parameter('k', value=2)])
    binding = params.declare(ControllerParams())
    assert binding.value.k == 2.0 and isinstance(binding.value.k, float)
    assert node.get_parameter('k').type_ == Parameter.Type.DOUBLE


def test_string_for_double_fails_clearly_at_start(ros):
    _, params = _make(ros, [Parameter('k', value='fast')])
    with pytest.raises(ParameterError, match="'k'.*double"):
        params.declare(ControllerParams())


def test_invalid_start_combination_raises(ros):
    _, params = _make(ros, [Parameter('lam', value=0.5)])
    with pytest.raises(ParameterError, match="'lam'"):
        params.declare(ControllerParams())


def test_params_file_with_namespaced_key(ros, tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**/bridge_test:\n  ros__parameters:\n    v_max: 0.2\n    k: 3\n'
                    '    scan.count: 7\n')
    _, params = _make(ros, cli_args=['--ros-args', '--params-file', str(path)])
    ctl = params.declare(ControllerParams())
    extra = params.declare(_Extra(), prefix='scan.')
    assert (ctl.value.v_max, ctl.value.k, extra.value.count) == (0.2, 3.0, 7)


@pytest.mark.parametrize('name, value, needle', [
    ('lam', 0.5, "'lam': needs 0 < lambda < mu - 1"),       # cross-field
    ('v_max', 1.0, "'c_min': needs c_min > v_max*dt"),     # cross-field via another field
    ('beta', 1.0, "'beta': must lie in (0, 1)"),             # open bound inside ROS range
    ('k', -1.0, "'k': must lie in (0, inf)"),
    ('k', float('nan'), "'k': must be finite"),
    ('obstacle_radius', 0.4, 'read-only'),
    ('k', True, 'Wrong parameter type'),
])
def test_bad_live_update_is_rejected_and_changes_nothing(ros, name, value, needle):
    node, params = _make(ros)
    binding = params.declare(ControllerParams())
    before = binding.value
    (result,) = node.set_parameters([Parameter(name, value=value)])
    assert not result.successful and needle in result.reason
    assert binding.value == before and binding.take_update() is None
    assert node.get_parameter(name).value == getattr(before, name)


def test_atomic_update_with_one_bad_value_changes_nothing(ros):
    node, params = _make(ros)
    binding = params.declare(ControllerParams())
    result = node.set_parameters_atomically([Parameter('k', value=2.0),
                                             Parameter('lam', value=0.3)])
    assert not result.successful and 'lam' in params.last_rejection
    assert node.get_parameter('k').value == 1.0 and binding.take_update() is None


def test_valid_live_update_is_delivered_once(ros):
    node, params = _make(ros)
    binding = params.declare(ControllerParams())
    (result,) = node.set_parameters([Parameter('v_max', value=0.35)])
    assert result.successful
    update = binding.take_update()
    assert update is not None and update.v_max == 0.35 and update == binding.value
    assert binding.take_update() is None


def test_live_integer_for_double_is_widened(ros):
    node, params = _make(ros)
    binding = params.declare(ControllerParams())
    (result,) = node.set_parameters([Parameter('k', value=2)])
    assert result.successful
    assert node.get_parameter('k').type_ == Parameter.Type.DOUBLE
    assert binding.take_update().k == 2.0


def test_prefixed_sets_live_side_by_side(ros):
    node, params = _make(ros, [Parameter('scan.source', value='obstacles')])
    ctl = params.declare(ControllerParams())
    extra = params.declare(_Extra(), prefix='scan.')
    assert extra.value.source == 'obstacles'
    count = node.describe_parameters(['scan.count'])[0]
    assert (count.integer_range[0].from_value, count.integer_range[0].to_value) == (1, 50)
    (bad,) = node.set_parameters([Parameter('scan.count', value=0)])
    assert not bad.successful
    (ok,) = node.set_parameters([Parameter('scan.enabled', value=False)])
    assert ok.successful and extra.take_update().enabled is False
    assert ctl.take_update() is None
    (ro,) = node.set_parameters([Parameter('scan.source', value='scan')])
    assert not ro.successful and 'read-only' in ro.reason


def test_invalid_string_choice_at_start_names_prefixed_field(ros):
    _, params = _make(ros, [Parameter('scan.source', value='lidar')])
    with pytest.raises(ParameterError, match="'scan.source'"):
        params.declare(_Extra(), prefix='scan.')
