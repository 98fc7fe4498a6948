"""``recorder`` node: records topics to a rosbag2 bag (MCAP or sqlite3, metadata v9), raw.

Topics (parameter ``topics``, relative names resolved in the node's namespace) are recorded
as soon as a publisher appears; the graph is polled every ``discovery_period_s``. Each topic
is subscribed with ``raw=True`` and the CDR bytes are written untouched with the receive time
from the node clock (wall time, or bag/sim time under ``use_sim_time``). Its type and the QoS
profiles its publishers offer come from the graph (``get_publishers_info_by_topic``); the
subscription matches them (best effort if any publisher is best effort, so scans arrive;
transient local if all are), and the offered profiles are written to the bag.

:meth:`RecorderNode.close` finalises the bag; ``destroy_node`` calls it, and the console
script turns SIGINT and SIGTERM into a clean close (controller.md §8.8), so an interrupted run
leaves a complete, readable bag. A recorder that cannot close (SIGKILL, power cut of the
process) loses at most ``flush_period_s`` of traffic: the writer flushes a chunk and
refreshes metadata.yaml that often (see :mod:`..bags.writer`); the rest reads with
``bag-info``, the player and ``evaluate``, and ``hybrid-nav bag-recover`` rebuilds a closed
bag. The discovery and flush timers run on the steady (wall) clock, so they keep working
under ``use_sim_time`` when ``/clock`` stops or has not started.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

from .node_main import run_node
from .player_node import message_class
from .ros_params import DataclassParameters
from ..bags import BagTypeError, BagWriter, timestamped_bag_path
from ..bags.playback import RecorderParams, split_topics
from ..control.params import ControllerParams, profile

DEFAULT_PARENT = 'bags'
_ZERO = QosTime(0, 0)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """An offered rclpy profile as rosbag2 records it (same enum values; durations 0)."""
    return Qos(QosHistory(profile.history.value), profile.depth,
               QosReliability(profile.reliability.value), QosDurability(profile.durability.value),
               _ZERO, _ZERO, QosLiveliness(profile.liveliness.value), _ZERO, False)


def subscription_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """A subscription profile that matches every offering publisher (controller.md §8.5)."""
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                   else ReliabilityPolicy.RELIABLE),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


class RecorderNode(Node):
    """Records the ``topics`` parameter into a new bag at ``output`` (or a timestamped one)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__('recorder', **node_kwargs)
        self.params: RecorderParams = DataclassParameters(self).declare(RecorderParams()).value
        self.path = Path(self.params.output or timestamped_bag_path(DEFAULT_PARENT))
        self._wanted = [self.resolve_topic_name(t) for t in split_topics(self.params.topics)]
        self._writer = BagWriter(self.path, self.params.storage,
                                 flush_period_s=self.params.flush_period_s).open()
        self._recorded_subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._closed = False
        self._before_clock: list[tuple[str, bytes]] = []
        self.get_logger().info(f'recording {", ".join(self._wanted)} to {self.path} '
                               f'({self.params.storage})')
        self._discover()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timers = [
            self.create_timer(self.params.discovery_period_s, self._discover, clock=steady),
            self.create_timer(self.params.flush_period_s, self._writer.flush_if_due,
                              clock=steady)]

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return dict(self._writer.counts)

    def _discover(self) -> None:
        """Subscribe to every wanted topic that has gained a publisher."""
        for topic in self._wanted:
            if topic in self._recorded_subs or topic in self._skipped:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self._start(topic, publishers)

    def _start(self, topic: str, publishers: list[TopicEndpointInfo]) -> None:
        msgtype = publishers[0].topic_type
        others = {p.topic_type for p in publishers} - {msgtype}
        if others:
            self.get_logger().warning(f'{topic}: publishers of several types; recording '
                                      f'{msgtype}, ignoring {sorted(others)}')
        offered = [p.qos_profile for p in publishers if p.topic_type == msgtype]
        try:
            cls = message_class(msgtype)
            self._writer.add_topic(topic, msgtype, [to_bag_qos(p) for p in offered])
        except BagTypeError as err:
            self.get_logger().error(f'not recording {topic}: {err.problem}')
            self._skipped.add(topic)
            return
        self._recorded_subs[topic] = self.create_subscription(
            cls, topic, lambda data, name=topic: self._write(name, data),
            subscription_qos(offered, self.params.queue_depth), raw=True)
        self.get_logger().info(f'recording {topic} [{msgtype}]')

    def _write(self, topic: str, data: bytes) -> None:
        """Write with the receive time; under sim time, messages before the first /clock
        (time 0) are held and written with the first real time instead of a bogus 0."""
        now = self.get_clock().now().nanoseconds
        if now == 0:
            self._before_clock.append((topic, data))
            return
        for held_topic, held in self._before_clock:
            self._writer.write(held_topic, now, held)
        self._before_clock.clear()
        self._writer.write(topic, now, data)

    def close(self) -> dict[str, int]:
        """Stop recording and finalise the bag (idempotent); returns counts per topic."""
        if self._closed:
            return self.counts
        self._closed = True
        for timer in self._timers:
            timer.cancel()
        for sub in self._recorded_subs.values():
            self.destroy_subscription(sub)
        self._recorded_subs.clear()
        self._writer.close()
        counts = self.counts
        self.get_logger().info(f'bag closed: {self.path} '
                               f'({sum(counts.values())} messages: {counts})')
        return counts

    def destroy_node(self) -> None:
        """Close the bag, then the node."""
        self.close()
        super().destroy_node()


def recorder_factory(path: Path, storage: str = 'mcap') -> Callable[[Context, Any], Node]:
    """A bringup ``extra_nodes`` factory: a recorder writing the run to ``path``.

    It runs on sim time like bringup's nodes, so log times are the controller's own times
    and playback at rate 1 reproduces the simulated pace whatever the real-time factor.
    """
    def make(context: Context, _world: Any) -> RecorderNode:
        return RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(path)), Parameter('storage', value=storage),
            Parameter('use_sim_time', value=True)])
    return make


def replay_hint(path: Path, params: ControllerParams, obstacle_source: str = 'scan') -> str:
    """How to inspect, replay and re-evaluate a recorded run, with its exact parameters.

    The evaluate command repeats every controller parameter that differs from the ``robot``
    profile, so the re-run uses the configuration the recorded controller had.
    """
    base = profile('robot').to_dict()
    sets = [f'--set {k}={v!r}' for k, v in params.to_dict().items() if v != base[k]]
    if obstacle_source != 'scan':
        sets.append(f'--set obstacle_source={obstacle_source}')
    evaluate = ' '.join(['hybrid-nav evaluate', str(path), *sets, '--plot', f'{path}.png'])
    return '\n'.join([
        f'recorded this run to {path}',
        f'  inspect:  hybrid-nav bag-info {path}',
        f'  replay:   player --ros-args -p bag:={path} -p clock:=true',
        f'  evaluate: {evaluate}'])


def main(args: list[str] | None = None) -> int:
    """Console script ``recorder``: records until SIGINT/SIGTERM, then closes the bag."""
    return run_node('recorder', RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
