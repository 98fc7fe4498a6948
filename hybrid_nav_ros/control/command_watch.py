"""Is anybody executing the commands? Two checks that turn a silent dead loop into a warning.

A controller can command motion forever while nothing moves: its ``cmd_vel`` type does not
match the base's (Twist vs TwistStamped: DDS matches no subscriber, no error anywhere), a
``-p`` override was dropped by a later ``--params-file``, the base is off, odometry comes
from elsewhere. :class:`CommandWatch` notices both symptoms from what the node can see:

* No matched subscriber: the command publisher has matched no subscriber for
  ``no_subscriber_timeout_s`` while the commands asked for motion. When subscribers of
  another type exist on the topic, the warning names the type and the
  ``enable_stamped_cmd_vel`` setting that would match them.
* Odometry does not move: over a window of at least ``stall_timeout_s`` of commanded motion
  the pose moved less than ``stall_distance_m`` and turned less than ``stall_angle_rad``,
  although the commands asked for at least twice one of those (∫|v|dt ≥ 2·d or ∫|ω|dt ≥
  2·a). Motion beyond the thresholds restarts the window; a zero command or a missing
  pose ends it.

Times are the controller's ROS time (sim time under ``use_sim_time``); the node throttles
the log lines, this module only decides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

from .params import check_fields, param_field

TWIST = 'geometry_msgs/msg/Twist'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'


@dataclass(frozen=True)
class CommandWatchParams:
    """Thresholds of the two checks (module docstring); a timeout of 0 disables its check."""

    no_subscriber_timeout_s: float = param_field(
        1.0, 's', 'warn when cmd_vel has matched no subscriber for this long while commanding '
        'motion (a Twist/TwistStamped mismatch matches nothing); 0 disables', low=0.0)
    stall_timeout_s: float = param_field(
        2.0, 's', 'warn when odometry has not moved for this long while commanding motion; '
        '0 disables', low=0.0)
    stall_distance_m: float = param_field(
        0.01, 'm', 'odometry that moved less than this (and turned less than '
        'stall_angle_rad) has not moved; the commands must ask for twice that',
        low=0.0, low_open=True)
    stall_angle_rad: float = param_field(
        0.05, 'rad', 'odometry that turned less than this (and moved less than '
        'stall_distance_m) has not moved', low=0.0, low_open=True, high=math.pi)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass
class _Window:
    """Commanded motion since ``t``, measured from ``pose``."""

    t: float
    pose: tuple[float, float, float]
    last_t: float
    path: float = 0.0           # ∫|v| dt [m]
    turn: float = 0.0           # ∫|ω| dt [rad]


class CommandWatch:
    """The two checks of the module docstring, each fed once per control tick."""

    def __init__(self, params: CommandWatchParams | None = None) -> None:
        self.params = params if params is not None else CommandWatchParams()
        self._window: _Window | None = None
        self._unmatched_since: float | None = None

    def unmatched(self, t: float, moving: bool, matched: int, own_type: str,
                  subscriber_types: Iterable[str]) -> str:
        """The no-subscriber warning for this tick, or ''.

        ``moving``: the command asks for motion; ``matched``: the publisher's matched
        subscriptions; ``subscriber_types``: the types of every subscription on the command
        topic (matched or not), ``own_type`` the publisher's.
        """
        timeout = self.params.no_subscriber_timeout_s
        if not moving or matched > 0 or timeout == 0.0:
            self._unmatched_since = None
            return ''
        if self._unmatched_since is None or t < self._unmatched_since:
            self._unmatched_since = t
        waited = t - self._unmatched_since
        if waited < timeout:
            return ''
        return unmatched_text(waited, own_type, set(subscriber_types))

    def stalled(self, t: float, pose: Sequence[float] | None, speed: float,
                turn_rate: float) -> str:
        """The odometry-does-not-move warning for this tick, or ''.

        ``pose``: the latest odometry (x, y, yaw), None if none; ``speed``/``turn_rate``: the
        command's |v| [m/s] and |ω| [rad/s] (both 0: no motion commanded, the window ends).
        """
        prm = self.params
        idle = speed == 0.0 and turn_rate == 0.0
        if idle or pose is None or prm.stall_timeout_s == 0.0 \
                or not all(map(math.isfinite, pose)):
            self._window = None
            return ''
        pose = (float(pose[0]), float(pose[1]), float(pose[2]))
        w = self._window
        if w is None or t < w.last_t:
            self._window = _Window(t, pose, t)
            return ''
        w.path += speed * (t - w.last_t)
        w.turn += turn_rate * (t - w.last_t)
        w.last_t = t
        moved = math.hypot(pose[0] - w.pose[0], pose[1] - w.pose[1])
        turned = abs(math.remainder(pose[2] - w.pose[2], 2.0 * math.pi))
        if moved >= prm.stall_distance_m or turned >= prm.stall_angle_rad:
            self._window = _Window(t, pose, t)
            return ''
        asked = w.path >= 2.0 * prm.stall_distance_m or w.turn >= 2.0 * prm.stall_angle_rad
        if t - w.t < prm.stall_timeout_s or not asked:
            return ''
        return (f'odometry has not moved in {t - w.t:.1f} s ({moved:.3f} m, {turned:.3f} rad) '
                f'while the commands asked for {w.path:.2f} m and {w.turn:.2f} rad: is the '
                'base executing cmd_vel (type, topic, enable_stamped_cmd_vel) and is odom its '
                'odometry?')


def unmatched_text(waited: float, own_type: str, subscriber_types: set[str]) -> str:
    """The no-subscriber warning, naming the setting that fixes a Twist/TwistStamped mismatch."""
    text = (f'cmd_vel has matched no subscriber for {waited:.1f} s while commanding motion: '
            f'nothing executes the commands. This controller publishes {own_type}')
    others = sorted(subscriber_types - {own_type})
    if others:
        text += f'; the topic\'s subscribers take {", ".join(others)}'
        fix = {TWIST_STAMPED: 'true', TWIST: 'false'}
        wanted = [fix[o] for o in others if o in fix]
        if wanted:
            text += f': set enable_stamped_cmd_vel:={wanted[0]}'
    else:
        text += ' and nobody subscribes to the topic (remapping? namespace?)'
    return (text + '. A -p given before --params-file loses to the file, which sets every '
            'parameter: put -p overrides after it')
