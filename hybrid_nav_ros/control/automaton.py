"""The hybrid automaton of the paper as a discrete-time tick (controller.md §5.2).

State χ = (x, ℓ, p, c, q) (paper §IV-C); x is an input. Each :meth:`HybridController.tick`
first applies jumps to the measured state in the priority D1b > D1a > D2 > D3 (the paper's
jump map (10) with HyEQ rule 1), at most J_MAX of them, then evaluates the flow map
κ = −k∇V_q (eq. 11–12) on the post-jump data, with the ESCAPE fallback, the discrete-time
step guard and saturation. Every jump is returned as a :class:`JumpEvent`.

Jump sets and maps (controller.md §5.1):
    D1b  |P_c| ≥ 2                          G1b  c⁺ = η^m c (least m with |P| ≤ 1, c⁺ ≥ c_min)
    D1a  |P_c| = 1, p = 0 or ℓ_id ≠ i*       G1a  ℓ⁺ = o_i*, p⁺ = 1 (q kept)
    D2   |P_c| = 1, p ≥ 1, V_q ≥ h V_(3−q)   G2   q⁺ = 3 − q
    D3   |P_c| = 0, |P_(c0+ε)| = 0, p ≥ 1 or c ≠ c0    G3  p⁺ = 0, c⁺ = c0, ℓ⁺ = none

Obstacles are capsules Ō_i = S_i ⊕ ρ_i·B̄ (REAL_WORLD R2; a disk when S_i = {o_i}): detection,
the hold band and the reset measure dist(x, Ō_i) against the per-capsule margin c_i (c0_i at
c = c0), the stored ℓ is the capsule (S, ρ_i) with the frame of :class:`CapsuleWedge`, the
barrier scale is L_b,i = min(L_b0, D_t,i) at the weight k_B = κ_B·L_b0, a target inside H_q
is reported as INFEASIBLE, and ESCAPE follows the capsule rule. Disks (every half axis zero)
take the unchanged code of controller.md §3–5, which these rules reduce to.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field
from typing import Sequence

from ..errors import HybridNavError
from .geometry import (CapsuleWedge, Obstacles, Vec, capsule_extra_margin,
                       capsule_figures, nearest_on_segment,
                       nearest_on_segments, surface_gaps, wedge_distance)
from .params import ControllerParams
from .potentials import attraction, attraction_gradient, barrier_slope, barrier_term


class Mode(str, enum.Enum):
    """What the tick did with the robot (flow set or fallback)."""

    GO_TO_GOAL = 'GO_TO_GOAL'      # C1/C3: u = −k∇V_o
    AVOIDING = 'AVOIDING'          # C2: u = −k∇V_q with the wedge barrier
    ESCAPE = 'ESCAPE'              # x ∈ H_1 ∩ H_2 or inside a ball: move out (controller.md §5.4)
    BLOCKED = 'BLOCKED'            # ≥ 2 obstacles detected even at c_min: stop
    REACHED = 'REACHED'            # |x − x_t| ≤ tol_goal: stop
    JUMP_LIMIT = 'JUMP_LIMIT'      # J_MAX jumps without settling: stop (never expected)
    INFEASIBLE = 'INFEASIBLE'      # the target lies in H_q of the stored ℓ (D_t ≤ 0): flow kept


JUMP_KINDS = ('D1a', 'D1b', 'D2', 'D3')
#: A capsule reported for the stored id that sticks out of ℓ by more than this [m] grows ℓ
#: (about 3σ of a lidar's range noise, so noise alone does not refresh it every scan).
CAPSULE_COVER_TOL_M = 0.03
#: A disk reported for the stored id whose centre moved this far from ℓ replaces ℓ [m]: a
#: moving track (0.2 s of a person at 0.5 m/s, within the growth of :mod:`.moving`), well
#: above the filtered fit jitter of a static disk.
DISK_FOLLOW_M = 0.1
#: θ of the wedge margin of a disk at a reduced detection margin, δ(c) = min(δ, θ·c) for
#: c < c0 (controller.md §3.3): the barrier's L_b(c) = c − δ(c) keeps the rest of c (§4.2).
#: Chosen on the `hard` worlds 1000–1999 (docs/design.md "Wedge margin at a reduced c").
REDUCED_MARGIN_SHARE = 1.0 / 3.0


@dataclass(frozen=True)
class HybridState:
    """Discrete part of χ: q, p, c and the stored obstacle ℓ = (S, ρ_i) (id, centre of S,
    radius ρ_i and the half axis of S, zero for a disk)."""

    q: int = 1
    p: int = 0
    c: float = 0.0
    ell_id: int | None = None
    ell: Vec | None = None
    ell_radius: float = 0.0
    ell_half_axis: Vec = (0.0, 0.0)

    def as_dict(self) -> dict:
        """JSON-friendly view for logs and ``~/state``."""
        return {'q': self.q, 'p': self.p, 'c': self.c, 'ell_id': self.ell_id,
                'ell': None if self.ell is None else list(self.ell),
                'ell_radius': self.ell_radius, 'ell_half_axis': list(self.ell_half_axis)}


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
    reason: str = ''               # why the mode was chosen, when it is INFEASIBLE


class HybridController:
    """The paper's hybrid feedback for a point mass ẋ = u (eq. 1), controller.md §5.2."""

    def __init__(self, params: ControllerParams, target: Sequence[float]) -> None:
        self.params = params
        self.target: Vec = finite_point(target, 'target')
        self.state = HybridState(c=params.c0)
        self._flow_obstacle: _Stored | None = None
        self._stored: _Stored | None = None           # ℓ's wedge, kept while ℓ and x_t stay
        self._seen: _Seen | None = None               # the last obstacles, as lists
        self._max_jumps = params.max_jumps_per_tick

    # -- configuration ------------------------------------------------------------------
    def reset(self) -> None:
        """Initial data of controller.md §2: q = 1, p = 0, c = c0, no stored obstacle."""
        self.state = HybridState(c=self.params.c0)
        self._flow_obstacle = None
        self._stored = None
        self._seen = None

    def set_target(self, target: Sequence[float]) -> None:
        """New target. The obstacle frame depends on it (controller.md §3.2): the state resets."""
        self.target = finite_point(target, 'target')
        self.reset()

    def set_params(self, params: ControllerParams) -> None:
        """Apply validated parameters from the next tick; c is clamped into [c_min, c0]."""
        self.params = params
        self._max_jumps = params.max_jumps_per_tick
        self._stored = None
        self._seen = None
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
        seen, gaps = self._seen, None
        if seen is None or seen.obstacles is not obstacles:
            extras = None
            if obstacles.has_segments():
                gaps, extras = self._capsule_figures(x, obstacles)
            seen = self._seen = _Seen(obstacles, extras)
        scene = _Scene(x, seen, prm, attraction(x, self.target, prm.attraction_cap), gaps)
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
                centre, radius, half_axis = scene.obstacle(i_star)
                after = dataclasses.replace(st, ell_id=i_star, ell=centre, ell_radius=radius,
                                            ell_half_axis=half_axis, p=1)
                return JumpEvent('D1a', t, st, after)
            grown = _grown_capsule(st, *scene.obstacle(i_star))        # D1a: ℓ seen longer
            if grown is not None:
                centre, radius, half_axis = grown
                after = dataclasses.replace(st, ell=centre, ell_radius=radius,
                                            ell_half_axis=half_axis)
                return JumpEvent('D1a', t, st, after)
            stored = self._stored_at(st)                               # D2
            v_q = self._potential(scene, stored, st.q)
            v_r = self._potential(scene, stored, 3 - st.q)
            if not (math.isinf(v_q) and math.isinf(v_r)) and v_q >= prm.hysteresis * v_r:
                return JumpEvent('D2', t, st, dataclasses.replace(st, q=3 - st.q))
            return None
        if (st.p >= 1 or st.c != prm.c0) and not scene.detect(st, prm.c0 + prm.epsilon):
            after = HybridState(q=st.q, p=0, c=prm.c0)                 # D3
            return JumpEvent('D3', t, st, after)
        return None

    def _flow(self, scene: '_Scene', events: list[JumpEvent]) -> TickResult:
        """Flow map on the post-jump data: C1/C3, C2 or the ESCAPE fallback (§5.2)."""
        st, prm, x = self.state, self.params, scene.x
        detected = scene.detect(st, st.c)
        if not detected:                                               # C1 / C3, eq. (7)
            g = attraction_gradient(x, self.target, prm.attraction_cap)
            u = (-prm.k * g[0], -prm.k * g[1])
            return TickResult(saturate(u, prm.v_max), Mode.GO_TO_GOAL, st, events,
                              scene.attraction, ())
        stored = self._stored_at(st)
        r_s = stored.r_s
        d, g = scene.wedge(stored, st.q)
        if stored.disk:
            radial = (x[0] - st.ell[0], x[1] - st.ell[1])
        else:
            near = nearest_on_segment(x, stored.start, stored.end)
            radial = (x[0] - near[0], x[1] - near[1])
        n = math.hypot(*radial)
        if n < st.ell_radius:                                          # inside the ball: radial
            if n:
                u = (prm.v_max * radial[0] / n, prm.v_max * radial[1] / n)
            else:
                u = (prm.v_max, 0.0) if stored.disk else stored.normal(prm.v_max)
            return TickResult(u, Mode.ESCAPE, st, events, math.inf, detected, inside_ball=True)
        if d <= 0.0:                                                   # ESCAPE: x ∈ H_1 ∩ H_2
            if d < -r_s:                                               # inside S ⊕ C0_q
                d_r, g_r = scene.wedge(stored, 3 - st.q)
                if d_r >= -r_s:                                        # the other side's normal
                    st = dataclasses.replace(st, q=3 - st.q)
                    self.state = st
                    g = g_r
                else:                                                  # capsule: in both sweeps
                    g = stored.along(radial, n, near, st.q)
            if st.c < prm.c0:                     # entered at a reduced c (dithering, issue 15)
                t = tangential_escape(g, radial, n)
                reach = st.c + 2.0 * prm.v_max * prm.dt
                g = g if scene.approaches(t, st.ell_id, reach) else t
            u = (prm.v_max * g[0], prm.v_max * g[1])
            if stored.feasible:
                return TickResult(u, Mode.ESCAPE, st, events, math.inf, detected)
            return self._infeasible(u, st, events, math.inf, detected)
        length, weight = stored.scale(st.c, prm)                       # L_b(c), §4.2
        ga = attraction_gradient(x, self.target, prm.attraction_cap)
        s = barrier_slope(d, length, weight)                           # eq. (13)
        u = (-prm.k * (ga[0] + s * g[0]), -prm.k * (ga[1] + s * g[1]))  # eq. (12)
        speed = math.hypot(*u)
        if not math.isfinite(speed):          # d/L_b so small that the barrier term overflows:
            u, speed = g, 1.0                 # it dominates, so keep its direction, +∇d̃
        if speed * prm.dt > prm.beta * d:                              # step guard
            u = (u[0] * prm.beta * d / (speed * prm.dt), u[1] * prm.beta * d / (speed * prm.dt))
        v = scene.attraction + barrier_term(d, length, weight)         # eq. (8)
        self._flow_obstacle = stored
        if stored.feasible:
            return TickResult(saturate(u, prm.v_max), Mode.AVOIDING, st, events, v, detected)
        return self._infeasible(self._settled(x, saturate(u, prm.v_max), v, stored, st),
                                st, events, v, detected)

    def _settled(self, x: Vec, u: Vec, v: float, stored: '_Stored', st: HybridState) -> Vec:
        """The INFEASIBLE flow: V_q never increases over a step, and at rest the robot stays.

        With the target inside H_q the flow's rest point is where −∇V_o meets the barrier
        head-on; there the barrier's curvature exceeds 2/(kΔt), and the plain discrete step
        would cycle around it with period 2. So u is halved until x + Δt·u does not increase
        V_q (zero after 30 halvings). The first halving marks the rest point: the command is
        then zero while x stays within ε_ℓ + v_max·Δt of it, so measurement noise does not
        make the robot follow it at the barrier's stiffness.
        """
        prm, dt = self.params, self.params.dt
        length, weight = stored.scale(st.c, prm)
        rest = stored.rest
        if rest is not None and math.hypot(x[0] - rest[0], x[1] - rest[1]) \
                <= prm.epsilon_hold + prm.v_max * dt:
            return (0.0, 0.0)
        stored.rest = None
        for _ in range(30):
            nxt = (x[0] + dt * u[0], x[1] + dt * u[1])
            d, _ = stored.distance(nxt, st.q)
            if attraction(nxt, self.target, prm.attraction_cap) \
                    + barrier_term(d, length, weight) <= v:
                return u
            stored.rest = x
            u = (0.5 * u[0], 0.5 * u[1])
        return (0.0, 0.0)

    def _infeasible(self, u: Vec, st: HybridState, events: list[JumpEvent], v: float,
                    detected: tuple[int, ...]) -> TickResult:
        """The C2/ESCAPE command, reported as INFEASIBLE: x_t lies in H_q (D_t,i ≤ 0, R2)."""
        wedge = self._stored.wedge
        reason = (f'target inside the forbidden set of obstacle {st.ell_id}: it subtends '
                  f'{math.degrees(wedge.width):.1f} deg >= 90 deg at the target '
                  f'(clearance D_t = {wedge.target_clearance:.3f} m); coming to rest on its '
                  'wedge boundary')
        return TickResult(u, Mode.INFEASIBLE, st, events, v, detected, reason=reason)

    def _stored_at(self, st: HybridState) -> '_Stored':
        """ℓ's wedge toward x_t (R2, controller.md §3.2), rebuilt only when ℓ changes."""
        stored = self._stored
        if stored is not None and (stored.state is st or (
                stored.ell == st.ell and stored.half_axis == st.ell_half_axis
                and stored.radius == st.ell_radius
                and (stored.c == st.c or stored.delta == wedge_margin(
                    st.c, self.params, 2.0 * math.hypot(*st.ell_half_axis))))):
            stored.state = st
            return stored
        stored = self._stored = _Stored(st, self.params, self.target)
        return stored

    def _potential(self, scene: '_Scene', stored: '_Stored', q: int) -> float:
        """V_q(x, ℓ) of eq. (8) for |P(x, c)| = 1 at the current c (+inf where d̃_q ≤ 0)."""
        d, _ = scene.wedge(stored, q)
        return scene.attraction + barrier_term(d, *stored.scale(self.state.c, self.params))

    def _capsule_figures(self, x: Vec, obstacles: Obstacles) -> list[list[float]]:
        """dist(x, S_i) and c0_i − c0 (R2: toward the target, r_s = ρ_i + δ) of every
        obstacle, in one compiled pass when a new obstacles object comes in."""
        return capsule_figures(x[0], x[1], obstacles.centres, obstacles.half_axes,
                               obstacles.radii, self.params.delta, *self.target).tolist()

    @property
    def stored_wedge(self) -> CapsuleWedge | None:
        """The wedge data of the stored ℓ (frame, S in it, D_t; boundary polylines for
        markers via :meth:`CapsuleWedge.boundary`), None while no obstacle is stored."""
        st = self.state
        if st.p < 1 or st.ell is None:
            return None
        return self._stored_at(st).wedge

    def flow_potential(self, x: Sequence[float]) -> float:
        """V_q at x with the data of the last flow (barrier kept if it was active).

        Lets callers check that V_q does not increase along a flow step (paper Fig. 6).
        """
        prm = self.params
        v = attraction(x, self.target, prm.attraction_cap)
        if self._flow_obstacle is None:
            return v
        stored = self._flow_obstacle
        d, _ = stored.distance(x, self.state.q)
        return v + barrier_term(d, *stored.scale(self.state.c, prm))


class _Stored:
    """The stored capsule ℓ = (S, ρ_i) with its frozen wedge and barrier data (R2).

    ``length`` is L_b,i = min(L_b0, D_t,i) (L_b0 when the target is infeasible, D_t ≤ 0)
    and ``weight`` κ_B·L_b0/L_b,i, so that the barrier's weight stays k_B = κ_B·L_b0 while
    its scale shrinks: k_B·B(d̃/L_b,i) = weight·L_b,i·B(·) and its slope is
    (k_B/L_b,i)·B′ = weight·B′ (the arguments of :func:`barrier_term`, :func:`barrier_slope`).
    """

    __slots__ = ('state', 'ell', 'half_axis', 'radius', 'disk', 'c', 'delta', 'r_s', 'wedge',
                 'frame', 'feasible', 'length', 'weight', 'extra', 'start', 'end', 'rest')

    def __init__(self, st: HybridState, params: ControllerParams, target: Vec) -> None:
        self.state = st
        self.ell, self.half_axis, self.radius = st.ell, st.ell_half_axis, st.ell_radius
        hx, hy = self.half_axis
        self.disk = hx == 0.0 and hy == 0.0
        self.c = st.c
        self.delta = wedge_margin(st.c, params, 2.0 * math.hypot(hx, hy))   # δ(c), §3.3
        self.r_s = self.radius + self.delta
        self.wedge = CapsuleWedge.build(self.ell, self.half_axis, self.r_s, target)
        self.frame = self.wedge.frame
        self.feasible = self.wedge.feasible
        base = params.barrier_scale(self.radius)                    # L_b0
        clearance = self.wedge.target_clearance                     # D_t,i
        self.length = min(base, clearance) if self.feasible else base
        self.weight = params.kappa_b * (base / self.length)
        self.extra = capsule_extra_margin(self.wedge.half_axis)     # c0_i − c0
        self.start = (self.ell[0] - hx, self.ell[1] - hy)
        self.end = (self.ell[0] + hx, self.ell[1] + hy)
        self.rest: Vec | None = None          # where the INFEASIBLE flow came to rest

    def scale(self, c: float, params: ControllerParams) -> tuple[float, float]:
        """L_b and the weight of :func:`barrier_term` at the detection margin c (§4.2).

        A disk detected at a reduced c is entered on the circle |y| = b_o + c, where d̃_q is
        at most c − δ(c) (the arc facing away from C0_q, where d̃_q = |y| − r_s; δ(c) of
        :func:`wedge_margin`, δ for a capsule). L_b0 is sized
        for c0 (§3.5: the barrier is zero where detection starts); kept at a reduced c it is
        far from zero there, pushes x back out of the hold band, C3 pulls it in again, and
        AVOIDING ↔ GO_TO_GOAL alternate tick by tick (issue 15). So the scale is
        L_b(c) = min(L_b,i, max(c_i − δ(c), c_min) + |S|) at the same weight k_B = κ_B·L_b0,
        with the capsule's margin c_i = c + (c0_i − c0)·c/c0 (R2) and |S| the length of its
        segment: a disk (|S| = 0, c_i = c) takes the rule, a short capsule tends to it, and a
        wall longer than L_b0 keeps L_b,i (measured on disks only). At c = c0 it is L_b,i.
        """
        if c >= params.c0:
            return self.length, self.weight
        cap = max(c + self.extra * c / params.c0 - self.delta, params.c_min) \
            + 2.0 * math.hypot(*self.half_axis)
        if cap >= self.length:
            return self.length, self.weight
        return cap, self.weight * self.length / cap

    def distance(self, x: Vec, q: int) -> tuple[float, Vec]:
        """d̃_q(x, ℓ) and its gradient: controller.md §3.4 for a disk, R2 for a capsule."""
        if self.disk:
            return wedge_distance(x, self.frame, q, self.r_s)
        return self.wedge.distance(x, q)

    def along(self, radial: Vec, n: float, near: Vec, q: int) -> Vec:
        """ESCAPE inside S ⊕ C0_1 and S ⊕ C0_2: (r̂ + t⊥)/|r̂ + t⊥| (R2).

        r̂ = radial/n points from the nearest point of S to x, t from that point to the end
        of S passed in mode q, t⊥ = t − (t·r̂)r̂. Neither term decreases dist(x, S).
        """
        rx, ry = radial[0] / n, radial[1] / n
        end = self.wedge.end_passed(q)
        tx, ty = end[0] - near[0], end[1] - near[1]
        tn = math.hypot(tx, ty)
        if tn == 0.0:
            return (rx, ry)
        tx, ty = tx / tn, ty / tn
        dot = tx * rx + ty * ry
        vx, vy = rx + tx - dot * rx, ry + ty - dot * ry
        vn = math.hypot(vx, vy)
        return (vx / vn, vy / vn)

    def normal(self, speed: float) -> Vec:
        """A command of length ``speed`` normal to S, away from the target's side (x on S)."""
        hx, hy = self.half_axis
        n = math.hypot(hx, hy)
        nx, ny = -hy / n, hx / n
        e1 = self.wedge.frame.e1
        if nx * e1[0] + ny * e1[1] > 0.0:
            nx, ny = -nx, -ny
        return (speed * nx, speed * ny)


class _Seen:
    """An :class:`Obstacles` as the per-tick code reads it, kept while the same object comes
    in (a static world; one scan over several ticks): centres, radii and (with capsules)
    half axes as lists, and the extra margins c0_i − c0 (None when all are disks: the disk
    code of controller.md §3–5)."""

    __slots__ = ('obstacles', 'centres', 'radii', 'half_axes', 'extras')

    def __init__(self, obstacles: Obstacles, extras: list[float] | None) -> None:
        self.obstacles = obstacles
        self.centres = obstacles.centres.tolist()
        self.radii = obstacles.radii.tolist()
        self.half_axes = None if extras is None else obstacles.half_axes.tolist()
        self.extras = extras


class _Scene:
    """What the jumps and the flow of one tick share at the measured x: the distances to
    every obstacle, V_o(x), and (memoised) the detections P(x, c) and the wedge distances."""

    def __init__(self, x: Vec, seen: _Seen, params: ControllerParams,
                 attraction_value: float, gaps: list[float] | None = None) -> None:
        """``gaps``: dist(x, S_i) when the caller has them (:func:`.geometry.capsule_figures`),
        else computed here."""
        self.x = x
        self.params = params
        self.attraction = attraction_value                 # V_o(x), eq. (6)
        self._detections: dict[tuple, tuple[int, ...]] = {}
        self._wedges: dict[tuple, tuple[float, Vec]] = {}
        self._seen = seen
        obstacles = self._obstacles = seen.obstacles
        self._ids = obstacles.ids
        self._radii = seen.radii
        self._extras = extras = seen.extras                # c0_i − c0; None: all disks
        x0, x1 = x
        if extras is None:
            self._dist = [math.hypot(x0 - a, x1 - b) for a, b in seen.centres]
        elif gaps is not None:
            self._dist = gaps
        else:                                              # dist(x, S_i)
            self._dist = surface_gaps(x0, x1, obstacles.centres, obstacles.half_axes).tolist()

    def obstacle(self, obstacle_id: int) -> tuple[Vec, float, Vec]:
        """Centre, radius and half axis of an obstacle by id (a handful of ids: a search)."""
        k = self._ids.index(obstacle_id)
        seen = self._seen
        centre = tuple(seen.centres[k])
        if seen.half_axes is None:
            return centre, self._radii[k], (0.0, 0.0)
        return centre, self._radii[k], tuple(seen.half_axes[k])

    def detect(self, st: HybridState, cc: float) -> tuple[int, ...]:
        """P(x, cc) (eq. 5) plus the hold rule for the stored ℓ (controller.md §3.1)."""
        holds = st.p >= 1 and st.ell_id is not None
        key = (cc, st.ell_id, st.ell, st.ell_radius, st.ell_half_axis) if holds else (cc,)
        found = self._detections.get(key)
        if found is None:
            found = self._detections[key] = self._detect(st, cc, holds)
        return found

    def approaches(self, direction: Vec, ell_id: int | None, reach: float) -> bool:
        """True if moving along ``direction`` brings x nearer any obstacle but ℓ whose surface
        is within ``reach`` of x (for a capsule: nearer the closest point of its segment)."""
        x0, x1 = self.x
        obstacles = self._obstacles
        near = (obstacles.centres if self._extras is None
                else nearest_on_segments(self.x, obstacles.segment_starts,
                                         obstacles.segment_ends))
        for (a, b), d, r, i in zip(near.tolist(), self._dist, self._radii, self._ids):
            if i != ell_id and d - r <= reach and \
                    direction[0] * (x0 - a) + direction[1] * (x1 - b) < 0.0:
                return True
        return False

    def _detect(self, st: HybridState, cc: float, holds: bool) -> tuple[int, ...]:
        extras = self._extras
        if extras is None:
            found = [i for i, d, r in zip(self._ids, self._dist, self._radii) if d <= r + cc]
        else:                                              # c_i = c + (c0_i − c0)·min(1, c/c0)
            f = min(1.0, cc / self.params.c0)
            found = [i for i, d, r, e in zip(self._ids, self._dist, self._radii, extras)
                     if d <= r + cc + e * f]
        if holds and st.ell_id not in found and st.ell_id in self._ids:
            hx, hy = st.ell_half_axis
            if hx == 0.0 and hy == 0.0:
                d = math.hypot(self.x[0] - st.ell[0], self.x[1] - st.ell[1])
                margin = cc
            else:
                near = nearest_on_segment(self.x, (st.ell[0] - hx, st.ell[1] - hy),
                                          (st.ell[0] + hx, st.ell[1] + hy))
                d = math.hypot(self.x[0] - near[0], self.x[1] - near[1])
                k = self._ids.index(st.ell_id)
                extra = extras[k] if extras is not None else 0.0
                margin = cc + extra * min(1.0, cc / self.params.c0)
            if d <= st.ell_radius + margin + self.params.epsilon_hold:
                found.append(st.ell_id)
        return tuple(found)

    def wedge(self, stored: '_Stored', q: int) -> tuple[float, Vec]:
        """d̃_q(x, ℓ) and its gradient (controller.md §3.4, R2) for the stored ℓ."""
        key = (stored, q)
        value = self._wedges.get(key)
        if value is None:
            value = self._wedges[key] = (
                wedge_distance(self.x, stored.frame, q, stored.r_s) if stored.disk
                else stored.wedge.distance(self.x, q))
        return value


def _grown_capsule(st: HybridState, centre: Vec, radius: float, half_axis: Vec
                   ) -> tuple[Vec, float, Vec] | None:
    """What perception now reports for the stored id, when it sticks out of the stored capsule
    ℓ by more than :data:`CAPSULE_COVER_TOL_M` (else None: ℓ stays).

    A wall seen from afar ends where its last return is; as the robot comes closer more of it
    appears. ℓ is frozen at D1a (controller.md §5.2), so without this the flow would avoid the
    shorter wall it first saw and cut its real end (measured: a 4 m wall at 30°, body inside
    the wall by 0.09–0.18 m in every run). ℓ is replaced by the current capsule rather than
    by the union of the two: the union keeps the largest noisy end of every scan and grows a
    wall by several cm per end, enough to make a target just behind it infeasible.

    A disk follows its track when its centre has moved by more than
    :data:`DISK_FOLLOW_M` (REAL_WORLD R5): the paper's ℓ is a static disk, but a person's
    track moves away from the stored one. Left frozen, the hold rule keeps the stale ℓ
    detected wherever the person has gone while its id lives, so the robot kept circling the
    empty spot on the person's line until the person walked back into it (measured: crossing
    at 0.5 m/s, unicycle, 2 of 20 seeds in contact). A static disk keeps its ℓ: a radius that
    grows as more of the arc comes into view does not refresh it (refreshing the frame then
    turned a reached 0.9 m door into BLOCKED).
    """
    stored_h, stored_c = st.ell_half_axis, st.ell
    if stored_h == (0.0, 0.0) and half_axis == (0.0, 0.0):
        moved = math.hypot(centre[0] - stored_c[0], centre[1] - stored_c[1])
        return (centre, radius, half_axis) if moved > DISK_FOLLOW_M else None
    a = (stored_c[0] - stored_h[0], stored_c[1] - stored_h[1])
    b = (stored_c[0] + stored_h[0], stored_c[1] + stored_h[1])
    ends = ((centre[0] - half_axis[0], centre[1] - half_axis[1]),
            (centre[0] + half_axis[0], centre[1] + half_axis[1]))
    sticks_out = max(_point_segment(e, a, b) for e in ends) > CAPSULE_COVER_TOL_M
    if not sticks_out and radius <= st.ell_radius + CAPSULE_COVER_TOL_M:
        return None
    return centre, radius, half_axis


def _point_segment(p: Vec, a: Vec, b: Vec) -> float:
    """Distance from p to the segment [a, b]."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    length2 = abx * abx + aby * aby
    along = (p[0] - a[0]) * abx + (p[1] - a[1]) * aby
    s = 0.0 if length2 == 0.0 else max(0.0, min(1.0, along / length2))
    return math.hypot(p[0] - a[0] - s * abx, p[1] - a[1] - s * aby)


def wedge_margin(c: float, params: ControllerParams, length: float = 0.0) -> float:
    """δ(c), the margin of a disk's wedge to its ball at the detection margin c: δ at c = c0,
    min(δ, θ·c) after a reduction (θ = :data:`REDUCED_MARGIN_SHARE`, controller.md §3.3); a
    capsule adds its segment length |S| = ``length`` to θ·c, as L_b(c) does (§4.2), so a
    short capsule follows the disk and a wall longer than δ keeps δ.

    At c ≤ δ the detection circle |x − ℓ| = b_o + c lies inside the ball of radius
    r_s = b_o + δ, which H_1 ∩ H_2 contains: a disk detected at such a c is entered in ESCAPE
    on every side, and in a gap narrower than 2(δ + ε_ℓ) the robot can reach W_q of neither
    disk without dropping it from the hold band, so ESCAPE pushed it from one disk to the
    other (ℓ ping-pong) and round the far side of the last one (issue 15). With δ(c) < c the
    arc of the circle facing away from C0_q lies in W_q (d̃_q = (1 − θ)·c there), and every
    gap that G1b resolves (c < half its width) leaves a corridor outside both balls. The
    flow still keeps d̃_q > 0, i.e. at least δ(c) ≥ θ·c_min from the ball. Shrinking δ only
    shrinks H_q, so a point of W_q stays in W_q at G1b.
    """
    if c >= params.c0:
        return params.delta
    return min(params.delta, REDUCED_MARGIN_SHARE * c + length)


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
