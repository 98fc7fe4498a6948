"""Controller node, REAL_WORLD R5: the ``gate.`` and ``moving.`` parameter sets, a close scan
return scaling cmd_vel, the gate figures on ``/diagnostics``, capsules and the wedge in
``~/markers`` and the capsules in ``~/state`` (in process, test-driven /clock)."""

from __future__ import annotations

import math
from test.nodes.test_controller_node import DT, V_MAX, Rig, _set, _speed

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from visualization_msgs.msg import MarkerArray


def close_return_scan() -> np.ndarray:
    """Two returns 0.3 m ahead: too few for an obstacle, within the gate's horizon."""
    ranges = np.full(360, math.inf)
    ranges[0] = ranges[1] = 0.3
    return ranges


def disk_scan(centre=(1.0, 0.1), radius=0.27) -> np.ndarray:
    ranges = np.full(360, math.inf)
    inc = 2.0 * math.pi / 360
    m = np.asarray(centre)
    for k in range(360):
        d = np.array([math.cos(k * inc), math.sin(k * inc)])
        disc = (m @ d) ** 2 - (m @ m - radius ** 2)
        if disc >= 0.0 and m @ d > 0.0:
            ranges[k] = m @ d - math.sqrt(disc)
    return ranges


@pytest.mark.ros
def test_gate_parameters_exist_and_the_stop_margin_is_checked_live(ros):
    rig = Rig(ros, source='scan')
    ctl = rig.ctl
    for name in ('gate.enabled', 'gate.horizon_s', 'gate.stop_margin_m',
                 'moving.inflation_s', 'moving.max_inflation_m', 'moving.min_speed_mps'):
        assert ctl.has_parameter(name)
    result = _set(rig, 'gate.stop_margin_m', 0.06)               # safety_margin is 0.05
    assert not result.successful and 'safety_margin' in result.reason
    assert not _set(rig, 'gate.enabled', False).successful       # read-only
    assert _set(rig, 'gate.stop_margin_m', 0.03).successful
    assert _set(rig, 'gate.horizon_s', 2.0).successful
    rig.odom(0.0, 0.0, 0.0)
    rig.goal(3.0, 0.0)
    assert rig.scan(np.full(360, math.inf)) is None
    rig.tick()
    assert ctl.pipeline.gate_params.stop_margin_m == 0.03
    assert ctl.pipeline.gate_params.horizon_s == 2.0


@pytest.mark.ros
def test_a_close_return_scales_cmd_vel_and_is_on_diagnostics(ros):
    rig = Rig(ros, source='scan')
    diags: list[DiagnosticArray] = []
    rig.probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    rig.odom(0.0, 0.0, 0.0)
    rig.goal(3.0, 0.0)
    assert rig.scan(close_return_scan()) is None
    cmd = rig.tick()
    assert 0.0 < _speed(cmd) < 0.5 * V_MAX
    assert ros.spin_until(lambda: rig.states and rig.states[-1]['gate']['interventions'] >= 1)
    assert rig.ctl.pipeline.last_command.mode == 'GO_TO_GOAL'
    for _ in range(int(1.2 / DT)):
        rig.odom(0.0, 0.0, 0.0)
        rig.scan(close_return_scan())
        rig.tick()
    assert ros.spin_until(lambda: diags)
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert int(values['gate_interventions']) >= 1
    assert 'scaled to' in values['gate_last_reason']
    assert 0.0 < float(values['gate_scale']) < 1.0


@pytest.mark.ros
def test_markers_draw_capsules_and_the_wedge_and_state_lists_capsules(ros):
    rig = Rig(ros, source='scan')
    markers: list[MarkerArray] = []
    rig.probe.create_subscription(MarkerArray, 'controller/markers', markers.append, 10)
    assert ros.spin_until(lambda: rig.ctl._marker_pub.get_subscription_count() > 0)
    rig.goal(3.0, 0.0)
    rig.odom(0.0, 0.0, 0.0)
    assert rig.scan(disk_scan()) is None
    rig.tick()
    assert ros.spin_until(lambda: markers and rig.states)
    by_ns = {}
    for m in markers[-1].markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert {'obstacles', 'wedge', 'ell'} <= set(by_ns)
    (outline,) = by_ns['obstacles']
    xs = [p.x for p in outline.points]
    assert min(xs) == pytest.approx(1.0 - 0.27 - 0.23, abs=0.05)   # ρ_i = r + 0.23 m
    state = rig.states[-1]
    (obstacle,) = state['obstacles']
    assert obstacle['half_axis'] == [0.0, 0.0] and obstacle['radius'] > 0.45
    assert state['ell_radius'] == pytest.approx(obstacle['radius'])
    assert state['ell_half_axis'] == [0.0, 0.0]


@pytest.mark.ros
def test_a_stop_margin_above_the_safety_margin_fails_at_start_naming_both(ros):
    from rclpy.parameter import Parameter

    from hybrid_nav_ros.errors import ParameterError
    from hybrid_nav_ros.nodes.controller_node import ControllerNode
    with pytest.raises(ParameterError, match=r'gate\.stop_margin_m.*safety_margin'):
        ControllerNode(context=ros.context, parameter_overrides=[
            Parameter('gate.stop_margin_m', value=0.2)])
