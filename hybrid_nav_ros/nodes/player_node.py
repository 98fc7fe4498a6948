"""``player`` node: plays a rosbag2 bag with its original timing, byte for byte.

Every selected topic gets one publisher of its recorded type with the QoS derived from the
recorded ``offered_qos_profiles`` (:func:`..bags.qos.playback_qos`; best effort for scans).
Messages are published as the recorded CDR bytes (``publish(bytes)``, controller.md §8.9) at
wall time ``start + (t_log - t_first) / rate``; the wait spins the executor, so other nodes
on it keep running. With ``clock:=true`` a ``/clock`` message (bag time, see
:class:`..bags.playback.BagClock`) precedes every message and is repeated at
``clock_rate_hz`` while waiting, so ``use_sim_time`` consumers follow bag time.

Lossless start and end: before the first message it waits (at most
``wait_for_subscribers_s``) until every played topic has ``min_subscribers`` matched
subscriptions, then ``delay``; after the last message it waits (at most ``ack_timeout_s``
per topic) until reliable subscribers acknowledged everything, so exiting does not drop the
tail. A topic whose message type is not installed is skipped with one warning (or fails the
playback with ``fail_on_unknown_type``).

It never plays nothing silently: an unreadable bag, an absent topic, a bag with no playable
topic, or a bag (window) that yields no message raises a :class:`..bags.errors.BagError`;
the console script logs it and exits 1. At the end, and when stopped by SIGINT/SIGTERM, it
logs :class:`..bags.playback.PlayStats` (messages per topic, skipped topics, bag duration,
worst and mean timing error, throughput).
"""

from __future__ import annotations

import importlib
import sys
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.time import Time
from rosbags.interfaces import Qos
from rosgraph_msgs.msg import Clock

from .node_main import run_node
from .ros_params import DataclassParameters
from ..bags import BagError, BagReader, BagTypeError, header_stamp_ns
from ..bags.playback import (BagClock, PlayStats, PlayerParams, output_name, parse_remaps,
                             split_topics)
from ..bags.qos import playback_qos

EXIT_FAILED = 1
#: Longest single executor wait, so /clock and the schedule are serviced on time.
MAX_WAIT_S = 0.005
CLOCK_TOPIC = '/clock'


def to_rclpy_qos(qos: Qos) -> QoSProfile:
    """rosbags ``Qos`` → rclpy profile (same RMW enum values; durations left at default)."""
    return QoSProfile(history=HistoryPolicy(qos.history.value), depth=max(qos.depth, 1),
                      reliability=ReliabilityPolicy(qos.reliability.value),
                      durability=DurabilityPolicy(qos.durability.value),
                      liveliness=LivelinessPolicy(qos.liveliness.value))


def message_class(msgtype: str) -> type:
    """The rclpy class of ``pkg/msg/Name``; raises :class:`BagTypeError` if not installed."""
    package, _, name = msgtype.rpartition('/')
    try:
        return getattr(importlib.import_module(package.replace('/', '.')), name)
    except (ImportError, AttributeError, ValueError):
        raise BagTypeError('-', f'message type {msgtype} is not installed on this side; '
                           'cannot publish it') from None


class PlayerNode(Node):
    """Plays the ``bag`` parameter; call :meth:`play` with the executor that spins it."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__('player', **node_kwargs)
        self.params: PlayerParams = DataclassParameters(self).declare(PlayerParams()).value
        if not self.params.bag:
            raise BagError('-', "no bag given: set the 'bag' parameter (-p bag:=PATH)")
        self._remaps = parse_remaps(self.params.remap)
        self._reader = BagReader(self.params.bag).open()
        self.stats = PlayStats()
        try:
            self._topics = self._reader.select(split_topics(self.params.topics))
            if self.params.clock:
                self._topics = [t for t in self._topics if t.name != CLOCK_TOPIC]
            self._bag_publishers = self._make_publishers()
            self._topics = [t for t in self._topics if t.name in self._bag_publishers]
            self._clock_pub = (self.create_publisher(Clock, CLOCK_TOPIC, 10)
                               if self.params.clock else None)
            self.bag_clock = self._choose_clock()
        except BaseException:
            self._reader.close()
            raise

    def _make_publishers(self) -> dict[str, Publisher]:
        """One publisher per selected topic; uninstalled types skipped (or fatal)."""
        publishers = {}
        for t in self._topics:
            try:
                publishers[t.name] = self._make_publisher(t.name, t.msgtype, t.offered_qos)
            except BagTypeError as err:
                if self.params.fail_on_unknown_type:
                    raise
                self.stats.skipped[t.name] = f'{t.msgtype} not installed'
                self.get_logger().warning(f'skipping {t.name} ({t.count} messages): '
                                          f'{err.problem}')
        if self._topics and not publishers:
            raise BagTypeError(self.params.bag, 'no topic can be played: '
                               + '; '.join(f'{k}: {v}' for k, v in self.stats.skipped.items()))
        return publishers

    def _make_publisher(self, topic: str, msgtype: str, offered: list[Qos]) -> Publisher:
        try:
            cls = message_class(msgtype)
        except BagTypeError as err:
            raise BagTypeError(self.params.bag, f'topic {topic}: {err.problem}') from None
        qos = to_rclpy_qos(playback_qos(offered))
        name = output_name(topic, self._remaps)
        self.get_logger().info(f'{topic} [{msgtype}] -> {name}')
        return self.create_publisher(cls, name, qos)

    def _choose_clock(self) -> BagClock:
        """Log vs stamp time for /clock, from the first stamped message of the selection."""
        if not self.params.clock:
            return BagClock()
        first_log = first_stamp = None
        if self.params.clock_source != 'log':
            for msg in self._reader.messages([t.name for t in self._topics]):
                stamp = header_stamp_ns(self._reader.deserialize(msg))
                if stamp is not None:
                    first_log, first_stamp = msg.log_time_ns, stamp
                    break
        clock = BagClock.choose(self.params.clock_source, first_log, first_stamp)
        self.get_logger().info(f'/clock from bag {clock.source} time '
                               f'(offset {clock.offset_ns / 1e9:+.3f} s)')
        return clock

    # -- playback ---------------------------------------------------------------------------
    def play(self, executor: Executor | None = None) -> PlayStats:
        """Play the bag (again and again with ``loop``), spinning ``executor`` while waiting.

        The statistics are logged on every way out, SIGINT/SIGTERM (KeyboardInterrupt)
        included.
        """
        prm = self.params
        self.wait_for_subscribers(executor)
        self._wait(executor, time.monotonic() + prm.delay, None)
        start = time.monotonic()
        try:
            while True:
                self._play_once(executor)
                self.stats.loops += 1
                if not prm.loop or not rclpy.ok(context=self.context):
                    break
            self.wait_for_acks()
        except KeyboardInterrupt:
            self.stats.interrupted = True
            raise
        finally:
            self.stats.wall_s = time.monotonic() - start
            self.get_logger().info(self.stats.text())
        return self.stats

    def wait_for_subscribers(self, executor: Executor | None) -> list[str]:
        """Spin until each topic has ``min_subscribers`` matches (bounded); the unmatched."""
        deadline = time.monotonic() + self.params.wait_for_subscribers_s
        while True:
            missing = [name for name, pub in self._bag_publishers.items()
                       if pub.get_subscription_count() < self.params.min_subscribers]
            if not missing or time.monotonic() >= deadline:
                break
            self._wait(executor, min(deadline, time.monotonic() + 0.05), None)
        if missing and self.params.wait_for_subscribers_s > 0:
            self.get_logger().warning(
                f'playing although {", ".join(missing)} matched fewer than '
                f'{self.params.min_subscribers} subscriber(s) within '
                f'{self.params.wait_for_subscribers_s:g} s')
        return missing

    def wait_for_acks(self) -> None:
        """Wait (bounded per topic) until reliable subscribers acknowledged every message."""
        timeout = Duration(nanoseconds=round(self.params.ack_timeout_s * 1e9))
        for name, pub in self._bag_publishers.items():
            if not pub.wait_for_all_acked(timeout):
                self.stats.unacked.append(name)
        if self.stats.unacked:
            self.get_logger().warning(f'not acknowledged within {self.params.ack_timeout_s:g}'
                                      f' s: {", ".join(self.stats.unacked)}')

    def _play_once(self, executor: Executor | None) -> None:
        prm = self.params
        start_ns = None
        if prm.start_offset > 0.0:
            start_ns = self._reader.info(verify=False).start_ns + round(prm.start_offset * 1e9)
        wall0 = bag0 = None
        for msg in self._reader.messages([t.name for t in self._topics], start_ns=start_ns):
            if bag0 is None:
                wall0, bag0 = time.monotonic(), msg.log_time_ns
            due = wall0 + ((msg.log_time_ns - bag0) / 1e9 / prm.rate if prm.rate > 0 else 0.0)
            self._wait(executor, due, msg.log_time_ns)
            self._publish_clock(msg.log_time_ns)
            self._bag_publishers[msg.topic].publish(msg.data)
            if executor is not None and prm.rate == 0:
                executor.spin_once(timeout_sec=0.0)   # in-process subscribers keep up
            lateness = max(time.monotonic() - due, 0.0) if prm.rate > 0 else 0.0
            self.stats.add(msg.topic, msg.log_time_ns, lateness)

    def _wait(self, executor: Executor | None, until: float, next_log_ns: int | None) -> None:
        """Spin (or sleep) until wall time ``until``, publishing /clock at its rate."""
        period = 1.0 / self.params.clock_rate_hz
        last_clock = time.monotonic()
        while (remaining := until - time.monotonic()) > 0.0:
            step = min(remaining, MAX_WAIT_S)
            if executor is not None:
                executor.spin_once(timeout_sec=step)
            else:
                time.sleep(step)
            if next_log_ns is not None and time.monotonic() - last_clock >= period:
                last_clock = time.monotonic()
                lag_ns = round((until - last_clock) * self.params.rate * 1e9)
                self._publish_clock(next_log_ns - max(lag_ns, 0))

    def _publish_clock(self, log_ns: int) -> None:
        if self._clock_pub is not None:
            stamp = Time(nanoseconds=self.bag_clock.at(log_ns)).to_msg()
            self._clock_pub.publish(Clock(clock=stamp))

    def destroy_node(self) -> None:
        """Close the bag, then the node."""
        self._reader.close()
        super().destroy_node()


def _play(node: PlayerNode) -> None:
    """Play the bag once through (or looping), on an executor of the node's own."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.play(executor)


def main(args: list[str] | None = None) -> int:
    """Console script ``player``: 0 after a complete playback, 1 on any bag problem."""
    return run_node('player', PlayerNode, args, spin=_play, failure_code=EXIT_FAILED)


if __name__ == '__main__':
    sys.exit(main())
