"""Offline re-evaluation of a recorded run: the bag's inputs through :class:`ControlPipeline`.

The controller node does exactly this between messages: ``on_odom``/``on_scan``/
``on_obstacles``/``set_goal`` on receipt (ROS time of receipt), ``step(t)`` on each timer
tick, publishing ``cmd_vel`` then ``~/state`` (whose ``t`` is the tick's ROS time). Here:

* Ticks: each recorded ``cmd_vel`` marks one tick; inputs logged before it were seen by the
  node before that tick (the recorder's receive order). When the bag has no ``cmd_vel``, or
  ``control_rate_hz`` was changed, ticks fall on a grid of 1/control_rate_hz from the first
  odometry.
* Times: node ROS time = log time + offset, the offset being the median of
  ``state.t - log time`` over the recorded ``controller/state`` messages (0 without them), so
  bags logged in wall time from a controller on sim time line up.
* Goal: recorded ``goal_pose`` messages; a goal the node had from its parameters appears only
  in ``state.goal`` and is applied before the first tick.

This is open loop: with other parameters, the robot path stays the recorded one, so the
report says what the controller would have commanded along it, tick by tick.
"""

from __future__ import annotations

import json
import math
import statistics
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..core.params import ControllerParams
from ..core.pipeline import ControlPipeline, SafetyParams, yaw_from_quaternion
from ..core.scan import ScanParams
from .errors import BagTopicError
from .reader import BagMessage, BagReader

ROLES = ('odom', 'scan', 'obstacles', 'goal_pose', 'cmd_vel', 'controller/state')
#: Recorded and recomputed control rates closer than this are "the same" (ticks follow cmd_vel).
RATE_MATCH = 0.02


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

    # -- command comparison ---------------------------------------------------------------
    def _diffs(self) -> np.ndarray:
        pairs = [(k, t) for k, t in enumerate(self.ticks) if t.recorded is not None]
        return np.array([[k, math.hypot(t.recomputed[0] - t.recorded[0],
                                        t.recomputed[1] - t.recorded[1])] for k, t in pairs]
                        ).reshape(-1, 2)

    def command_difference(self) -> dict[str, Any]:
        """Max and RMS |u_recomputed - u_recorded| [m/s] and the first tick above tolerance."""
        d = self._diffs()
        if not len(d):
            return {'compared_ticks': 0, 'max': None, 'rms': None, 'first_divergence': None}
        above = np.nonzero(d[:, 1] > self.tolerance)[0]
        first = None
        if len(above):
            tick = self.ticks[int(d[above[0], 0])]
            first = {'t_s': tick.t - self.ticks[0].t, 'recorded': list(tick.recorded),
                     'recomputed': list(tick.recomputed), 'recorded_mode': tick.recorded_mode,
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

    def as_dict(self) -> dict[str, Any]:
        """JSON of ``hybrid-nav evaluate --json``."""
        return {
            'bag': self.bag, 'ticks': len(self.ticks), 'tick_source': self.tick_source,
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
        lines = [f'bag {self.bag}: {len(self.ticks)} ticks ({self.tick_source})']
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
                 tolerance: float = 1e-3) -> Evaluation:
    """Re-run the controller on the bag's inputs (see module docstring)."""
    with BagReader(path) as bag:
        topics = _find_topics(bag)
        messages = [(m, bag.deserialize(m)) for m in bag.messages(list(topics.values()))]
    role = {name: r for r, name in topics.items()}
    if safety is None:
        safety = SafetyParams(obstacle_source='scan' if 'scan' in topics else 'obstacles')
    pipeline = ControlPipeline(params, scan_params, safety)
    states = [(m, json.loads(msg.data)) for m, msg in messages
              if role[m.topic] == 'controller/state']
    offset = (statistics.median(s['t'] - m.log_time_ns / 1e9 for m, s in states)
              if states else 0.0)
    grid = _needs_grid(messages, role, params)
    run = _Replay(pipeline, offset, states, role)
    for (m, msg), t in zip(messages, _receive_times(messages, role, states, offset, grid)):
        run.feed(m, msg, t, grid)
    return Evaluation(
        bag=str(path), ticks=run.ticks, tolerance=tolerance,
        tick_source='grid at control_rate_hz' if grid else 'recorded cmd_vel',
        path=np.array(run.path).reshape(-1, 2), detections=np.array(run.detections).reshape(
            -1, 2), target=pipeline.goal, min_scan_range_m=run.min_range, clock_offset_s=offset,
        recorded_jumps=_recorded_jumps(states))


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
            self.pipeline.on_odom(t, p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
            self.path.append((p.x, p.y))
            if grid and self.next_grid_t is None:
                self.next_grid_t = t
        elif kind == 'scan':
            self._on_scan(t, msg)
        elif kind == 'obstacles':
            self.pipeline.on_obstacles(t, [(p.position.x, p.position.y) for p in msg.poses])
        elif kind == 'goal_pose':
            self.pipeline.set_goal(msg.pose.position.x, msg.pose.position.y)
        elif kind == 'cmd_vel' and not grid:
            twist = getattr(msg, 'twist', msg)          # Twist or TwistStamped
            self._tick(t, (twist.linear.x, twist.linear.y))

    def _on_scan(self, t: float, msg: Any) -> None:
        ranges = np.asarray(msg.ranges, dtype=float)
        self.pipeline.on_scan(t, ranges, msg.angle_min, msg.angle_increment, msg.range_min,
                              msg.range_max, angle_max=msg.angle_max)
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

    def _tick(self, t: float, recorded: tuple[float, float] | None) -> None:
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
                               None if pose is None else pose.value[:2]))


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


def _find_topics(bag: BagReader) -> dict[str, str]:
    """Role → topic name (any namespace), e.g. 'odom' → '/robot1/odom'."""
    names = [t.name for t in bag.topics() if t.count > 0]
    found = {}
    for role in ROLES:
        match = [n for n in names if n == '/' + role or n.endswith('/' + role)]
        if match:
            found[role] = match[0]
    if 'odom' not in found or not ({'scan', 'obstacles'} & found.keys()):
        raise BagTopicError(bag.path, 'evaluate needs recorded odom and scan (or obstacles) '
                            f'messages; the bag has {", ".join(names) or "none"}')
    return found


def _needs_grid(messages: Sequence[tuple[BagMessage, Any]], role: dict[str, str],
                params: ControllerParams) -> bool:
    """True without cmd_vel, or when the requested rate differs from the recorded one."""
    times = [m.log_time_ns / 1e9 for m, _ in messages if role[m.topic] == 'cmd_vel']
    if len(times) < 2:
        return True
    recorded_rate = 1.0 / statistics.median(np.diff(times))
    return abs(recorded_rate - params.control_rate_hz) > RATE_MATCH * params.control_rate_hz


def _recorded_jumps(states: list[tuple[BagMessage, dict]]) -> Counter:
    """Jumps the node reported: each new ``last_event`` (kind, t) in ``~/state``."""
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
