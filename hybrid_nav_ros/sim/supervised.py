"""The supervised controller (plan, carrot, watchdog, recovery) in the offline simulator.

:func:`~.closed_loop.simulate` drives anything with ``tick(x, obstacles, t) -> TickResult``.
:class:`SupervisedController` wraps a :class:`~..control.supervisor.Supervisor` that way: an
automaton tick is returned as it is; a back-off tick as an ESCAPE-mode result with the
back-off velocity; a BLOCKED tick that starts a back-off as ESCAPE (the run goes on into
the recovery, as the node's does); FAILED as a BLOCKED-mode stop (so the simulation ends
there). The
supervisor's status history is kept in :attr:`SupervisedController.log`.
"""

from __future__ import annotations

import dataclasses

from typing import Sequence

import numpy as np

from ..control.automaton import HybridController, Mode, TickResult
from ..control.carrot import CarrotParams
from ..control.geometry import Obstacles
from ..control.params import ControllerParams
from ..control.progress import ProgressParams
from ..control.recovery import RecoveryParams, Status
from ..control.supervisor import Supervisor


class SupervisedController:
    """A :class:`Supervisor` around a fresh :class:`HybridController`, for ``simulate``."""

    def __init__(self, params: ControllerParams, target: Sequence[float],
                 plan: np.ndarray | None = None, carrot: CarrotParams | None = None,
                 progress: ProgressParams | None = None,
                 recovery: RecoveryParams | None = None) -> None:
        self.controller = HybridController(params, target)
        self.supervisor = Supervisor(self.controller, carrot, progress, recovery)
        if plan is not None:
            problem = self.supervisor.set_plan(plan)
            if problem:
                raise ValueError(problem)
        self.log: list[tuple[float, Status, str]] = []

    @property
    def state(self):
        """The automaton's discrete state (for StallGuard and the trajectory)."""
        return self.controller.state

    def tick(self, x: Sequence[float], obstacles: Obstacles, t: float = 0.0) -> TickResult:
        """One supervised tick as a TickResult (see the module docstring)."""
        s = self.supervisor.tick(x, obstacles, t)
        if not self.log or self.log[-1][1] is not s.status:
            self.log.append((t, s.status, s.reason))
        if s.tick is not None and s.status is Status.BLOCKED and self.supervisor.recovery.active:
            return dataclasses.replace(s.tick, mode=Mode.ESCAPE)   # a back-off follows
        if s.tick is not None:
            return s.tick
        mode = Mode.BLOCKED if s.status is Status.FAILED else Mode.ESCAPE
        return TickResult(s.u, mode, self.controller.state)

    def first(self, status: Status) -> float | None:
        """Time [s] the status was first entered, or None."""
        return next((t for t, s, _ in self.log if s is status), None)
