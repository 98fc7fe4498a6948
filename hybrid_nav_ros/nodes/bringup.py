"""``bringup``: simulator + range_sensor + controller in one process, one run on one world.

Usage::

    bringup WORLD [--profile NAME] [--set NAME=VALUE ...] [--source scan|obstacles]
            [--timeout S] [--real-time-factor F] [--stamped] [--plot PATH] [--json]
            [--robot-model holonomic|unicycle] [--mapping lookahead|heading]
            [--planner] [--ros-args ...]

``--planner`` adds the ``planner`` node (:mod:`.planner_node`) on the same world: it answers the
goal with a global plan (nav_msgs/Path on ``plan``) that the controller follows with its
carrot, and replans on the controller's ``replan`` requests.

Robot model: the point mass (``holonomic``), or a differential-drive base (``unicycle``,
controller.md §7) whose controller maps u to (v, ω) by ``--mapping``; the simulator then
checks body contact and the robot starts facing the target. The default is the model of the world's
profile (``unicycle`` for the ``turtlebot`` profile of the turtlebot_* worlds, else
``holonomic``), e.g. ``bringup turtlebot_2_two --mapping heading``.

The three nodes of the ROS loop run on one ``SingleThreadedExecutor`` with a fourth node,
``bringup`` (:class:`RunMonitor`), which publishes the world's target once on ``goal_pose``
and watches the run. Every node but the simulator has ``use_sim_time:=true``; the simulator
owns simulated time and publishes ``/clock``. The controller gets the world's parameters
(profile, the world's own overrides and ``--set``) as ROS parameter overrides, so the ROS
loop runs exactly the configuration that ``hybrid-nav run`` simulates offline.

The run stops when the controller's ``~/state`` says REACHED, JUMP_LIMIT or FAILED (its
supervisor gave up after ``recovery.max_recoveries`` back-offs; BLOCKED ends the run only when
recovery is off, ``max_recoveries`` 0, since otherwise the supervisor backs off and goes on, as
offline), when the simulator's ``~/collisions`` reports a collision, or when ``--timeout``
seconds of simulated time (default: the world's ``max_time_s``) have passed. It then prints
the summary of
``hybrid-nav run`` (same keys, :meth:`RunResult.summary`; ``--json`` for the JSON object),
built from the controller's state messages (every jump of every tick from their ``events``
lists; q switches and escapes by the offline definitions) and the simulator's true path
length and least clearance. Exit code 0 when the target was reached, 1 otherwise, 2 for bad
arguments, parameters or worlds.

Arguments after ``--ros-args`` apply to every node (e.g. ``-r __ns:=/robot1``); explicit
settings of this tool (use_sim_time, world, ...) take precedence over ``-p`` values.
Extra nodes, e.g. a bag recorder, plug in through the ``extra_nodes`` argument of :func:`run`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from std_msgs.msg import String, UInt32

from .controller_node import ControllerNode
from .planner_node import PlannerNode
from .node_main import init_ros
from .range_sensor_node import RangeSensorNode
from .recorder_node import recorder_factory, replay_hint
from .simulator_node import LATCHED, SimulatorNode
from ..bags import timestamped_bag_path
from ..control.automaton import JUMP_KINDS, HybridState, JumpEvent, Mode, TickResult
from ..control.params import describe, robot_model_of
from ..control.pipeline import FAILED, ROBOT_MODELS
from ..control.unicycle_mapping import MAPPINGS
from ..errors import HybridNavError
from ..sim.closed_loop import RunResult, Trajectory, count_q_changes
from ..sim.raycast import RangeSensorParams
from ..sim.worlds import World, load_world
from ..tools.cli_input import check_run_horizon, finite_float, plot_path
from ..tools.offline import add_parameter_options, parse_overrides, summary_line, write_plot

#: Modes of ``~/state`` that end a run (and BLOCKED when the controller has no recovery).
TERMINAL_MODES = (Mode.REACHED.value, Mode.JUMP_LIMIT.value, FAILED)
#: With the planner the controller holds still this long [s] after the goal for its plan
#: (``carrot.plan_wait_s``): planning takes 0.1 s, the latched plan's discovery longer.
PLAN_WAIT_S = 5.0
#: Modes the controller reports before it has a goal (not part of the run's trajectory).
NO_GOAL_MODES = (None, 'IDLE')
#: Modes of a tick in which the automaton ran (not STOPPED/IDLE).
AUTOMATON_MODES = tuple(m.value for m in Mode)
#: Wall-clock cap on one run, far above any shipped world at real_time_factor >= 1.
WALL_LIMIT_S = 600.0
#: Largest --real-time-factor (beyond it the simulator's timer cannot keep up anyway).
MAX_REAL_TIME_FACTOR = 1000.0
#: Executor rounds after the run ends, so extra nodes (the recorder) receive the terminal
#: ``~/state`` and the zero command that were published last.
DRAIN_ROUNDS = 20

#: A factory for an extra node of the run (e.g. a recorder): (context, world) -> Node.
NodeFactory = Callable[[Context, World], Node]


def build_parser() -> argparse.ArgumentParser:
    """Command line of ``bringup`` (``--ros-args`` is removed before parsing)."""
    parser = argparse.ArgumentParser(
        prog='bringup', description='Run simulator, range_sensor and controller in one '
        'process on a world until the target is reached, blocked, a collision or a timeout.')
    parser.add_argument('world', help='world YAML path, or the name of a shipped world')
    add_parameter_options(parser)
    parser.add_argument('--source', choices=('scan', 'obstacles'), default='scan',
                        help='controller obstacle input: LaserScan on scan (default) or the '
                        'PoseArray on obstacles')
    parser.add_argument('--timeout', type=finite_float(0.0, low_open=True), default=None,
                        metavar='S', help='simulated seconds before giving up (default: the '
                        'world\'s max_time_s)')
    parser.add_argument('--real-time-factor', type=finite_float(0.0, MAX_REAL_TIME_FACTOR,
                                                                low_open=True),
                        default=1.0, metavar='F',
                        help='simulated seconds per wall second (default 1; e.g. 5 for a '
                        'quick headless run)')
    parser.add_argument('--stamped', action='store_true',
                        help='cmd_vel as TwistStamped on simulator and controller')
    parser.add_argument('--plot', metavar='PATH', type=plot_path,
                        help='write the paper-style figure here')
    parser.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    parser.add_argument('--robot-model', choices=ROBOT_MODELS, default=None,
                        help='holonomic point mass or unicycle (differential drive, '
                        'controller.md §7); '
                        'default: the world profile\'s (unicycle for turtlebot)')
    parser.add_argument('--mapping', choices=MAPPINGS, default='lookahead',
                        help='unicycle: u -> (v, omega) by the look-ahead point (default) or '
                        'heading alignment')
    parser.add_argument('--record', default='bags', metavar='DIR',
                        help='record the run to DIR/<world>_<date>_<time> (default: bags)')
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')
    parser.add_argument('--planner', action='store_true',
                        help='add the planner node: the controller follows its global plan')
    return parser


@dataclass
class RunOptions:
    """What one bringup run does besides the world itself."""

    source: str = 'scan'
    timeout_s: float | None = None
    real_time_factor: float = 1.0
    stamped: bool = False
    robot_model: str | None = None       # None: the world profile's (robot_model_of)
    mapping: str = 'lookahead'           # unicycle only
    planner: bool = False                # add the planner node (global plan)

    def __post_init__(self) -> None:
        if self.source not in ('scan', 'obstacles'):
            raise HybridNavError(f'source must be scan or obstacles, got {self.source!r}')
        if self.robot_model not in (None, *ROBOT_MODELS):
            raise HybridNavError(f'robot model must be one of {ROBOT_MODELS}, got '
                                 f'{self.robot_model!r}')
        if self.mapping not in MAPPINGS:
            raise HybridNavError(f'mapping must be one of {MAPPINGS}, got {self.mapping!r}')
        if self.timeout_s is not None and not (math.isfinite(self.timeout_s)
                                               and self.timeout_s > 0.0):
            raise HybridNavError(f'--timeout must be a finite number > 0, got {self.timeout_s}')
        if not (math.isfinite(self.real_time_factor) and self.real_time_factor > 0.0):
            raise HybridNavError('--real-time-factor must be a finite number > 0, got '
                                 f'{self.real_time_factor}')

    def model_for(self, world: World) -> str:
        """The robot model of a run on ``world``: the option, else the profile's."""
        return self.robot_model if self.robot_model is not None else robot_model_of(
            world.profile)


@dataclass
class _Outcome:
    """What the monitor has seen so far."""

    final_mode: str | None = None
    collided: bool = False
    end_t: float | None = None
    trajectory: Trajectory = field(default_factory=Trajectory)
    jumps: dict[str, int] = field(default_factory=lambda: {k: 0 for k in JUMP_KINDS})
    escapes: int = 0
    q_switches: int = 0


class RunMonitor(Node):
    """Node ``bringup``: sends the goal, records ``controller/state``, decides the end."""

    def __init__(self, world: World, timeout_s: float, *, recovers: bool = True,
                 goal_listeners: int = 1, **node_kwargs: Any) -> None:
        super().__init__('bringup', **node_kwargs)
        self.world = world
        self.timeout_s = timeout_s
        self.goal_listeners = goal_listeners     # the controller, and the planner if any
        #: Modes that end the run: BLOCKED too when the controller never recovers from it.
        self.terminal_modes = (TERMINAL_MODES if recovers
                               else (*TERMINAL_MODES, Mode.BLOCKED.value))
        self.outcome = _Outcome()
        self._goal_sent = False
        self._last_q: int | None = None          # q after the latest automaton tick
        self._last_mode: Mode | None = None      # mode of the latest automaton tick
        self._goal_pub = self.create_publisher(PoseStamped, 'goal_pose', 5)
        self.create_subscription(String, 'controller/state', self._on_state, 50)
        self.create_subscription(UInt32, 'simulator/collisions', self._on_collisions, LATCHED)

    @property
    def done(self) -> bool:
        """True once an end condition holds (see the module docstring)."""
        out = self.outcome
        if out.final_mode is not None or out.collided:
            return True
        if self.now_s() >= self.timeout_s:
            out.end_t = self.now_s()
            return True
        return False

    def now_s(self) -> float:
        """Simulated time [s] (this node follows /clock)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def send_goal_when_heard(self) -> None:
        """Publish the world's target once the controller (and the planner, if any)
        subscribe to goal_pose (volatile: a late planner would never plan)."""
        if self._goal_sent or self._goal_pub.get_subscription_count() < self.goal_listeners:
            return
        msg = PoseStamped()
        msg.header.frame_id = 'odom'
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = self.world.target
        msg.pose.orientation.w = 1.0
        self._goal_pub.publish(msg)
        self._goal_sent = True

    def _on_collisions(self, msg: UInt32) -> None:
        if msg.data > 0 and not self.outcome.collided:
            self.outcome.collided = True
            self.outcome.end_t = self.now_s()

    def _on_state(self, msg: String) -> None:
        state = json.loads(msg.data)
        if state.get('mode') in NO_GOAL_MODES or self.outcome.final_mode is not None:
            return
        self._record(state)
        if state['mode'] in self.terminal_modes:
            self.outcome.final_mode = state['mode']
            self.outcome.end_t = state['t']

    def _record(self, state: dict) -> None:
        """One controller tick into the trajectory, jump counts, escapes and q switches.

        Jumps come from the tick's ``events`` list, so a tick with several jumps counts each;
        q switches and ESCAPE episodes follow the offline definitions
        (:func:`~..sim.closed_loop.count_q_changes`, docs/design.md) over the ticks the
        automaton ran (a STOPPED tick runs none and changes neither q nor the mode).
        """
        out, traj = self.outcome, self.outcome.trajectory
        x = tuple(state['x']) if state.get('x') is not None else (math.nan, math.nan)
        events = [_jump_event(e, self.world) for e in state.get('events', [])]
        for event in events:
            out.jumps[event.kind] = out.jumps.get(event.kind, 0) + 1
            traj.events.append((event, x))
        if state['mode'] in AUTOMATON_MODES:
            tick = TickResult(tuple(state['u']), Mode(state['mode']),
                              _hybrid_state(state, self.world), events)
            out.q_switches += count_q_changes(self._last_q, tick)
            out.escapes += int(tick.mode == Mode.ESCAPE and self._last_mode != Mode.ESCAPE)
            self._last_q, self._last_mode = tick.state.q, tick.mode
        traj.t.append(state['t'])
        traj.j.append(len(traj.events))
        traj.x.append(x)
        traj.q.append(state['q'])
        traj.p.append(state['p'])
        traj.c.append(state['c'])
        potential = state.get('potential')     # None: no automaton tick, or V_q = ∞
        traj.potential.append(math.nan if potential is None else float(potential))
        traj.potential_next.append(math.nan)
        traj.mode.append(state['mode'])
        traj.u.append(tuple(state['u']))


def _hybrid_state(state: dict, world: World) -> HybridState:
    """The discrete state of a ``~/state`` message or event (ℓ's radius is the world's b_o)."""
    ell = state.get('ell')
    return HybridState(q=state['q'], p=state['p'], c=state['c'], ell_id=state.get('ell_id'),
                       ell=None if ell is None else tuple(ell),
                       ell_radius=world.params.obstacle_radius)


def _jump_event(event: dict, world: World) -> JumpEvent:
    """A jump of the ``events`` list of ``~/state`` (see ControlPipeline.state_dict)."""
    return JumpEvent(event['kind'], event['t'], _hybrid_state(event['before'], world),
                     _hybrid_state(event['after'], world))


def controller_overrides(world: World, options: RunOptions) -> list[Parameter]:
    """The controller's parameters for ``world``: profile, every field, source, cmd_vel type."""
    values = [Parameter('profile', value=world.profile)]
    values += [Parameter(name, value=float(v)) for name, v in world.params.to_dict().items()]
    values += [Parameter('obstacle_source', value=options.source),
               Parameter('enable_stamped_cmd_vel', value=options.stamped),
               Parameter('use_sim_time', value=True)]
    if options.planner:
        values.append(Parameter('carrot.plan_wait_s', value=PLAN_WAIT_S))
    return values + robot_overrides(world, options)


def robot_overrides(world: World, options: RunOptions) -> list[Parameter]:
    """``robot_model`` (and the unicycle's mapping), the same for controller and simulator."""
    model = options.model_for(world)
    values = [Parameter('robot_model', value=model)]
    if model == 'unicycle':
        values.append(Parameter('unicycle.mapping', value=options.mapping))
    return values


def start_yaw(world: World, robot_model: str) -> float:
    """Initial heading: the unicycle faces the target (as offline), the point mass 0."""
    if robot_model != 'unicycle':
        return 0.0
    return math.atan2(world.target[1] - world.start[1], world.target[0] - world.start[0])


def scan_rate_hz(world: World) -> float:
    """One scan per control tick (capped at the sensor's 100 Hz).

    controller.md §5.3's discrete-time safety assumes the obstacles are measured every tick; with a
    10 Hz scan the paper profile (100 Hz, 0.5 m/s, c_min = 1 cm) moves 5 cm between scans and
    can enter a disk before it sees it.
    """
    highest = next(i.high for i in describe(RangeSensorParams) if i.name == 'scan_rate_hz')
    return min(world.params.control_rate_hz, highest)


def make_nodes(context: Context, world: World, options: RunOptions) -> list[Node]:
    """Simulator, range sensor and controller configured for one run of ``world``."""
    world_file = Parameter('world', value=world.source)
    sim_time = Parameter('use_sim_time', value=True)
    simulator = SimulatorNode(context=context, parameter_overrides=[
        world_file, Parameter('use_sim_time', value=False),
        Parameter('real_time_factor', value=options.real_time_factor),
        Parameter('enable_stamped_cmd_vel', value=options.stamped),
        Parameter('start_yaw_rad', value=start_yaw(world, options.model_for(world))),
        *robot_overrides(world, options)])
    sensor = RangeSensorNode(context=context, parameter_overrides=[
        world_file, sim_time, Parameter('scan_rate_hz', value=scan_rate_hz(world))])
    controller = ControllerNode(context=context,
                                parameter_overrides=controller_overrides(world, options))
    nodes = [simulator, sensor, controller]
    if options.planner:
        nodes.append(PlannerNode(context=context, parameter_overrides=[world_file, sim_time]))
    return nodes


def run(world: World, options: RunOptions, context: Context, *,
        extra_nodes: Sequence[NodeFactory] = ()) -> RunResult:
    """One closed-loop run of ``world`` in ``context`` (already initialised); see module doc.

    ``extra_nodes`` are built after the loop's nodes, spun with them and destroyed at the
    end (the hook for recording a bag). KeyboardInterrupt (SIGINT/SIGTERM in :func:`main`)
    ends the run early; the result then says not reached.
    """
    timeout = world.max_time_s if options.timeout_s is None else options.timeout_s
    nodes = make_nodes(context, world, options)
    simulator, controller = nodes[0], nodes[2]
    recovers = controller.pipeline.supervision.recovery.max_recoveries > 0
    monitor = RunMonitor(world, timeout, recovers=recovers,
                         goal_listeners=2 if options.planner else 1, context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
    nodes += [monitor] + [factory(context, world) for factory in extra_nodes]
    executor = SingleThreadedExecutor(context=context)
    # The executor serves nodes in the order added, once per wait. The simulator goes last,
    # so each round first lets every consumer take the previous step's messages and only
    # then steps again: no backlog builds up when the machine cannot keep up with the
    # requested real_time_factor, and the loop's latency stays at about one step.
    for node in nodes[1:] + nodes[:1]:
        executor.add_node(node)
    wall_end = time.monotonic() + WALL_LIMIT_S
    try:
        while not monitor.done and time.monotonic() < wall_end:
            monitor.send_goal_when_heard()
            executor.spin_once(timeout_sec=0.05)
    except KeyboardInterrupt:
        monitor.get_logger().warning('interrupted: stopping the run')
    finally:
        controller.publish_stop()
        for _ in range(DRAIN_ROUNDS):      # let the recorder take the final state and zero
            executor.spin_once(timeout_sec=0.01)
        end_t = monitor.outcome.end_t if monitor.outcome.end_t is not None else monitor.now_s()
        result = _result(world, monitor.outcome, simulator, end_t,
                         _controller_name(world, options))
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
    return result


def _controller_name(world: World, options: RunOptions) -> str:
    """``hybrid-ros``, or ``hybrid-ros-unicycle-<mapping>``."""
    if options.model_for(world) == 'unicycle':
        return f'hybrid-ros-unicycle-{options.mapping}'
    return 'hybrid-ros'


def _result(world: World, out: _Outcome, simulator: SimulatorNode, end_t: float,
            controller: str) -> RunResult:
    """RunResult with the summary fields of ``hybrid-nav run`` (true path from the simulator).

    For the unicycle, ``min_clearance_m`` and ``collided`` are about the robot body.
    """
    truth = simulator.sim
    return RunResult(
        world=world.name, controller=controller, reached=out.final_mode == Mode.REACHED.value,
        collided=out.collided or truth.collisions > 0,
        blocked=out.final_mode in (Mode.BLOCKED.value, FAILED), time_s=end_t,
        path_length_m=truth.path_length_m, min_clearance_m=truth.min_clearance_m,
        jumps=out.jumps, escapes=out.escapes, q_switches=out.q_switches, noise_sigma=0.0,
        seed=None, trajectory=out.trajectory)


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``bringup`` (see the module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(remove_ros_args(['bringup', *argv])[1:])
    except SystemExit as exc:           # argparse: 2 on a bad flag (named), 0 on --help
        return int(exc.code or 0)
    try:
        options = RunOptions(args.source, args.timeout, args.real_time_factor, args.stamped,
                             args.robot_model, args.mapping, args.planner)
        world = load_world(args.world, args.profile, parse_overrides(args.overrides))
        check_run_horizon(args.timeout, world.params.control_rate_hz, '--timeout',
                          len(world.obstacles))
    except HybridNavError as err:
        print(f'bringup: {err}', file=sys.stderr)
        return 2
    context = Context()
    init_ros(['bringup', *argv], context)
    bag = None if args.no_record else timestamped_bag_path(args.record, world.name)
    try:
        result = run(world, options, context,
                     extra_nodes=[] if bag is None else [recorder_factory(bag)])
    except HybridNavError as err:
        print(f'bringup: {err}', file=sys.stderr)
        return 2
    finally:
        rclpy.try_shutdown(context=context)
    _report(result, world, args)
    if bag is not None:
        print(replay_hint(bag, world.params, options.source), file=sys.stderr)
    return 0 if result.reached else 1


def _report(result: RunResult, world: World, args: argparse.Namespace) -> None:
    """Optional figure, then the summary line or JSON object on stdout."""
    if args.plot:
        try:
            write_plot(result, world, args.plot, '--plot')
        except HybridNavError as err:
            print(f'bringup: {err}', file=sys.stderr)
    print(json.dumps(result.summary()) if args.json else summary_line(result))


if __name__ == '__main__':
    sys.exit(main())
