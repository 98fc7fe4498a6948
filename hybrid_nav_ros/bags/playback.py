"""Parameters and ROS-free logic of the recorder and player nodes.

:class:`RecorderParams` and :class:`PlayerParams` are the nodes' ROS parameters
(``param_field`` dataclasses, declared through ``nodes.ros_params``); topic lists and
remappings are comma-separated strings because the parameter bridge has no list type.
:class:`BagClock` maps bag log time to the ``/clock`` value the player publishes, and
:class:`PlayStats` is what the player reports. Option names follow ``ros2 bag play``
(``--rate``, ``--loop``, ``--start-offset``, ``--topics``, ``--remap``, ``--clock``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..control.params import check_fields, param_field
from ..errors import ParameterError

DEFAULT_TOPICS = 'odom,scan,cmd_vel,goal_pose,obstacles,controller/state'
CLOCK_SOURCES = ('auto', 'log', 'stamps')
#: ``auto`` clock: header stamps further than this from log times are another clock (sim).
STAMP_OFFSET_THRESHOLD_NS = 1_000_000_000


@dataclass(frozen=True)
class RecorderParams:
    """ROS parameters of the recorder node."""

    output: str = param_field(
        '', '', 'bag directory to create (must not exist); empty = '
        'bags/run_YYYYmmdd_HHMMSS under the working directory', dynamic=False)
    storage: str = param_field('mcap', '', "'mcap' (Jazzy's default) or 'sqlite3'",
                               dynamic=False)
    topics: str = param_field(
        DEFAULT_TOPICS, '', 'comma-separated topics to record, resolved in the node '
        'namespace (relative names follow __ns)', dynamic=False)
    discovery_period_s: float = param_field(
        0.25, 's', 'how often the graph is polled for publishers of topics not yet recorded',
        low=0.0, low_open=True, dynamic=False)
    queue_depth: int = param_field(
        1000, '1', 'subscription history depth, deep so a busy recorder drops nothing',
        low=1, dynamic=False)
    flush_period_s: float = param_field(
        0.5, 's', 'wall time between flushes of the bag to its file (MCAP: end the chunk; '
        'sqlite3: commit) and refreshes of metadata.yaml; a killed recorder loses at most '
        'this much traffic', low=0.0, low_open=True, high=60.0, dynamic=False)

    def __post_init__(self) -> None:
        if self.storage not in ('mcap', 'sqlite3'):
            raise ParameterError('storage', "must be 'mcap' or 'sqlite3'", self.storage)
        if not split_topics(self.topics):
            raise ParameterError('topics', 'needs at least one topic', self.topics)
        check_fields(self)


@dataclass(frozen=True)
class PlayerParams:
    """ROS parameters of the player node."""

    bag: str = param_field('', '', 'bag directory, .mcap or .db3 file to play (required)',
                           dynamic=False)
    rate: float = param_field(1.0, '1', 'playback speed factor; 0 = as fast as possible',
                              low=0.0, dynamic=False)
    loop: bool = param_field(False, '', 'play the bag again and again until shut down',
                             dynamic=False)
    start_offset: float = param_field(0.0, 's', 'skip this much bag time from the start',
                                      low=0.0, dynamic=False)
    topics: str = param_field('', '', 'comma-separated topics to play; empty = all',
                              dynamic=False)
    remap: str = param_field('', '', "comma-separated 'from:=to' topic renames, e.g. "
                             "'/odom:=/robot1/odom'", dynamic=False)
    clock: bool = param_field(False, '', 'publish /clock from bag time (a recorded /clock '
                              'is then not replayed)', dynamic=False)
    clock_rate_hz: float = param_field(
        100.0, 'Hz', '/clock publication rate between messages (one is also sent before '
        'every message)', low=0.0, low_open=True, high=10000.0, dynamic=False)
    clock_source: str = param_field(
        'auto', '', "bag time for /clock: 'log' (receive times, as ros2 bag play), 'stamps' "
        "(log times shifted onto the header stamps, for sim-time stamps logged in wall "
        "time) or 'auto' (stamps when they differ from log times by more than 1 s)",
        dynamic=False)
    wait_for_subscribers_s: float = param_field(
        5.0, 's', 'before the first message, wait at most this wall time until every played '
        'topic has min_subscribers matched subscriptions (discovery takes seconds on a '
        'loaded machine); then play anyway, warning about the unmatched topics; 0 = no wait',
        low=0.0, dynamic=False)
    min_subscribers: int = param_field(
        1, '1', 'matched subscriptions each played topic waits for (see '
        'wait_for_subscribers_s)', low=0, dynamic=False)
    delay: float = param_field(0.5, 's', 'further wall time to wait after the subscriber '
                               'wait, before the first message (lets late joiners match too)',
                               low=0.0, dynamic=False)
    ack_timeout_s: float = param_field(
        2.0, 's', 'after the last message, wait at most this wall time per reliable topic '
        'until its subscribers acknowledged everything (Publisher.wait_for_all_acked)',
        low=0.0, dynamic=False)
    fail_on_unknown_type: bool = param_field(
        False, '', 'fail (exit 1) on a topic whose message type is not installed, instead of '
        'skipping it with one warning', dynamic=False)

    def __post_init__(self) -> None:
        if self.clock_source not in CLOCK_SOURCES:
            raise ParameterError('clock_source', f'must be one of {CLOCK_SOURCES}',
                                 self.clock_source)
        parse_remaps(self.remap)
        check_fields(self)


def split_topics(text: str) -> list[str]:
    """``'odom, scan,'`` → ``['odom', 'scan']``."""
    return [t.strip() for t in text.split(',') if t.strip()]


def parse_remaps(text: str) -> dict[str, str]:
    """``'a:=b,c:=d'`` → ``{'a': 'b', 'c': 'd'}``; names are compared without leading '/'."""
    out: dict[str, str] = {}
    for item in split_topics(text):
        src, sep, dst = item.partition(':=')
        if not sep or not src.strip() or not dst.strip():
            raise ParameterError('remap', f"expected 'from:=to', got {item!r}", text)
        out[src.strip().lstrip('/')] = dst.strip()
    return out


def output_name(topic: str, remaps: dict[str, str]) -> str:
    """The name a recorded ``topic`` is published under."""
    return remaps.get(topic.lstrip('/'), topic)


@dataclass(frozen=True)
class BagClock:
    """Bag log time → published ``/clock`` time: ``clock = log + offset_ns``."""

    offset_ns: int = 0
    source: str = 'log'

    @classmethod
    def choose(cls, mode: str, first_log_ns: int | None, first_stamp_ns: int | None
               ) -> 'BagClock':
        """The clock for ``mode`` given the first stamped message's log time and stamp."""
        if mode == 'log' or first_log_ns is None or first_stamp_ns is None:
            return cls(0, 'log')
        offset = first_stamp_ns - first_log_ns
        if mode == 'auto' and abs(offset) <= STAMP_OFFSET_THRESHOLD_NS:
            return cls(0, 'log')
        return cls(offset, 'stamps')

    def at(self, log_ns: int) -> int:
        """The /clock value [ns] for a bag log time."""
        return max(log_ns + self.offset_ns, 0)


@dataclass
class PlayStats:
    """What one playback did; lateness is actual minus scheduled wall time of a publish."""

    counts: dict[str, int] = field(default_factory=dict)
    first_log_ns: int | None = None
    last_log_ns: int | None = None
    wall_s: float = 0.0
    worst_lateness_s: float = 0.0
    lateness_sum_s: float = 0.0
    loops: int = 0
    skipped: dict[str, str] = field(default_factory=dict)    # topic → reason
    unacked: list[str] = field(default_factory=list)          # reliable topics not acked
    interrupted: bool = False

    def add(self, topic: str, log_ns: int, lateness_s: float) -> None:
        """Account one published message."""
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.first_log_ns = log_ns if self.first_log_ns is None else min(self.first_log_ns,
                                                                         log_ns)
        self.last_log_ns = log_ns if self.last_log_ns is None else max(self.last_log_ns, log_ns)
        self.worst_lateness_s = max(self.worst_lateness_s, lateness_s)
        self.lateness_sum_s += lateness_s

    @property
    def total(self) -> int:
        """Messages published."""
        return sum(self.counts.values())

    @property
    def bag_duration_s(self) -> float:
        """Bag time spanned by the published messages [s]."""
        if self.first_log_ns is None or self.last_log_ns is None:
            return 0.0
        return (self.last_log_ns - self.first_log_ns) / 1e9

    @property
    def throughput(self) -> float:
        """Messages per wall second."""
        return self.total / self.wall_s if self.wall_s > 0 else 0.0

    def text(self) -> str:
        """The report the player logs at the end."""
        mean = self.lateness_sum_s / self.total if self.total else 0.0
        per_topic = ', '.join(f'{t}: {n}' for t, n in sorted(self.counts.items()))
        text = (f'{"interrupted after " if self.interrupted else ""}played {self.total} '
                f'messages ({per_topic}) spanning {self.bag_duration_s:.3f}'
                f' s of bag time in {self.wall_s:.3f} s wall ({self.throughput:.0f} msgs/s); '
                f'timing error worst {1e3 * self.worst_lateness_s:.2f} ms, mean '
                f'{1e3 * mean:.2f} ms')
        if self.skipped:
            skipped = sorted(self.skipped.items())
            text += '; skipped ' + ', '.join(f'{t} ({why})' for t, why in skipped)
        if self.unacked:
            text += '; not acknowledged in time: ' + ', '.join(self.unacked)
        return text
