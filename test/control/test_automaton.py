"""The hybrid automaton tick (controller.md §5.2): jump rules, priority, BLOCKED, J_MAX, flows."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.automaton import (REDUCED_MARGIN_SHARE, HybridController,
                                              HybridState, Mode, _Scene, _Seen, wedge_margin)
from hybrid_nav_ros.control.geometry import ObstacleFrame, Obstacles, wedge_distance
from hybrid_nav_ros.control.params import ControllerParams
from hybrid_nav_ros.control.potentials import attraction
from hybrid_nav_ros.sim.closed_loop import simulate
from hybrid_nav_ros.sim.worlds import World, load_world

P = ControllerParams()          # robot profile: b_o 0.5, c0 0.6, c_min 0.02, eta 0.9, eps 0.1
TARGET = (2.5, 0.0)
BO, C0 = P.obstacle_radius, P.c0


def controller(state: HybridState | None = None) -> HybridController:
    ctl = HybridController(P, TARGET)
    if state is not None:
        ctl.state = state
    return ctl


def one(at=(0.0, 0.0), oid=7) -> Obstacles:
    return Obstacles.from_points([at], BO, [oid])


def kinds(result) -> list[str]:
    return [e.kind for e in result.events]


def stored(oid=7, centre=(0.0, 0.0), q=1, c=C0) -> HybridState:
    return HybridState(q=q, p=1, c=c, ell_id=oid, ell=centre, ell_radius=BO)


# -- D1a ---------------------------------------------------------------------------------
def test_d1a_fires_exactly_at_the_detection_circle():
    inside = controller().tick((-(BO + C0), 0.0), one())
    assert kinds(inside) == ['D1a']
    st = inside.state
    assert (st.p, st.ell_id, st.ell, st.q) == (1, 7, (0.0, 0.0), 1)
    outside = controller().tick((-(BO + C0) - 1e-9, 0.0), one())
    assert kinds(outside) == [] and outside.mode == Mode.GO_TO_GOAL


def test_d1a_fires_for_a_different_single_obstacle_and_keeps_q():
    ctl = controller(stored(oid=3, centre=(-5.0, 0.0), q=2))
    res = ctl.tick((-1.0, 0.0), one(oid=7))
    assert kinds(res)[0] == 'D1a'
    assert res.state.ell_id == 7 and res.state.q in (1, 2)
    assert res.events[0].after.q == 2                     # G1a keeps q (controller.md §5.1)


def test_hold_band_keeps_the_stored_obstacle():
    """Within b_o + c + ε_ℓ of the stored ℓ it still counts as detected (no D3, no D1a)."""
    x = (-(BO + C0 + P.epsilon_hold / 2), -0.0)
    res = controller(stored()).tick(x, one())
    assert kinds(res) == [] and res.mode == Mode.AVOIDING


# -- D1b ---------------------------------------------------------------------------------
def two_at(distance_1: float, distance_2: float) -> tuple[tuple, Obstacles]:
    return (0.0, 0.0), Obstacles.from_points([(0.0, distance_1), (0.0, -distance_2)], BO, [1, 2])


def test_d1b_reduces_c_by_the_least_power_of_eta():
    """Both at distance b_o + 0.8·c0: c⁺ = η³c0 is the first with fewer than two detected."""
    x, obs = two_at(BO + 0.8 * C0, BO + 0.8 * C0)
    res = controller().tick(x, obs)
    d1b = [e for e in res.events if e.kind == 'D1b']
    assert len(d1b) == 1 and d1b[0].reductions == 3
    assert d1b[0].after.c == pytest.approx(P.eta ** 3 * C0)
    assert d1b[0].after.p == 0
    assert res.mode == Mode.GO_TO_GOAL                   # C3: nothing at c, something at c0+ε


def test_d1b_has_priority_over_d1a_then_d1a_follows_in_the_same_tick():
    x, obs = two_at(BO + 0.5 * C0, BO + 0.95 * C0)
    res = controller().tick(x, obs)
    assert kinds(res)[:2] == ['D1b', 'D1a']
    assert res.events[0].after.p == 1 and res.state.ell_id == 1


def test_blocked_when_two_remain_detected_at_c_min():
    x, obs = two_at(BO + 0.5 * P.c_min, BO + 0.5 * P.c_min)
    res = controller().tick(x, obs)
    assert res.mode == Mode.BLOCKED and res.u == (0.0, 0.0)
    assert res.state.c == C0 and kinds(res) == []        # c unchanged (controller.md §5.2)
    assert set(res.detected) == {1, 2}


def test_reduction_never_goes_below_c_min():
    x, obs = two_at(BO + 1.5 * P.c_min, BO + 1.5 * P.c_min)
    res = controller().tick(x, obs)
    assert res.state.c >= P.c_min
    assert res.state.c == pytest.approx(C0 * P.eta ** P.max_reductions) or \
        res.state.c < BO + 1.5 * P.c_min


def test_barrier_vanishes_where_a_disk_is_entered_at_a_reduced_c():
    """L_b(c) = min(L_b0, max(c − δ(c), c_min)) (controller.md §4.2): on the arc of the
    detection circle facing away from C0_q, d̃_q = c − δ(c), so the command there is the
    attraction's and
    continuous with C3 outside (issue 15); at c0 the same point is within the barrier's reach."""
    c = 0.2
    x = (0.0, -(BO + c))                                   # q = 1 passes below: d̃_1 = c − δ
    reduced = controller(stored(c=c)).tick(x, one())
    free = controller().tick(x, Obstacles())
    assert reduced.mode == Mode.AVOIDING and not reduced.events
    assert reduced.u == pytest.approx(free.u)
    nominal = controller(stored()).tick(x, one())          # c = c0: L_b0 ≈ 0.18 > d̃ = 0.1
    assert nominal.mode == Mode.AVOIDING and nominal.u[1] < free.u[1] - 1e-3


def test_wedge_margin_follows_a_reduced_c_and_stays_delta_at_c0():
    """δ(c) = min(δ, θ·c) after G1b, δ at c0 (controller.md §3.3)."""
    assert wedge_margin(C0, P) == P.delta
    assert wedge_margin(0.06, P) == pytest.approx(REDUCED_MARGIN_SHARE * 0.06)
    assert wedge_margin(0.5, P) == P.delta
    assert all(0.0 < wedge_margin(c, P) < c for c in np.linspace(P.c_min, 0.3, 50))


def test_disk_entered_below_delta_is_avoided_not_escaped():
    """At c < δ the detection circle lay inside the ball r_s = b_o + δ ⊂ H_1 ∩ H_2: every
    entry was ESCAPE (issue 15). With δ(c) the arc facing away from C0_q is in W_q."""
    c = 0.06
    x = (0.0, -(BO + c))                                   # q = 1 passes below
    res = controller(stored(c=c)).tick(x, one())
    assert res.mode == Mode.AVOIDING and not res.events    # fixed δ: ESCAPE (|x − ℓ| < r_s)
    assert res.u == pytest.approx(controller().tick(x, Obstacles()).u)   # d̃ = L_b(c)


def test_narrow_gap_passed_without_ping_pong():
    """A 0.22 m gap (just above 2δ) across the path: G1b resolves it at c < 0.11 < δ. The old
    margin left no W_q inside either hold band there, so ESCAPE pushed x from one disk to the
    other (ℓ switching back and forth) and round the far side; now it flows through."""
    gap = 0.22
    a = BO + 0.5 * gap
    world = World('gap_022', (-3.0, 0.3), (3.0, -0.3),
                  Obstacles.from_points([(0.0, a), (0.0, -a)], BO, [1, 2]), P)
    res = simulate(world, noise_sigma=0.01, seed=0)
    assert res.reached and not res.collided
    switches = sum(1 for ev, _ in res.trajectory.events if ev.kind == 'D1a'
                   and ev.before.ell_id is not None and ev.after.ell_id != ev.before.ell_id)
    assert switches <= 2 and res.escapes == 0
    assert res.path_length_m < 6.05                       # 6.11 with the fixed δ


# -- D2 ----------------------------------------------------------------------------------
def potentials_at(x, q=1):
    ctl = controller(stored(q=q))
    ell = ctl._stored_at(ctl.state)
    assert ell.wedge.frame == ObstacleFrame.toward((0.0, 0.0), TARGET)
    scene = _Scene(x, _Seen(Obstacles(), None), P, attraction(x, TARGET))
    return (ctl._potential(scene, ell, 1), ctl._potential(scene, ell, 2))


def test_d2_switches_when_ratio_reaches_h_and_not_inside_the_band():
    """Along x1 = −0.95 above the axis the q = 1 cone (forbidden above) gets worse."""
    in_band = at_h = None
    for y2 in np.linspace(0.0, 0.6, 601):
        v1, v2 = potentials_at((-0.95, y2))
        ratio = v1 / v2
        if in_band is None and 1.0 < ratio < P.hysteresis:
            in_band = (-0.95, y2)
        if math.isfinite(v1) and ratio >= P.hysteresis:
            at_h = (-0.95, y2)
            break
    assert in_band is not None and at_h is not None
    res = controller(stored(q=1)).tick(in_band, one())
    assert kinds(res) == [] and res.state.q == 1          # hysteresis band: keep q
    res = controller(stored(q=1)).tick(at_h, one())
    assert kinds(res) == ['D2'] and res.state.q == 2
    res = controller(stored(q=1)).tick((-0.3, 0.75), one())   # V_1 = inf, V_2 finite
    assert kinds(res) == ['D2'] and res.state.q == 2


def test_d2_never_switches_back_in_the_same_tick():
    res = controller(stored(q=1)).tick((-0.3, 0.75), one())
    assert kinds(res).count('D2') == 1


# -- D3 ----------------------------------------------------------------------------------
def test_d3_resets_only_outside_the_exit_band():
    far = (-(BO + C0 + P.epsilon + P.epsilon_hold + 1e-6), 0.0)
    res = controller(stored(c=0.3)).tick(far, one())
    assert kinds(res) == ['D3']
    assert (res.state.p, res.state.c, res.state.ell_id) == (0, C0, None)
    band = (-(BO + 0.3 + P.epsilon_hold + 0.05), 0.0)     # outside b_o + c + ε_ℓ, inside c0+ε
    res = controller(stored(c=0.3)).tick(band, one())
    assert kinds(res) == [] and res.mode == Mode.GO_TO_GOAL and res.state.c == 0.3


# -- flows -------------------------------------------------------------------------------
def test_avoiding_flow_respects_step_guard_and_saturation():
    frame = ObstacleFrame.toward((0.0, 0.0), TARGET)
    for x in [(-0.9, -0.3), (-0.2, -0.75), (0.3, -0.8), (-0.7, -0.55)]:
        res = controller(stored()).tick(x, one())
        assert res.mode == Mode.AVOIDING
        d, _ = wedge_distance(x, frame, 1, P.safety_radius())
        speed = math.hypot(*res.u)
        assert speed <= P.v_max + 1e-12
        assert speed * P.dt <= P.beta * d + 1e-12


def test_escape_moves_out_of_the_ambiguity_set_at_v_max():
    x = (-0.7, 0.0)                                      # in the diamond of H_1 ∩ H_2
    res = controller(stored()).tick(x, one())
    assert res.mode == Mode.ESCAPE
    assert math.hypot(*res.u) == pytest.approx(P.v_max)
    assert res.u[0] * x[0] + res.u[1] * x[1] > 0          # positive radial component


def test_escape_inside_cone_flips_q_and_inside_ball_goes_radially():
    res = controller(stored(q=1)).tick((0.0, 0.55), one())  # in C0_1 and H_2
    assert res.mode == Mode.ESCAPE and res.state.q == 2
    assert res.u == pytest.approx((0.0, P.v_max))
    res = controller(stored()).tick((0.0, -0.3), one())    # inside the ball
    assert res.inside_ball and res.u == pytest.approx((0.0, -P.v_max))


def test_reached_stops():
    res = controller().tick((TARGET[0] - P.goal_tolerance / 2, 0.0), Obstacles())
    assert res.mode == Mode.REACHED and res.u == (0.0, 0.0)


def test_non_finite_input_is_rejected_with_a_clear_error():
    with pytest.raises(ValueError, match='position'):
        controller().tick((math.nan, 0.0), Obstacles())
    with pytest.raises(ValueError, match='finite'):
        controller().tick((0.0, 0.0), Obstacles.from_points([(math.inf, 0)], BO))


@pytest.mark.parametrize('name', ['code_4_second_evasion', 'code_5_four_obstacles',
                                  'paper_3_four_down', 'paper_4_reduction'])
def test_jumps_per_tick_never_exceed_j_max(name):
    world = load_world(name)
    res = simulate(world)
    per_tick = np.diff([0] + res.trajectory.j)
    assert per_tick.max() <= world.params.max_jumps_per_tick
    assert 'JUMP_LIMIT' not in res.trajectory.mode


def test_set_params_clamps_c_and_set_target_resets():
    ctl = controller(stored(c=0.05))
    ctl.set_params(P.replace(c_min=0.1))
    assert ctl.state.c == 0.1
    ctl.set_target((0.0, 5.0))
    assert ctl.state == HybridState(c=P.c0)
