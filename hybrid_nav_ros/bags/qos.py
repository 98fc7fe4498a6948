"""QoS profiles as rosbag2 stores them (rosbags ``Qos``), and the rules that pick one.

rclpy's ``QoSProfile`` enums carry the same integer values as rosbags' (RMW values), so the
nodes convert by value; this module stays free of rclpy. Durations are written as 0
("default"), never as the RMW "infinite" sentinels, a known cross-RMW hazard
(ros2/rosbag2#656, CONVENTIONS §4.4).
"""

from __future__ import annotations

from typing import Sequence

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

_ZERO = QosTime(0, 0)

#: KEEP_LAST 10, RELIABLE, VOLATILE: rclpy's "depth 10" profile and rosbag2's playback default.
RELIABLE = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
               _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)

#: ``qos_profile_sensor_data``: KEEP_LAST 5, BEST_EFFORT, VOLATILE (CONVENTIONS §2.5).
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

    Follows rosbag2 (player.cpp, qos.cpp): with no recorded profile, the default
    (reliable, volatile, depth 10). Otherwise the most permissive common profile, so every
    original subscriber still matches: best effort if any recorded publisher was best effort
    (a reliable one would not reach a best-effort-only consumer's expectations, and a
    reliable subscriber that accepted best effort before would not have matched anyway),
    transient local only if all were. Depth is the largest recorded one.
    """
    known = [q for q in offered if q.reliability in (QosReliability.RELIABLE,
                                                     QosReliability.BEST_EFFORT)]
    if not known:
        return RELIABLE
    reliable = all(q.reliability == QosReliability.RELIABLE for q in known)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in known)
    depth = max(max(q.depth for q in known), 1)
    return make_qos(reliable=reliable, transient_local=latched, depth=depth)


def describe_qos(qos: Qos) -> str:
    """Short text, e.g. ``best_effort/volatile/keep_last(5)``."""
    history = (f'keep_last({qos.depth})' if qos.history == QosHistory.KEEP_LAST
               else qos.history.name.lower())
    return f'{qos.reliability.name.lower()}/{qos.durability.name.lower()}/{history}'
