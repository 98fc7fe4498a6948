"""Plan following, progress watchdog and recovery around the hybrid automaton (pure).

:class:`Supervisor` runs once per control tick in place of a bare
:meth:`~.automaton.HybridController.tick`:

1. during a back-off (:mod:`.recovery`) it returns the back-off velocity; when the back-off
   ends it requests a new plan (when it follows one) or advances the carrot, and resets the
   hybrid state (q = 1, p = 0, c = c0);
2. with a plan (:mod:`.carrot`) it updates the carrot; a new carrot becomes the automaton's
   target, which resets the hybrid state as a new goal does;
3. it ticks the automaton and feeds the distance to its target to the progress watchdog
   (:mod:`.progress`); an INFEASIBLE tick whose target is in clear sight becomes the
   straight approach (below);
4. it derives the :class:`~.recovery.Status`; STUCK and BLOCKED start a recovery, or give
   FAILED once the bound is reached.

Straight approach (docs/controller.md §9.4): the automaton reports INFEASIBLE when its
target lies in the forbidden set H_q of the stored capsule (a final goal 1.5 m beside a 2 m
wall, a carrot beside a room's wall); its flow then comes to rest on ∂H_q, short of the
target, for good. It reports BLOCKED when two obstacles stay detected even at c_min: in a
0.9 m door a unicycle's controlled point, which sees both jambs grown by l, keeps only a few
centimetres to each. When the segment from x to the target keeps δ from every obstacle Ō_i
there is nothing left to avoid on the way, so in both cases the command is the attraction of
eq. (7), u = −k∇V_o saturated at v_max (mode GO_TO_GOAL), for as long as the segment stays
clear of every Ō_i (hysteresis δ: no chatter at the margin). Disk worlds that satisfy A1 and
A2 never give INFEASIBLE or BLOCKED, so the paper's law is unchanged there.

Without a plan the target is the goal (``goal_pose``); the recovery is then the back-off and
the reset of the hybrid state, which is what ends the dithering of dense clusters: the reset
restores c = c0, whose detection disk keeps the entry point outside H_1 ∩ H_2 (see
docs/design.md, "Dithering").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

from .automaton import HybridController, Mode, TickResult, saturate
from .carrot import CarrotParams, CarrotTracker, in_sight
from .geometry import Obstacles, Vec
from .potentials import attraction_gradient
from .progress import ProgressParams, ProgressWatchdog
from .recovery import TERMINAL, Recovery, RecoveryParams, Status


@dataclass(frozen=True)
class Supervision:
    """One supervised tick: the status, why, and the command.

    ``tick`` is the automaton's result (None during a back-off or after FAILED); ``u`` is the
    world-frame command (the tick's, the back-off's, or zero); ``replan`` is True on the tick
    a new plan is requested.
    """

    status: Status
    reason: str
    tick: TickResult | None
    u: Vec
    replan: bool = False


class Supervisor:
    """Carrot + watchdog + recovery around one :class:`HybridController` (module docstring)."""

    def __init__(self, controller: HybridController, carrot: CarrotParams | None = None,
                 progress: ProgressParams | None = None,
                 recovery: RecoveryParams | None = None) -> None:
        self.controller = controller
        self.tracker = CarrotTracker(carrot)
        self.watchdog = ProgressWatchdog(progress)
        self.recovery = Recovery(recovery)
        self.status = Status.NAVIGATING
        self.reason = ''
        self.replans_requested = 0
        self.straight = False                  # the straight approach to an INFEASIBLE target
        self._final: Vec = controller.target

    # -- goal and plan ---------------------------------------------------------------------
    @property
    def goal(self) -> Vec:
        """The final goal: the plan's last point, or the goal_pose target."""
        return self._final

    def set_goal(self, target: Sequence[float]) -> None:
        """A goal without a plan: the automaton's target; the plan (if any) is dropped.

        The goal of the plan being followed (a planner's plan can arrive before the goal it
        answers) keeps the plan.
        """
        if self.tracker.active and math.dist(self.tracker.goal, target) <= 1e-6:
            return
        self.tracker.clear()
        self.controller.set_target(target)
        self._final = self.controller.target
        self._new_goal()

    def set_plan(self, points: Sequence[Sequence[float]]) -> str | None:
        """Follow ``points`` (odom frame); a reason if rejected. Empty: stop following.

        A plan to a different final goal is a new goal (the recovery count restarts); a
        replanned path to the same goal keeps the count.
        """
        had_plan, before = self.tracker.active, self.tracker.points
        problem = self.tracker.set_plan(points)
        if problem:
            return problem
        if had_plan and self.tracker.points is before:      # the same plan again
            return None
        if not self.tracker.active:
            if had_plan:                             # back to the final goal alone
                self.controller.set_target(self._final)
            return None
        goal = self.tracker.goal
        if math.dist(goal, self._final) > 1e-6 or self.status in TERMINAL:
            self._final = goal
            self._new_goal()
        return None

    def _new_goal(self) -> None:
        self.recovery.new_goal()
        self.watchdog.reset()
        self.status, self.reason = Status.NAVIGATING, ''

    # -- the tick ------------------------------------------------------------------------
    def tick(self, x: Sequence[float], obstacles: Obstacles, t: float,
             perceived: Obstacles | None = None) -> Supervision:
        """Back-off, carrot, automaton tick, watchdog and status for measured x at time t.

        ``obstacles`` is the automaton's view; ``perceived`` (default ``obstacles``) every
        obstacle perceived, for the carrot, the straight approach's line of sight and the
        back-off: the automaton's view may keep one member of an overlapping group, and a
        line through the others is no line of sight, nor a way out between them
        (:meth:`.carrot.CarrotTracker.update`).
        """
        perceived = obstacles if perceived is None else perceived
        if self.status is Status.FAILED:
            return Supervision(Status.FAILED, self.reason, None, (0.0, 0.0))
        replan = False
        if self.recovery.active:
            prm = self.controller.params
            u = self.recovery.command(t, x, perceived, prm.v_max, prm.dt)
            if u is not None:
                return self._set(Supervision(Status.RECOVERING, self.recovery.reason, None, u))
            replan = self._after_backoff(x, perceived)
        if self.tracker.active:
            prm = self.controller.params
            carrot = self.tracker.update(x, perceived, prm.delta, prm.c0 + prm.epsilon)
            if self.tracker.changed:
                self.controller.set_target(carrot)
                self.watchdog.reset()
        tick = self._straight(x, perceived, self.controller.tick(x, obstacles, t))
        if tick.mode is Mode.REACHED and self.tracker.active and not self.tracker.at_goal:
            self.controller.set_target(self.tracker.advance(x, perceived,
                                                            self.controller.params.delta))
        target = self.controller.target
        stuck = self.watchdog.update(t, math.dist(x, target), tick.mode is Mode.ESCAPE)
        status, reason = self._status(tick, stuck, t)
        if status in (Status.STUCK, Status.BLOCKED):
            status, reason = self._trigger(t, x, perceived, status, reason)
        return self._set(Supervision(status, reason, tick, tick.u, replan))

    def _straight(self, x: Sequence[float], obstacles: Obstacles, tick: TickResult
                  ) -> TickResult:
        """An INFEASIBLE or BLOCKED tick with the target in clear sight: the attraction of
        eq. (7)."""
        if tick.mode not in (Mode.INFEASIBLE, Mode.BLOCKED):
            self.straight = False
            return tick
        prm, target = self.controller.params, self.controller.target
        self.straight = in_sight(x, target, obstacles, 0.0 if self.straight else prm.delta)
        if not self.straight:
            return tick
        g = attraction_gradient(x, target, prm.attraction_cap)
        u = saturate((-prm.k * g[0], -prm.k * g[1]), prm.v_max)
        why = 'infeasible for the wedge' if tick.mode is Mode.INFEASIBLE else 'blocked'
        return dataclasses.replace(tick, u=u, mode=Mode.GO_TO_GOAL,
                                   reason=f'target {why} but in clear sight: straight approach')

    def _status(self, tick: TickResult, stuck: bool, t: float) -> tuple[Status, str]:
        if tick.mode is Mode.REACHED:
            return Status.REACHED, 'goal reached'
        if tick.mode is Mode.BLOCKED:
            return Status.BLOCKED, 'two or more obstacles detected even at c_min'
        if stuck:
            prm = self.watchdog.params
            return Status.STUCK, (f'distance to the target has not decreased by '
                                  f'{prm.min_progress_m:g} m in {self.watchdog.age(t):.1f} s '
                                  f'({self.watchdog.escapes} ESCAPE episodes)')
        if tick.mode.value == 'INFEASIBLE' or (self.tracker.active and not self.tracker.feasible):
            return Status.INFEASIBLE, 'no carrot on the plan is feasible for every obstacle'
        return Status.NAVIGATING, ''

    def _trigger(self, t: float, x: Sequence[float], obstacles: Obstacles, status: Status,
                 reason: str) -> tuple[Status, str]:
        """STUCK/BLOCKED: start a back-off, or FAILED when the bound is reached."""
        if self.recovery.params.max_recoveries == 0:
            return status, reason
        if self.recovery.start(t, x, obstacles, f'{status.value}: {reason}',
                               self.controller.target):
            return status, reason
        return Status.FAILED, (f'{status.value} after {self.recovery.count} recoveries '
                               f'(max_recoveries): {reason}; stopped')

    def _after_backoff(self, x: Sequence[float], perceived: Obstacles) -> bool:
        """End of a back-off: reset the hybrid state; with a plan, advance the carrot and
        request a new plan (returns True then)."""
        self.controller.reset()
        self.watchdog.reset()
        if not self.tracker.active:
            return False
        self.controller.set_target(self.tracker.advance(x, perceived,
                                                        self.controller.params.delta))
        self.replans_requested += 1
        return True

    def _set(self, supervision: Supervision) -> Supervision:
        self.status, self.reason = supervision.status, supervision.reason
        return supervision
