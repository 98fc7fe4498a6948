"""A simulator that follows another clock (``publish_clock: false``): which steps are due.

Two simulators of one scene must share one time: the first publishes ``/clock``, the second
follows it. The follower keeps its fixed step but no wall timer: each ``/clock`` message
says how far the shared time got, and :meth:`ClockFollower.steps_due` says how many steps
bring the follower's own time up to it. The follower's stamp of step ``n`` is
``origin + n·step``, where ``origin`` is the first clock received (minus the steps already
made), so both robots' odometry and scans carry stamps of the one shared time base.

A clock that goes backwards (a restarted leader, a bag played again) or jumps ahead by
more than :data:`MAX_CATCH_UP_S` re-anchors the origin instead of replaying the gap: the
follower never simulates minutes in one callback, and its stamps jump with the clock.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Largest gap [s of simulated time] the follower catches up by stepping; beyond it re-anchors.
MAX_CATCH_UP_S = 1.0
#: ``Due.reanchored`` of the first clock message (the origin is set, no step is due yet).
FIRST_CLOCK = 'first clock'


@dataclass(frozen=True)
class Due:
    """What to do on one clock message: steps to make, and why the origin moved (if it did)."""

    steps: int
    reanchored: str = ''


class ClockFollower:
    """Maps an external clock onto whole simulation steps of ``step_s`` seconds."""

    def __init__(self, step_s: float) -> None:
        self.step_ns = round(step_s * 1e9)
        if self.step_ns <= 0:
            raise ValueError(f'step_s must be > 0, got {step_s!r}')
        self.origin_ns: int | None = None

    def stamp_ns(self, steps: int) -> int:
        """The shared-clock time of the follower's step ``steps`` (an origin is required)."""
        if self.origin_ns is None:
            raise RuntimeError('no clock received yet')
        return self.origin_ns + steps * self.step_ns

    def steps_due(self, clock_ns: int, steps: int) -> Due:
        """Steps that bring the follower (now at step ``steps``) up to ``clock_ns``."""
        if self.origin_ns is None:
            self.origin_ns = clock_ns - steps * self.step_ns
            return Due(0, FIRST_CLOCK)
        gap_ns = clock_ns - self.stamp_ns(steps)
        if gap_ns < 0:
            return self._reanchor(clock_ns, steps,
                                  f'the clock went back by {-gap_ns * 1e-9:.3f} s')
        due = gap_ns // self.step_ns
        if due * self.step_ns > MAX_CATCH_UP_S * 1e9:
            return self._reanchor(clock_ns, steps, f'the clock jumped ahead by '
                                  f'{gap_ns * 1e-9:.3f} s (> {MAX_CATCH_UP_S:g} s)')
        return Due(int(due))

    def _reanchor(self, clock_ns: int, steps: int, why: str) -> Due:
        self.origin_ns = clock_ns - steps * self.step_ns
        return Due(0, why)
