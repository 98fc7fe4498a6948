"""The hybrid automaton of the paper as a discrete-time tick (SPEC §5.2).

State χ = (x, ℓ, p, c, q) (paper §IV-C); x is an input. Each :meth:`HybridController.tick`
first applies jumps to the measured state in the priority D1b > D1a > D2 > D3 (the paper's
jump map (10) with HyEQ rule 1), at most J_MAX of them, then evaluates the flow map
κ = −k∇V_q (eq. 11–12) on the post-jump data, with the ESCAPE fallback, the discrete-time
step guard and saturation. Every jump is returned as a :class:`JumpEvent`.

Jump sets and maps (SPEC §5.1):
    D1b  |P_c| ≥ 2                          G1b  c⁺ = η^m c (least m with |P| ≤ 1, c⁺ ≥ c_min)
    D1a  |P_c| = 1, p = 0 or ℓ_id ≠ i*       G1a  ℓ⁺ = o_i*, p⁺ = 1 (q kept)
    D2   |P_c| = 1, p ≥ 1, V_q ≥ h V_(3−q)   G2   q⁺ = 3 − q
    D3   |P_c| = 0, |P_(c0+ε)| = 0, p ≥ 1 or c ≠ c0    G3  p⁺ = 0, c⁺ = c0, ℓ⁺ = none
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field
from typing import Sequence

from ..errors import HybridNavError
from .geometry import ObstacleFrame, Obstacles, Vec, wedge_distance
from .params import ControllerParams
from .potentials import attraction, attraction_gradient, barrier_slope, barrier_term


class Mode(str, enum.Enum):
    """What the tick did with the robot (flow set or fallback)."""

    GO_TO_GOAL = 'GO_TO_GOAL'      # C1/C3: u = −k∇V_o
    AVOIDING = 'AVOIDING'          # C2: u = −k∇V_q with the wedge barrier
    ESCAPE = 'ESCAPE'              # x ∈ H_1 ∩ H_2 or inside a ball: move out (SPEC §5.4)
    BLOCKED = 'BLOCKED'            # ≥ 2 obstacles detected even at c_min: stop
    REACHED = 'REACHED'            # |x − x_t| ≤ tol_goal: stop
    JUMP_LIMIT = 'JUMP_LIMIT'      # J_MAX jumps without settling: stop (never expected)


JUMP_KINDS = ('D1a', 'D1b', 'D2', 'D3')


@dataclass(frozen=True)
class HybridState:
    """Discrete part of χ: q, p, c and the stored obstacle ℓ (id, centre, radius)."""

    q: int = 1
    p: int = 0
    c: float = 0.0
    ell_id: int | None = None
    ell: Vec | None = None
    ell_radius: float = 0.0

    def as_dict(self) -> dict:
        """JSON-friendly view for logs and ``~/state``."""
        return {'q': self.q, 'p': self.p, 'c': self.c, 'ell_id': self.ell_id,
                'ell': None if self.ell is None else list(self.ell)}


@dataclass(frozen=True)
class JumpEvent:
    """One jump: its rule, time, and the discrete state before and after it."""

    kind: str
    t: float
    before: HybridState
    after: HybridState
    reductions: int = 0            # G1b only: the m of c⁺ = η^m c


@dataclass
class TickResult:
    """Output of one tick: the command and what produced it."""

    u: Vec
    mode: Mode
    state: HybridState
    events: list[JumpEvent] = field(default_factory=list)
    potential: float = math.nan    # V_q(x) after the jumps (+inf in ESCAPE)
    detected: tuple[int, ...] = ()
    inside_ball: bool = False


class HybridController:
    """The paper's hybrid feedback for a point mass ẋ = u (eq. 1), SPEC §5.2."""

    def __init__(self, params: ControllerParams, target: Sequence[float]) -> None:
        self.params = params
        self.target: Vec = finite_point(target, 'target')
        self.state = HybridState(c=params.c0)
        self._flow_obstacle: tuple[ObstacleFrame, float, float] | None = None
        self._frame: ObstacleFrame | None = None      # the frame at ℓ, kept while ℓ, x_t stay
        self._max_jumps = params.max_jumps_per_tick

    # -- configuration ------------------------------------------------------------------
    def reset(self) -> None:
        """Initial data of SPEC §2: q = 1, p = 0, c = c0, no stored obstacle."""
        self.state = HybridState(c=self.params.c0)
        self._flow_obstacle = None
        self._frame = None

    def set_target(self, target: Sequence[float]) -> None:
        """New target. The obstacle frame depends on it (SPEC §3.2), so the state resets."""
        self.target = finite_point(target, 'target')
        self.reset()

    def set_params(self, params: ControllerParams) -> None:
        """Apply validated parameters from the next tick; c is clamped into [c_min, c0]."""
        self.params = params
        self._max_jumps = params.max_jumps_per_tick
        c = min(max(self.state.c, params.c_min), params.c0)
        self.state = dataclasses.replace(self.state, c=c)

    # -- the tick -----------------------------------------------------------------------
    def tick(self, x: Sequence[float], obstacles: Obstacles, t: float = 0.0) -> TickResult:
        """Jumps (priority D1b > D1a > D2 > D3), then the flow map, for measured x."""
        x = finite_point(x, 'position')
        if not obstacles.is_finite():
            raise HybridNavError('obstacles: centres and radii must be finite')
        prm = self.params
        self._flow_obstacle = None
        if math.hypot(x[0] - self.target[0], x[1] - self.target[1]) <= prm.goal_tolerance:
            return TickResult((0.0, 0.0), Mode.REACHED, self.state,
                              potential=attraction(x, self.target, prm.attraction_cap))
        scene = _Scene(x, obstacles, prm, attraction(x, self.target, prm.attraction_cap))
        events: list[JumpEvent] = []
        settled = False
        for _ in range(self._max_jumps):
            event = self._jump(scene, t)
            if event is None:
                settled = True
                break
            if event is Mode.BLOCKED:
                return TickResult((0.0, 0.0), Mode.BLOCKED, self.state, events,
                                  detected=scene.detect(self.state, self.state.c))
            events.append(event)
            self.state = event.after
        if not settled:
            return TickResult((0.0, 0.0), Mode.JUMP_LIMIT, self.state, events)
        return self._flow(scene, events)

    def _jump(self, scene: '_Scene', t: float) -> JumpEvent | Mode | None:
        """The highest-priority enabled jump; None in the flow set; BLOCKED if G1b cannot."""
        st, prm = self.state, self.params
        detected = scene.detect(st, st.c)
        if len(detected) >= 2:                                         # D1b
            cc, m = st.c, 0
            while prm.eta * cc >= prm.c_min:
                cc, m = prm.eta * cc, m + 1
                if len(scene.detect(st, cc)) <= 1:
                    break
            if m == 0 or len(scene.detect(st, cc)) >= 2:
                return Mode.BLOCKED                                    # c unchanged
            after = dataclasses.replace(st, c=cc, p=len(scene.detect(st, cc)))
            return JumpEvent('D1b', t, st, after, reductions=m)
        if len(detected) == 1:
            (i_star,) = detected
            if st.p == 0 or st.ell_id != i_star:                       # D1a
                centre, radius = scene.obstacle(i_star)
                after = dataclasses.replace(st, ell_id=i_star, ell=centre, ell_radius=radius,
                                            p=1)
                return JumpEvent('D1a', t, st, after)
            frame = self._frame_at(st.ell)                             # D2
            v_q = self._potential(scene, frame, st.q, st.ell_radius)
            v_r = self._potential(scene, frame, 3 - st.q, st.ell_radius)
            if not (math.isinf(v_q) and math.isinf(v_r)) and v_q >= prm.hysteresis * v_r:
                return JumpEvent('D2', t, st, dataclasses.replace(st, q=3 - st.q))
            return None
        if (st.p >= 1 or st.c != prm.c0) and not scene.detect(st, prm.c0 + prm.epsilon):
            after = HybridState(q=st.q, p=0, c=prm.c0)                 # D3
            return JumpEvent('D3', t, st, after)
        return None

    def _flow(self, scene: '_Scene', events: list[JumpEvent]) -> TickResult:
        """Flow map on the post-jump data: C1/C3, C2, or the ESCAPE fallback (SPEC §5.2)."""
        st, prm, x = self.state, self.params, scene.x
        detected = scene.detect(st, st.c)
        if not detected:                                               # C1 / C3, eq. (7)
            g = attraction_gradient(x, self.target, prm.attraction_cap)
            u = (-prm.k * g[0], -prm.k * g[1])
            return TickResult(saturate(u, prm.v_max), Mode.GO_TO_GOAL, st, events,
                              scene.attraction, ())
        frame = self._frame_at(st.ell)
        r_s = prm.safety_radius(st.ell_radius)
        d, g = scene.wedge(frame, st.q, r_s)
        radial = (x[0] - st.ell[0], x[1] - st.ell[1])
        n = math.hypot(*radial)
        if n < st.ell_radius:                                          # inside the ball: radial
            u = (prm.v_max * radial[0] / n, prm.v_max * radial[1] / n) if n else (prm.v_max, 0.0)
            return TickResult(u, Mode.ESCAPE, st, events, math.inf, detected, inside_ball=True)
        if d <= 0.0:                                                   # ESCAPE: x ∈ H_1 ∩ H_2
            if d < -r_s:                                               # inside C0_q: other side
                st = dataclasses.replace(st, q=3 - st.q)
                self.state = st
                d, g = scene.wedge(frame, st.q, r_s)
            if st.c < prm.c0:                     # entered at a reduced c (issue 15 dithering)
                t = tangential_escape(g, radial, n)
                reach = st.c + 2.0 * prm.v_max * prm.dt
                g = g if scene.approaches(t, st.ell_id, reach) else t
            u = (prm.v_max * g[0], prm.v_max * g[1])
            return TickResult(u, Mode.ESCAPE, st, events, math.inf, detected)
        length = prm.barrier_scale(st.ell_radius)
        ga = attraction_gradient(x, self.target, prm.attraction_cap)
        s = barrier_slope(d, length, prm.kappa_b)                      # eq. (13)
        u = (-prm.k * (ga[0] + s * g[0]), -prm.k * (ga[1] + s * g[1]))  # eq. (12)
        speed = math.hypot(*u)
        if not math.isfinite(speed):          # d/L_b so small that the barrier term overflows:
            u, speed = g, 1.0                 # it dominates, so keep its direction, +∇d̃
        if speed * prm.dt > prm.beta * d:                              # step guard
            u = (u[0] * prm.beta * d / (speed * prm.dt), u[1] * prm.beta * d / (speed * prm.dt))
        v = scene.attraction + barrier_term(d, length, prm.kappa_b)    # eq. (8)
        self._flow_obstacle = (frame, r_s, length)
        return TickResult(saturate(u, prm.v_max), Mode.AVOIDING, st, events, v, detected)

    def _frame_at(self, ell: Vec) -> ObstacleFrame:
        """The obstacle frame at ℓ toward x_t (SPEC §3.2), rebuilt only when ℓ changes."""
        frame = self._frame
        if frame is None or frame.origin != ell:
            frame = self._frame = ObstacleFrame.toward(ell, self.target)
        return frame

    def _potential(self, scene: '_Scene', frame: ObstacleFrame, q: int, radius: float) -> float:
        """V_q(x, ℓ) of eq. (8) for |P(x, c)| = 1 (+inf where d̃_q ≤ 0)."""
        prm = self.params
        d, _ = scene.wedge(frame, q, prm.safety_radius(radius))
        return scene.attraction + barrier_term(d, prm.barrier_scale(radius), prm.kappa_b)

    def flow_potential(self, x: Sequence[float]) -> float:
        """V_q at x with the data of the last flow (barrier kept if it was active).

        Lets callers check that V_q does not increase along a flow step (paper Fig. 6).
        """
        prm = self.params
        v = attraction(x, self.target, prm.attraction_cap)
        if self._flow_obstacle is None:
            return v
        frame, r_s, length = self._flow_obstacle
        d, _ = wedge_distance(x, frame, self.state.q, r_s)
        return v + barrier_term(d, length, prm.kappa_b)


class _Scene:
    """What the jumps and the flow of one tick share at the measured x: the distances to
    every obstacle, V_o(x), and (memoised) the detections P(x, c) and the wedge distances."""

    def __init__(self, x: Vec, obstacles: Obstacles, params: ControllerParams,
                 attraction_value: float) -> None:
        self.x = x
        self.params = params
        self.attraction = attraction_value                 # V_o(x), eq. (6)
        self._detections: dict[tuple, tuple[int, ...]] = {}
        self._wedges: dict[tuple, tuple[float, Vec]] = {}
        self._obstacles = obstacles
        self._ids = obstacles.ids
        self._radii = obstacles.radii.tolist()
        x0, x1 = x
        self._dist = [math.hypot(x0 - a, x1 - b) for a, b in obstacles.centres.tolist()]

    def obstacle(self, obstacle_id: int) -> tuple[Vec, float]:
        """Centre and radius of an obstacle by id (a handful of ids: a tuple search)."""
        k = self._ids.index(obstacle_id)
        c = self._obstacles.centres[k]
        return (float(c[0]), float(c[1])), self._radii[k]

    def detect(self, st: HybridState, cc: float) -> tuple[int, ...]:
        """P(x, cc) (eq. 5) plus the hold rule for the stored ℓ (SPEC §3.1)."""
        holds = st.p >= 1 and st.ell_id is not None
        key = (cc, st.ell_id, st.ell, st.ell_radius) if holds else (cc,)
        found = self._detections.get(key)
        if found is None:
            found = self._detections[key] = self._detect(st, cc, holds)
        return found

    def approaches(self, direction: Vec, ell_id: int | None, reach: float) -> bool:
        """True if moving along ``direction`` brings x nearer any obstacle but ℓ whose disk is
        within ``reach`` of x."""
        x0, x1 = self.x
        for (a, b), d, r, i in zip(self._obstacles.centres.tolist(), self._dist, self._radii,
                                   self._ids):
            if i != ell_id and d - r <= reach and \
                    direction[0] * (x0 - a) + direction[1] * (x1 - b) < 0.0:
                return True
        return False

    def _detect(self, st: HybridState, cc: float, holds: bool) -> tuple[int, ...]:
        found = [i for i, d, r in zip(self._ids, self._dist, self._radii) if d <= r + cc]
        if holds and st.ell_id not in found and st.ell_id in self._ids:
            d = math.hypot(self.x[0] - st.ell[0], self.x[1] - st.ell[1])
            if d <= st.ell_radius + cc + self.params.epsilon_hold:
                found.append(st.ell_id)
        return tuple(found)

    def wedge(self, frame: ObstacleFrame, q: int, r_s: float) -> tuple[float, Vec]:
        """d̃_q(x, ℓ) and its gradient (SPEC §3.4) for the frame at ℓ."""
        key = (frame.origin, q, r_s)
        value = self._wedges.get(key)
        if value is None:
            value = self._wedges[key] = wedge_distance(self.x, frame, q, r_s)
        return value


def tangential_escape(g: Vec, radial: Vec, n: float) -> Vec:
    """The ESCAPE direction after a reduction of c: ∇d̃_q without its component along x − ℓ.

    At c < c0 the detection circle |x − ℓ| = b_o + c lies partly inside H_1 ∩ H_2 (the
    diamond of half-extent √2·r_s along ±e1), so an obstacle met from behind or in front is
    entered there. ∇d̃_q points 45° away from ℓ: it leaves the detection band before H_q, the
    hold drops, GO_TO_GOAL pulls x back in, and ESCAPE ↔ GO_TO_GOAL alternate (dithering).
    Moving along the circle instead (the tangential part of ∇d̃_q, toward the side q passes)
    keeps ℓ detected until x reaches W_q, where the wedge flow takes over; |x − ℓ| never
    decreases along it (a tangent step grows it to second order). Where ∇d̃_q is radial
    (x within r_s of ℓ) it is kept; the caller also keeps it when the tangent would approach
    another obstacle within c + 2·v_max·Δt (two steps: one of them the loop's latency), since
    the tangent runs along ℓ, possibly into a close neighbour.
    """
    ux, uy = radial[0] / n, radial[1] / n
    along = g[0] * ux + g[1] * uy
    tx, ty = g[0] - along * ux, g[1] - along * uy
    m = math.hypot(tx, ty)
    return (tx / m, ty / m) if m > 1e-6 else g


def saturate(u: Vec, v_max: float) -> Vec:
    """Scale u to |u| ≤ v_max, keeping its direction (still a descent direction)."""
    n = math.hypot(u[0], u[1])
    if n > v_max:
        return (u[0] * v_max / n, u[1] * v_max / n)
    return u


def finite_point(p: Sequence[float], name: str) -> Vec:
    """``p`` as two floats, or HybridNavError naming ``name`` if malformed or non-finite."""
    try:
        a, b = float(p[0]), float(p[1])
    except (TypeError, ValueError, IndexError):
        raise HybridNavError(f'{name}: expected two numbers, got {p!r}') from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise HybridNavError(f'{name}: must be finite, got ({a}, {b})')
    return (a, b)
