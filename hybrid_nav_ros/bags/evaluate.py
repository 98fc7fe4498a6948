"""Offline re-evaluation of a recorded run: the bag's inputs through :class:`ControlPipeline`.

The controller node does exactly this between messages: ``on_odom``/``on_scan``/
``on_obstacles``/``set_goal`` on receipt (ROS time of receipt), ``step(t)`` on each timer
tick, publishing ``cmd_vel`` then ``~/state`` (whose ``t`` is the tick's ROS time). Here:

* Ticks: each recorded ``cmd_vel`` marks one tick. The inputs before it are those the node
  had: the recorded ``~/state`` names the header stamp of the latest odom, scan and
  obstacles message of each tick and the newest pose the node held when it placed its latest
  scan (``input_stamps``), so the replay follows the node's own order even where the recorder's
  log order differs (a recorder on sim time logs a step late and batches its callbacks).
  Bags without ``input_stamps`` use the log order: inputs logged before a ``cmd_vel`` were
  seen before that tick. When the bag has no ``cmd_vel``, or ``control_rate_hz`` was
  changed, ticks fall on a grid of 1/control_rate_hz from the first odometry.
* Times: node ROS time = log time + offset, the offset being the median of
  ``state.t - log time`` over the recorded ``controller/state`` messages (0 without them), so
  bags logged in wall time from a controller on sim time line up.
* Goal: recorded ``goal_pose`` messages; a goal the node had from its parameters appears only
  in ``state.goal`` and is applied before the first tick.
* Robot model: by default the recorded controller's own (:data:`RECORDED`): a unicycle
  controller (``robot_model:=unicycle``, e.g. ``bringup turtlebot_*``) writes its
  UnicycleParams in every ``~/state`` (``unicycle``), and evaluate re-runs the same mapping
  and limits, so the bag alone decides how it is re-evaluated. Bags from before that entry
  have only ``point``/``twist``; then the mapping follows from ``|point - x|`` (0: heading,
  else lookahead with that l) and the other UnicycleParams are the defaults. Without
  ``~/state`` (or without those entries) the run is evaluated as the holonomic point mass.
  Commands are compared as (vx, vy, ωz): for the point mass ωz is 0 on both sides, for the
  unicycle the difference adds |Δω| [rad/s] to the |Δv| [m/s].

This is open loop: with other parameters, the robot path stays the recorded one, so the
report says what the controller would have commanded along it, tick by tick.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import BagTopicError
from .reader import BagMessage, BagReader, header_stamp_ns
from ..control.params import ControllerParams
from ..control.pipeline import ControlPipeline, SafetyParams, yaw_from_quaternion
from ..control.unicycle_mapping import UnicycleParams
from ..errors import ParameterError
from ..perception.scan import ScanParams

ROLES = ('odom', 'scan', 'obstacles', 'goal_pose', 'cmd_vel', 'controller/state')
#: Inputs whose header stamps the controller reports in ``~/state`` (``input_stamps``).
STAMPED_INPUTS = ('odom', 'scan', 'obstacles')
#: Recorded and recomputed control rates closer than this are "the same" (ticks follow cmd_vel).
RATE_MATCH = 0.02
#: ``robot`` of :func:`evaluate_bag`: the model the recorded controller reported.
RECORDED = 'recorded'
#: ``robot`` of :func:`evaluate_bag`: the holonomic point mass, whatever was recorded.
HOLONOMIC = 'holonomic'
#: A recorded |point - x| below this [m] is the heading mapping's l = 0 (float round-off).
POINT_OFFSET_ZERO = 1e-9


@dataclass
class Tick:
    """One control tick: recorded and recomputed command and mode."""

    t: float                               # node ROS time [s]
    recomputed: tuple[float, float]
    mode: str
    events: list[str]
    recorded: tuple[float, float] | None = None
    recorded_mode: str | None = None
    position: tuple[float, float] | None = None
    recomputed_wz: float = 0.0             # ω [rad/s]: 0 for the point mass
    recorded_wz: float = 0.0


@dataclass
class Evaluation:
    """The report of ``hybrid-nav evaluate``; see :meth:`as_dict` for its fields."""

    bag: str
    ticks: list[Tick]
    tick_source: str
    tolerance: float
    path: np.ndarray                        # (n, 2) recorded odom positions
    detections: np.ndarray                  # (m, 2) obstacle centres the controller saw
    target: tuple[float, float] | None
    min_scan_range_m: float
    clock_offset_s: float = 0.0             # node ROS time - bag log time
    recorded_jumps: Counter = field(default_factory=Counter)
    robot: UnicycleParams | None = None     # the model re-run: None = holonomic point mass

    # -- command comparison ---------------------------------------------------------------
    def _diffs(self) -> np.ndarray:
        pairs = [(k, t) for k, t in enumerate(self.ticks) if t.recorded is not None]
        return np.array([[k, math.hypot(t.recomputed[0] - t.recorded[0],
                                        t.recomputed[1] - t.recorded[1],
                                        t.recomputed_wz - t.recorded_wz)] for k, t in pairs]
                        ).reshape(-1, 2)

    def command_difference(self) -> dict[str, Any]:
        """Max and RMS |(vx, vy, ωz) recomputed - recorded| and the first tick above tolerance.

        m/s for the point mass (ωz = 0); the unicycle's |Δω| [rad/s] is part of the norm.
        """
        d = self._diffs()
        if not len(d):
            return {'compared_ticks': 0, 'max': None, 'rms': None, 'first_divergence': None}
        above = np.nonzero(d[:, 1] > self.tolerance)[0]
        first = None
        if len(above):
            tick = self.ticks[int(d[above[0], 0])]
            first = {'t_s': tick.t - self.ticks[0].t, 'recorded': list(tick.recorded),
                     'recomputed': list(tick.recomputed), 'recorded_wz': tick.recorded_wz,
                     'recomputed_wz': tick.recomputed_wz, 'recorded_mode': tick.recorded_mode,
                     'recomputed_mode': tick.mode}
        return {'compared_ticks': len(d), 'max': float(d[:, 1].max()),
                'rms': float(np.sqrt(np.mean(d[:, 1] ** 2))), 'first_divergence': first}

    def mode_sequences(self) -> dict[str, list[str]]:
        """Run-length-compressed mode sequences, recorded (if any) and recomputed."""
        out = {'recomputed': _runs([t.mode for t in self.ticks])}
        recorded = [t.recorded_mode for t in self.ticks if t.recorded_mode is not None]
        if recorded:
            out['recorded'] = _runs(recorded)
        return out

    # -- run metrics ------------------------------------------------------------------------
    def jumps(self) -> dict[str, int]:
        """Recomputed jumps by kind."""
        counts = Counter(kind for t in self.ticks for kind in t.events)
        return {k: counts.get(k, 0) for k in ('D1a', 'D1b', 'D2', 'D3')}

    def time_to_goal(self, recorded: bool = False) -> float | None:
        """Seconds from the first tick to the first REACHED tick (None if never)."""
        for t in self.ticks:
            mode = t.recorded_mode if recorded else t.mode
            if mode == 'REACHED':
                return t.t - self.ticks[0].t
        return None

    def path_length(self) -> float:
        """Length of the recorded odometry path [m]."""
        if len(self.path) < 2:
            return 0.0
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))

    def robot_model(self) -> dict[str, Any]:
        """The robot model re-run: ``{'model': 'holonomic'}`` or the unicycle and its mapping."""
        if self.robot is None:
            return {'model': HOLONOMIC}
        return {'model': 'unicycle', 'mapping': self.robot.mapping,
                'point_offset_m': self.robot.point_offset}

    def as_dict(self) -> dict[str, Any]:
        """JSON of ``hybrid-nav evaluate --json``."""
        return {
            'bag': self.bag, 'ticks': len(self.ticks), 'tick_source': self.tick_source,
            'robot': self.robot_model(),
            'tolerance': self.tolerance, 'commands': self.command_difference(),
            'modes': self.mode_sequences(),
            'metrics': {
                'path_length_m': self.path_length(),
                'min_scan_range_m': (self.min_scan_range_m
                                     if math.isfinite(self.min_scan_range_m) else None),
                'jumps': self.jumps(),
                'recorded_jumps': dict(self.recorded_jumps),
                'time_to_goal_s': self.time_to_goal(),
                'recorded_time_to_goal_s': self.time_to_goal(recorded=True),
            },
        }

    def text(self) -> str:
        """Human-readable report."""
        d = self.as_dict()
        c, m = d['commands'], d['metrics']
        robot = d['robot']
        lines = [f'bag {self.bag}: {len(self.ticks)} ticks ({self.tick_source}), robot '
                 + ('holonomic' if self.robot is None else
                    f'unicycle ({robot["mapping"]}, l = {robot["point_offset_m"]:g} m; '
                    'commands compared as (v, omega))')]
        if c['compared_ticks']:
            lines.append(f'commands vs recorded cmd_vel over {c["compared_ticks"]} ticks: '
                         f'max {c["max"]:.3g} m/s, RMS {c["rms"]:.3g} m/s')
            div = c['first_divergence']
            lines.append('first divergence (> {:g} m/s): {}'.format(
                self.tolerance, 'none' if div is None else
                f't = {div["t_s"]:.3f} s, recorded {_vec(div["recorded"])} '
                f'({div["recorded_mode"]}) vs recomputed {_vec(div["recomputed"])} '
                f'({div["recomputed_mode"]})'))
        else:
            lines.append('no recorded cmd_vel to compare with')
        for name, seq in d['modes'].items():
            lines.append(f'modes {name:10s}: {" > ".join(seq)}')
        lines.append(f'path {m["path_length_m"]:.3f} m, min scan range '
                     f'{_num(m["min_scan_range_m"])} m, jumps {m["jumps"]}, time to goal '
                     f'{_num(m["time_to_goal_s"])} s (recorded '
                     f'{_num(m["recorded_time_to_goal_s"])} s)')
        return '\n'.join(lines)


def evaluate_bag(path: str | Path, params: ControllerParams,
                 scan_params: ScanParams | None = None, safety: SafetyParams | None = None,
                 tolerance: float = 1e-3,
                 robot: UnicycleParams | str = RECORDED,
                 topics: dict[str, str] | None = None, namespace: str | None = None
                 ) -> Evaluation:
    """Re-run the controller on the bag's inputs (see module docstring).

    ``robot``: :data:`RECORDED` (the recorded controller's model), :data:`HOLONOMIC`, or the
    :class:`UnicycleParams` to re-run with. ``topics``: role → exact topic name (e.g.
    ``{'odom': '/robot1/odom'}``) for roles not found by name; ``namespace``: only topics
    under it (``/robot1``) fill the other roles. Without either, each role takes the first
    topic whose name ends in ``/<role>``, in any namespace.
    """
    with BagReader(path) as bag:
        topics = _find_topics(bag, topics or {}, namespace)
        messages = [(m, bag.deserialize(m)) for m in bag.messages(list(topics.values()))]
    role = {name: r for r, name in topics.items()}
    if safety is None:
        safety = SafetyParams(obstacle_source='scan' if 'scan' in topics else 'obstacles')
    states = [(m, json.loads(msg.data)) for m, msg in messages
              if role[m.topic] == 'controller/state']
    robot = _robot_to_run(robot, [s for _, s in states])
    pipeline = ControlPipeline(params, scan_params, safety, robot)
    offset = (statistics.median(s['t'] - m.log_time_ns / 1e9 for m, s in states)
              if states else 0.0)
    grid = _needs_grid(messages, role, params)
    run = _Replay(pipeline, offset, states, role)
    if not grid and any('input_stamps' in s for _, s in states):
        timed = _node_order([(m, msg, m.log_time_ns / 1e9 + offset) for m, msg in messages],
                            role, [s for _, s in states])
    else:
        timed = [(m, msg, t) for (m, msg), t in
                 zip(messages, _receive_times(messages, role, states, offset, grid))]
    for m, msg, t in timed:
        run.feed(m, msg, t, grid)
    return Evaluation(
        bag=str(path), ticks=run.ticks, tolerance=tolerance,
        tick_source='grid at control_rate_hz' if grid else 'recorded cmd_vel',
        path=np.array(run.path).reshape(-1, 2), detections=np.array(run.detections).reshape(
            -1, 2), target=pipeline.goal, min_scan_range_m=run.min_range, clock_offset_s=offset,
        recorded_jumps=_recorded_jumps(states), robot=robot)


def _robot_to_run(robot: UnicycleParams | str, states: list[dict]) -> UnicycleParams | None:
    """The ``robot`` argument of :func:`evaluate_bag` as the pipeline's (None = holonomic)."""
    if isinstance(robot, UnicycleParams):
        return robot
    if robot == HOLONOMIC:
        return None
    if robot != RECORDED:
        raise ParameterError('robot', f'choose {RECORDED!r}, {HOLONOMIC!r} or UnicycleParams',
                             robot)
    return recorded_robot(states)


def recorded_robot(states: Sequence[dict]) -> UnicycleParams | None:
    """The unicycle a recorded controller reported in ``~/state``, None for the point mass.

    Reads the ``unicycle`` entry (its UnicycleParams); older states have only ``point`` and
    ``twist``, and then the mapping follows from the look-ahead ``|point - x|`` (controller.md §7a:
    p = x + l(cosθ, sinθ); the heading mapping steers the axle itself, l = 0).
    """
    names = {f.name for f in dataclasses.fields(UnicycleParams)}
    for state in states:
        if isinstance(state.get('unicycle'), dict):
            return UnicycleParams(**{k: v for k, v in state['unicycle'].items() if k in names})
        if state.get('point') is not None and state.get('x') is not None:
            offset = math.dist(state['point'], state['x'])
            if offset <= POINT_OFFSET_ZERO:
                return UnicycleParams(mapping='heading')
            return UnicycleParams(mapping='lookahead', lookahead_m=round(offset, 9))
    return None


class _Replay:
    """Feeds messages to the pipeline in log order and ticks it like the node's timer."""

    def __init__(self, pipeline: ControlPipeline, offset: float,
                 states: list[tuple[BagMessage, dict]], role: dict[str, str]) -> None:
        self.pipeline, self.offset, self.role = pipeline, offset, role
        self.states = [s for _, s in states]
        self.ticks: list[Tick] = []
        self.path: list[tuple[float, float]] = []
        self.detections: list[tuple[float, float]] = []
        self.min_range = math.inf
        self.next_grid_t: float | None = None
        self._initial_goal = next((s['goal'] for s in self.states if s.get('goal')), None)

    def feed(self, m: BagMessage, msg: Any, t: float, grid: bool) -> None:
        """One message at node time ``t``: an input, or (a cmd_vel) a tick."""
        kind = self.role[m.topic]
        if grid:
            self._grid_ticks_until(t)
        if kind == 'odom':
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            self.pipeline.on_odom(t, p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w),
                                  stamp_ns=header_stamp_ns(msg))
            self.path.append((p.x, p.y))
            if grid and self.next_grid_t is None:
                self.next_grid_t = t
        elif kind == 'scan':
            self._on_scan(t, msg)
        elif kind == 'obstacles':
            self.pipeline.on_obstacles(t, [(p.position.x, p.position.y) for p in msg.poses],
                                       stamp_ns=header_stamp_ns(msg))
        elif kind == 'goal_pose':
            self.pipeline.set_goal(msg.pose.position.x, msg.pose.position.y)
        elif kind == 'cmd_vel' and not grid:
            twist = getattr(msg, 'twist', msg)          # Twist or TwistStamped
            self._tick(t, (twist.linear.x, twist.linear.y), twist.angular.z)

    def _on_scan(self, t: float, msg: Any) -> None:
        ranges = np.asarray(msg.ranges, dtype=float)
        self.pipeline.on_scan(t, ranges, msg.angle_min, msg.angle_increment, msg.range_min,
                              msg.range_max, angle_max=msg.angle_max,
                              stamp_ns=header_stamp_ns(msg))
        valid = ranges[(ranges >= msg.range_min) & (ranges <= msg.range_max)]  # REP-117
        if len(valid):
            self.min_range = min(self.min_range, float(valid.min()))
        if self.pipeline.scan is not None:
            self.detections.extend(map(tuple, self.pipeline.scan.value.centres))

    def _grid_ticks_until(self, t: float) -> None:
        dt = self.pipeline.params.dt
        while self.next_grid_t is not None and self.next_grid_t + dt <= t:
            self.next_grid_t += dt
            self._tick(self.next_grid_t, None)

    def _tick(self, t: float, recorded: tuple[float, float] | None,
              recorded_wz: float = 0.0) -> None:
        state = self.states[len(self.ticks)] if (
            recorded is not None and len(self.ticks) < len(self.states)) else None
        if state is not None:
            t = state['t']
        if self.pipeline.goal is None and self._initial_goal is not None:
            self.pipeline.set_goal(*self._initial_goal)
        command = self.pipeline.step(t)
        events = [] if command.tick is None else [e.kind for e in command.tick.events]
        pose = self.pipeline.pose
        self.ticks.append(Tick(t, (command.vx, command.vy), command.mode, events, recorded,
                               None if state is None else state.get('mode'),
                               None if pose is None else pose.value[:2],
                               command.wz, recorded_wz))


def _receive_times(messages: Sequence[tuple[BagMessage, Any]], role: dict[str, str],
                   states: list[tuple[BagMessage, dict]], offset: float,
                   grid: bool) -> list[float]:
    """Node time of each message: log time + offset, never after the tick that follows it.

    An input logged before a ``cmd_vel`` reached the node before that tick; recorder
    latency jitter can put its shifted log time a little after the tick's recorded ``t``,
    which the pipeline would reject as "received in the future", so it is clamped.
    """
    times = [m.log_time_ns / 1e9 + offset for m, _ in messages]
    if grid:
        return times
    tick_times = [s['t'] for _, s in states]
    ticks_seen = sum(1 for m, _ in messages if role[m.topic] == 'cmd_vel')
    next_tick = math.inf
    for k in range(len(messages) - 1, -1, -1):
        if role[messages[k][0].topic] == 'cmd_vel':
            ticks_seen -= 1
            next_tick = tick_times[ticks_seen] if ticks_seen < len(tick_times) else times[k]
        else:
            times[k] = min(times[k], next_tick)
    return times


def _node_order(timed: list[tuple[BagMessage, Any, float]], role: dict[str, str],
                states: list[dict]) -> list[tuple[BagMessage, Any, float]]:
    """The messages in the order the node handled them, from ``state.input_stamps``.

    The recorder's log order is its own receive order: under sim time an input it logs
    before a ``cmd_vel`` may have reached the controller only after that tick (and the
    other way round). The k-th ``~/state`` names the header stamp of the latest odom, scan
    and obstacles message the node had before tick k, so before the k-th ``cmd_vel`` come
    exactly the inputs stamped up to those. ``timed`` holds node times of the log (log time
    + offset); an input's time is kept within [previous input, tick], so the pipeline never
    sees one "from the future". Messages of other roles keep their place; inputs after the
    last state follow at the end.
    """
    inputs = {r: [item for item in timed if role[item[0].topic] == r] for r in STAMPED_INPUTS}
    fed = {r: 0 for r in STAMPED_INPUTS}
    out: list[tuple[BagMessage, Any, float]] = []
    ticks, last_t = 0, -math.inf
    for item in timed:
        kind = role[item[0].topic]
        if kind in STAMPED_INPUTS:
            continue
        if kind == 'cmd_vel' and ticks < len(states):
            limits = states[ticks].get('input_stamps', {})
            tick_t = states[ticks]['t']
            ticks += 1
            due = []
            for r, queue in inputs.items():
                limit = limits.get(r)
                while limit is not None and fed[r] < len(queue) and \
                        (header_stamp_ns(queue[fed[r]][1]) or 0) <= limit:
                    due.append(queue[fed[r]])
                    fed[r] += 1
            due = _scan_after_its_pose(sorted(due, key=lambda d: d[0].log_time_ns), role,
                                       limits)
            for m, msg, t in due:
                last_t = max(min(t, tick_t), last_t)
                out.append((m, msg, last_t))
        out.append(item)
    rest = [item for r, queue in inputs.items() for item in queue[fed[r]:]]
    return out + sorted(rest, key=lambda d: d[0].log_time_ns)


def _scan_after_its_pose(due: list[tuple[BagMessage, Any, float]], role: dict[str, str],
                         limits: dict[str, int]) -> list[tuple[BagMessage, Any, float]]:
    """``due`` with the tick's latest scan moved right after the newest odometry the node
    held when it placed it.

    A scan is placed in the odom frame with the pose at its stamp, from the odometry the
    node held at its receipt (:meth:`ControlPipeline.on_scan`), and ``scan_pose`` names the
    newest of those poses; a pose of an earlier tick puts the scan first. Other scans of the
    tick keep their log order.
    """
    def stamped(kind: str, stamp: int | None) -> int | None:
        return next((k for k, (m, msg, _) in enumerate(due) if role[m.topic] == kind
                     and header_stamp_ns(msg) == stamp), None)

    scan = stamped('scan', limits.get('scan'))
    if scan is None or 'scan_pose' not in limits:
        return due
    item = due.pop(scan)
    pose = stamped('odom', limits['scan_pose'])
    due.insert(0 if pose is None else pose + 1, item)
    return due


def _find_topics(bag: BagReader, explicit: dict[str, str], namespace: str | None
                 ) -> dict[str, str]:
    """Role → topic name, e.g. 'odom' → '/robot1/odom' (see :func:`evaluate_bag`)."""
    names = [t.name for t in bag.topics() if t.count > 0]
    found = {}
    for role, name in explicit.items():
        if role not in ROLES:
            raise ParameterError('topics', f'unknown role {role!r}; roles are {ROLES}', name)
        wanted = '/' + name.lstrip('/')
        if wanted not in names:
            raise BagTopicError(bag.path, f'{role} topic {wanted} has no messages in the bag '
                                f'(it has: {", ".join(names) or "none"})')
        found[role] = wanted
    prefix = '/' + namespace.strip('/') + '/' if namespace and namespace.strip('/') else '/'
    for role in ROLES:
        match = [n for n in names if n.startswith(prefix)
                 and (n == prefix + role or (namespace is None and n.endswith('/' + role)))]
        if match and role not in found:
            found[role] = match[0]
    if 'odom' not in found or not ({'scan', 'obstacles'} & found.keys()):
        raise BagTopicError(bag.path, 'evaluate needs recorded odom and scan (or obstacles) '
                            f'messages; the bag has {", ".join(names) or "none"}')
    return found


def _needs_grid(messages: Sequence[tuple[BagMessage, Any]], role: dict[str, str],
                params: ControllerParams) -> bool:
    """True without cmd_vel, or when the requested rate differs from the recorded one.

    The recorded rate is the mean over all ticks: single periods jitter by a clock step
    under sim time (a 20 Hz controller on a 100 Hz simulator ticks 0.04 or 0.06 s apart).
    """
    times = [m.log_time_ns / 1e9 for m, _ in messages if role[m.topic] == 'cmd_vel']
    if len(times) < 2 or times[-1] <= times[0]:
        return True
    recorded_rate = (len(times) - 1) / (times[-1] - times[0])
    return abs(recorded_rate - params.control_rate_hz) > RATE_MATCH * params.control_rate_hz


def _recorded_jumps(states: list[tuple[BagMessage, dict]]) -> Counter:
    """Jumps the node reported: every entry of each ``~/state`` ``events`` list.

    Bags from before that list have only ``last_event``; each new (kind, t) of it counts
    (a tick with several jumps then counts one).
    """
    if any('events' in s for _, s in states):
        return Counter(e['kind'] for _, s in states for e in s.get('events', []))
    seen, counts = set(), Counter()
    for _, s in states:
        event = s.get('last_event')
        if event and (event['kind'], event['t']) not in seen:
            seen.add((event['kind'], event['t']))
            counts[event['kind']] += 1
    return counts


def _runs(modes: Sequence[str]) -> list[str]:
    """['A', 'A', 'B'] → ['Ax2', 'Bx1']."""
    out: list[str] = []
    count = 0
    for k, mode in enumerate(modes):
        count += 1
        if k + 1 == len(modes) or modes[k + 1] != mode:
            out.append(f'{mode}x{count}')
            count = 0
    return out


def _vec(v: Sequence[float]) -> str:
    return f'({v[0]:+.3f}, {v[1]:+.3f})'


def _num(v: float | None) -> str:
    return 'n/a' if v is None else f'{v:.3f}'
