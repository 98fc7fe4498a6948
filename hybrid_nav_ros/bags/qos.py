"""QoS profiles as rosbag2 stores them (rosbags ``Qos``), and the rules that pick one.

rclpy's ``QoSProfile`` enums carry the same integer values as rosbags' (RMW values), so the
nodes convert by value; this module stays free of rclpy. Durations are written as 0
("default"), never as the RMW "infinite" sentinels, a known cross-RMW hazard
(ros2/rosbag2#656, controller.md §8.9).
"""

from __future__ import annotations

from typing import Sequence

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

_ZERO = QosTime(0, 0)
#: Smallest history depth the player offers on a volatile topic.
PLAYBACK_MIN_DEPTH = 100

#: KEEP_LAST 10, RELIABLE, VOLATILE: rclpy's "depth 10" profile and rosbag2's playback default.
RELIABLE = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
               _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)

#: ``qos_profile_sensor_data``: KEEP_LAST 5, BEST_EFFORT, VOLATILE (controller.md §8.5).
SENSOR_DATA = RELIABLE._replace(depth=5, reliability=QosReliability.BEST_EFFORT)


def make_qos(*, reliable: bool, transient_local: bool = False, depth: int = 10,
             keep_all: bool = False) -> Qos:
    """A bag QoS entry from the policies that matter for matching; durations default (0)."""
    return RELIABLE._replace(
        history=QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=(QosDurability.TRANSIENT_LOCAL if transient_local
                    else QosDurability.VOLATILE))


def playback_qos(offered: Sequence[Qos]) -> Qos:
    """The profile a player offers for a topic recorded with ``offered`` publisher profiles.

    As rosbag2's player (player.cpp, qos.cpp): no recorded profile gives the default
    (reliable, volatile). Otherwise every original subscriber must still match: best effort
    if any recorded publisher was best effort, transient local only if all were (then with
    the recorded depth, which late joiners receive). A volatile topic gets a depth of at
    least :data:`PLAYBACK_MIN_DEPTH`, because graphs report history as unknown (depth 0) and
    a shallow reliable queue drops messages when playing faster than real time.
    """
    known = [q for q in offered if q.reliability in (QosReliability.RELIABLE,
                                                     QosReliability.BEST_EFFORT)]
    if not known:
        return RELIABLE._replace(depth=PLAYBACK_MIN_DEPTH)
    reliable = all(q.reliability == QosReliability.RELIABLE for q in known)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in known)
    depth = max(q.depth for q in known)
    depth = max(depth, 1) if latched else max(depth, PLAYBACK_MIN_DEPTH)
    return make_qos(reliable=reliable, transient_local=latched, depth=depth)


def describe_qos(qos: Qos) -> str:
    """Short text, e.g. ``best_effort/volatile/keep_last(5)``."""
    history = (f'keep_last({qos.depth})' if qos.history == QosHistory.KEEP_LAST
               else qos.history.name.lower())
    return f'{qos.reliability.name.lower()}/{qos.durability.name.lower()}/{history}'
