"""``planner`` node: global plans for a world whose map is known (the simulated worlds).

On a goal it plans, with :func:`~..planning.planner.plan_path`, from the robot's latest
odometry position (the world's start before any odometry) to the goal among the world's
obstacles, which are already inflated by the robot radius and margin, and publishes the path.
A real robot runs Nav2's ``planner_server`` instead (README "Following a global plan").

Topics (relative names): ``goal_pose`` ← geometry_msgs/PoseStamped (frame ``frame_id``),
``odom`` ← nav_msgs/Odometry, ``replan`` ← std_msgs/Empty (the controller's request after a
recovery: plan again from where the robot is now to the last goal), ``plan`` →
nav_msgs/Path in ``frame_id`` (reliable, transient local depth 1), published again every
``republish_period_s`` so a controller whose (volatile) subscription matched late still gets
it; the controller ignores a plan it already follows. A goal inside an obstacle, or one that
cannot be reached, is logged as an error and publishes nothing.

Parameters: ``world``, ``frame_id`` and ``republish_period_s`` (read-only), and PlannerParams
(``clearance_m``, ``quad_segs``, ``max_clearance_m``, ``clearance_tolerance_m``,
``max_detour``; live).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, Sequence

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Empty

from .controller_node import LATCHED_QOS
from .node_main import run_node
from .ros_params import DataclassParameters
from ..control.params import param_field
from ..planning.planner import Plan, PlannerParams, PlanningError, plan_path
from ..sim.worlds import World, load_world

NODE_NAME = 'planner'


@dataclass(frozen=True)
class PlannerNodeSettings:
    """Structural settings of the planner node (read-only)."""

    world: str = param_field(
        'robot_2_two', '', 'world file path or shipped world name whose obstacles are the map',
        dynamic=False)
    frame_id: str = param_field(
        'odom', '', 'frame of goal_pose and of the published plan', dynamic=False)
    republish_period_s: float = param_field(
        1.0, 's', 'the latest plan is published again this often (ROS time); 0 = never',
        low=0.0, high=60.0, dynamic=False)


class PlannerNode(Node):
    """Plans on goal_pose and on replan requests; publishes nav_msgs/Path on ``plan``."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self._ros_params = DataclassParameters(self)
        settings = self._ros_params.declare(PlannerNodeSettings()).value
        self._planner = self._ros_params.declare(PlannerParams())
        self.world: World = load_world(settings.world)
        self._frame = settings.frame_id
        self._position: tuple[float, float] = self.world.start
        self._goal: tuple[float, float] | None = None
        self.plans = 0
        self.last_plan: Plan | None = None
        self._plan_pub = self.create_publisher(Path, 'plan', LATCHED_QOS)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, 5)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.create_subscription(Empty, 'replan', self._on_replan, 10)
        self._last_path: Path | None = None
        if settings.republish_period_s > 0.0:
            self.create_timer(settings.republish_period_s, self._republish)
        self.get_logger().info(f'planning on world {self.world.name!r}: '
                               f'{len(self.world.obstacles)} obstacles')

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self._position = (p.x, p.y)

    def _on_goal(self, msg: PoseStamped) -> None:
        if msg.header.frame_id != self._frame:
            self.get_logger().warning(f"goal rejected: frame '{msg.header.frame_id}' is not "
                                      f"'{self._frame}'")
            return
        self._goal = (msg.pose.position.x, msg.pose.position.y)
        self._plan('goal')

    def _on_replan(self, _msg: Empty) -> None:
        if self._goal is None:
            self.get_logger().warning('replan requested before any goal: ignored')
            return
        self._plan('replan')

    def _plan(self, why: str) -> None:
        update = self._planner.take_update()
        params = update if update is not None else self._planner.value
        try:
            plan = plan_path(self._position, self._goal, self.world.obstacles, params)
        except PlanningError as err:
            self.get_logger().error(f'{why}: {err}')
            return
        self.last_plan = plan
        self.plans += 1
        self._last_path = self.path_message(plan.points)
        self._plan_pub.publish(self._last_path)
        self.get_logger().info(f'{why}: plan of {len(plan.points)} points, {plan.length:.2f} m, '
                               f'clearance {plan.clearance_m:g} m')

    def _republish(self) -> None:
        if self._last_path is not None:
            self._plan_pub.publish(self._last_path)

    def path_message(self, points: Sequence[Sequence[float]]) -> Path:
        """nav_msgs/Path in ``frame_id``, stamped now, identity orientations."""
        msg = Path()
        msg.header.frame_id = self._frame
        msg.header.stamp = self.get_clock().now().to_msg()
        for x, y in points:
            pose = PoseStamped()
            pose.header = msg.header
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        return msg


def main(args: list[str] | None = None) -> int:
    """Console script ``planner``."""
    return run_node(NODE_NAME, PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
