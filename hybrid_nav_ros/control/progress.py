"""Progress watchdog: STUCK when the distance to the target stops shrinking.

A robot can keep moving and still get nowhere: in a dense cluster of disks the hybrid law may
alternate ESCAPE and GO_TO_GOAL inside a pocket a few centimetres wide for a minute. Speed or
displacement checks miss that; the distance to the target (the carrot of a plan, or the goal)
does not. The watchdog keeps a reference distance: each time the distance falls at least
``min_progress_m`` below it, the reference moves there (with its time). STUCK once the
reference is older than ``window_s``. A new target restarts the window.

Dithering (ESCAPE ↔ GO_TO_GOAL between close disks) makes no progress and enters ESCAPE every
few ticks; ``max_escapes`` ESCAPE episodes without progress give STUCK at once, long before
the window ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import check_fields, param_field


@dataclass(frozen=True)
class ProgressParams:
    """Settings of the progress watchdog (live-tunable)."""

    window_s: float = param_field(
        10.0, 's', 'STUCK when the distance to the carrot/goal has not decreased by '
        'min_progress_m for this long; 0 disables the watchdog', low=0.0, high=600.0)
    min_progress_m: float = param_field(
        0.2, 'm', 'decrease of the distance to the carrot/goal that counts as progress',
        low=0.0, low_open=True, high=10.0)
    max_escapes: int = param_field(
        10, '1', 'STUCK also after this many ESCAPE episodes without progress (dithering); '
        '0 disables', low=0, high=10000)

    def __post_init__(self) -> None:
        check_fields(self)


class ProgressWatchdog:
    """Reference distance and time of the last progress; :meth:`update` says STUCK."""

    def __init__(self, params: ProgressParams | None = None) -> None:
        self.params = params if params is not None else ProgressParams()
        self._ref_distance = math.inf
        self._ref_t: float | None = None
        self._escapes = 0
        self._escaping = False
        self.stuck = False

    def set_params(self, params: ProgressParams) -> None:
        """New validated settings, used from the next update on (the window is kept)."""
        self.params = params

    def reset(self) -> None:
        """Forget the reference: a new target, or a recovery, restarts the window."""
        self._ref_distance, self._ref_t, self.stuck = math.inf, None, False
        self._escapes, self._escaping = 0, False

    def update(self, t: float, distance: float, escaping: bool = False) -> bool:
        """Feed the distance to the target at time t [s] and whether the tick was an ESCAPE;
        True (STUCK) once progress stalled."""
        prm = self.params
        if self._ref_t is None or distance <= self._ref_distance - prm.min_progress_m:
            self._ref_distance, self._ref_t, self._escapes = distance, t, 0
        self._escapes += int(escaping and not self._escaping)
        self._escaping = escaping
        self.stuck = (prm.window_s > 0.0 and t - self._ref_t >= prm.window_s) or \
            (prm.max_escapes > 0 and self._escapes >= prm.max_escapes)
        return self.stuck

    @property
    def escapes(self) -> int:
        """ESCAPE episodes since the last progress."""
        return self._escapes

    def age(self, t: float) -> float:
        """Seconds since the last progress at time t (0 before any)."""
        return 0.0 if self._ref_t is None else t - self._ref_t
