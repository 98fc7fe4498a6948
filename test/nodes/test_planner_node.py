"""planner node in-process: plans on goal_pose from the latest odometry, replans on request."""

from __future__ import annotations

from test.nodes.test_multiprocess import goal_message

import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from std_msgs.msg import Empty

from hybrid_nav_ros.nodes.controller_node import LATCHED_QOS
from hybrid_nav_ros.nodes.planner_node import PlannerNode
from hybrid_nav_ros.sim.worlds import load_world

pytestmark = pytest.mark.ros


@pytest.fixture
def rig(ros, tmp_path):
    world = tmp_path / 'wall.yaml'
    # A wall of touching-but-disjoint disks across the line from (0, 0) to (4, 0).
    world.write_text(yaml.safe_dump({
        'start': [0.0, 0.0], 'target': [4.0, 0.0], 'obstacle_radius': 0.3,
        'obstacles': [[2.0, 0.61 * k] for k in range(-2, 3)]}))
    planner = ros.add(PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('world', value=str(world))]))
    probe = ros.node('probe')
    plans: list[Path] = []
    probe.create_subscription(Path, 'plan', plans.append, LATCHED_QOS)
    pubs = {'goal': probe.create_publisher(PoseStamped, 'goal_pose', 5),
            'odom': probe.create_publisher(Odometry, 'odom', 10),
            'replan': probe.create_publisher(Empty, 'replan', 10)}
    return ros, planner, plans, pubs, load_world(world)


def test_goal_gives_a_plan_round_the_wall_in_odom(rig):
    ros, planner, plans, pubs, world = rig
    assert ros.spin_until(lambda: pubs['goal'].get_subscription_count() > 0)
    pubs['goal'].publish(goal_message((4.0, 0.0)))
    assert ros.spin_until(lambda: plans)
    path = plans[-1]
    assert path.header.frame_id == 'odom' and len(path.poses) >= 3
    first, last = path.poses[0].pose.position, path.poses[-1].pose.position
    assert (first.x, first.y) == world.start and (last.x, last.y) == (4.0, 0.0)
    assert max(abs(p.pose.position.y) for p in path.poses) > 2 * 0.61 + 0.3


def test_replan_starts_from_the_latest_odometry(rig):
    ros, planner, plans, pubs, _ = rig
    assert ros.spin_until(lambda: pubs['goal'].get_subscription_count() > 0)
    pubs['goal'].publish(goal_message((4.0, 0.0)))
    assert ros.spin_until(lambda: plans)
    odom = Odometry()
    odom.header.frame_id = 'odom'
    odom.pose.pose.position.x, odom.pose.pose.position.y = 1.0, 2.5
    pubs['odom'].publish(odom)
    assert ros.spin_until(lambda: planner._position == (1.0, 2.5))
    pubs['replan'].publish(Empty())
    assert ros.spin_until(lambda: len(plans) >= 2)
    start = plans[-1].poses[0].pose.position
    assert (start.x, start.y) == (1.0, 2.5) and planner.plans == 2


def test_goal_inside_an_obstacle_publishes_nothing(rig):
    ros, planner, plans, pubs, _ = rig
    assert ros.spin_until(lambda: pubs['goal'].get_subscription_count() > 0)
    pubs['goal'].publish(goal_message((2.0, 0.05)))
    ros.spin_for(0.5)
    assert not plans and planner.plans == 0
