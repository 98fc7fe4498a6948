"""Controller node with a global plan: Path subscription, ~/status, diagnostics, replan."""

from __future__ import annotations

import json
from test.nodes.test_controller_node import Rig, _set

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import String

from hybrid_nav_ros.nodes.controller_node import LATCHED_QOS


def _path(points, frame='odom') -> Path:
    msg = Path()
    msg.header.frame_id = frame
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


class PlanRig(Rig):
    """The controller rig plus a latched plan publisher and a ~/status recorder."""

    def __init__(self, ros, **kw) -> None:
        super().__init__(ros, **kw)
        self.plan_pub = self.probe.create_publisher(Path, 'plan', LATCHED_QOS)
        self.status: list[dict] = []
        self.probe.create_subscription(String, 'controller/status',
                                       lambda m: self.status.append(json.loads(m.data)),
                                       LATCHED_QOS)

    def plan(self, points, frame='odom') -> None:
        assert self.ros.spin_until(lambda: self.plan_pub.get_subscription_count() > 0)
        self.plan_pub.publish(_path(points, frame))


@pytest.mark.ros
def test_plan_is_followed_and_status_is_published(ros):
    rig = PlanRig(ros)
    assert rig.odom(0.0, 0.0, 0.0) is None
    rig.obstacles([])
    rig.plan([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)])
    assert ros.spin_until(lambda: rig.ctl.pipeline.goal is not None)
    cmd = rig.tick()
    assert cmd.linear.x > 0.0
    assert ros.spin_until(lambda: rig.status and rig.status[-1]['plan'])
    status = rig.status[-1]
    assert status['status'] == 'NAVIGATING' and status['goal'] == [2.0, 2.0]
    assert status['carrot_changes'] == 1 and status['recoveries'] == 0


@pytest.mark.ros
def test_plan_in_the_map_frame_is_rejected(ros):
    rig = PlanRig(ros)
    rejected = []
    real = rig.ctl.pipeline.set_plan

    def spy(*args, **kwargs):
        rejected.append(real(*args, **kwargs))
        return rejected[-1]
    rig.ctl.pipeline.set_plan = spy
    rig.plan([(0.0, 0.0), (2.0, 0.0)], frame='map')
    assert ros.spin_until(lambda: rejected)
    assert "frame 'map' is not 'odom'" in rejected[-1]
    assert rig.ctl.pipeline.goal is None


@pytest.mark.ros
def test_diagnostics_carry_status_recoveries_and_carrot_changes(ros):
    rig = PlanRig(ros)
    diags: list[DiagnosticArray] = []
    rig.probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    rig.start_moving()
    for _ in range(int(1.5 / 0.05)):
        rig.odom(0.0, 0.0, 0.0)
        rig.obstacles([])
        rig.tick()
    assert ros.spin_until(lambda: diags)
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values['status'] == 'NAVIGATING' and values['recoveries'] == '0'
    assert values['carrot_changes'] == '0' and values['mode'] == 'GO_TO_GOAL'


@pytest.mark.ros
def test_recovery_parameters_are_live(ros):
    rig = PlanRig(ros)
    assert _set(rig, 'recovery.max_recoveries', 5).successful
    assert _set(rig, 'carrot.lookahead_m', 2.0).successful
    assert not _set(rig, 'carrot.reach_radius_m', 3.0).successful     # >= lookahead_m
    rig.start_moving()
    rig.tick()
    sup = rig.ctl.pipeline.supervisor
    assert sup.recovery.params.max_recoveries == 5
    assert sup.tracker.params.lookahead_m == 2.0
