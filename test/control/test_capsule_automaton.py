"""The hybrid automaton with capsule obstacles (REAL_WORLD R2): walls of 1, 2 and 4 m across
the path, head-on and at 30°/60°, goal 2.5 m and 1.0 m behind, σ = 0 and 1 cm, TurtleBot
scale, ground-truth obstacles; the per-capsule margin, barrier scale, ESCAPE and INFEASIBLE."""

import dataclasses
import math

import numpy as np
import pytest

from hybrid_nav_ros.control.automaton import HybridController, HybridState, Mode
from hybrid_nav_ros.control.geometry import CapsuleWedge, Obstacles, capsule_extra_margin
from hybrid_nav_ros.sim.worlds import load_world

from .capsule_runs import PARAMS, RHO, cases, feasible, run_wall, wall

C0 = PARAMS.c0


@pytest.mark.parametrize('sigma', [0.0, 0.01])
@pytest.mark.parametrize('length, angle, behind', cases())
def test_wall_is_passed_on_the_side_q_selects_or_reported_infeasible(length, angle, behind,
                                                                     sigma):
    run = run_wall(wall(length, angle), behind, sigma, seed=1, max_time_s=80.0)
    assert not run.collided and run.min_clearance > 0.05
    assert run.q_switches <= 2 and run.jumps <= 6
    if feasible(length, angle, behind):
        assert run.reached and run.infeasible_ticks == 0
        assert run.passed_side_ok is True
        assert run.escape_ticks <= (0 if sigma == 0.0 else 8)
    else:                                  # a wall just in front of the target
        assert run.final_mode == Mode.INFEASIBLE and not run.reached
        assert run.final_spread < (1e-6 if sigma == 0.0 else 0.01)   # at rest, no cycle
        if sigma == 0.0:
            assert run.final_speed < 1e-3


def test_the_scenes_include_infeasible_walls():
    verdicts = [feasible(*c) for c in cases()]
    assert any(verdicts) and not all(verdicts)
    assert feasible(4.0, 0.0, 2.5) and not feasible(2.0, 0.0, 1.0)


@pytest.mark.parametrize('length', [2.0, 4.0])
def test_starts_inside_the_ambiguity_set_escape_and_reach(length):
    """From points inside H_1 ∩ H_2 (outside the wall) the capsule ESCAPE gets out safely."""
    obs = wall(length)
    rng = np.random.default_rng(int(length))
    wedge = CapsuleWedge.build((0.0, 0.0), tuple(obs.half_axes[0]), PARAMS.safety_radius(RHO),
                               (2.5, 0.0))
    starts = 0
    while starts < 4:
        x = (rng.uniform(-1.5 - length / 2, 0.0), rng.uniform(-length / 2, length / 2))
        if obs.distances(x)[0] <= 0.02 or not all(wedge.distance(x, q)[0] <= 0.0
                                                  for q in (1, 2)):
            continue
        starts += 1
        run = run_wall(obs, 2.5, 0.01, seed=starts, start=x, max_time_s=80.0)
        assert run.reached and not run.collided and run.q_switches <= 2


def stored_wall(q=1, half_length=1.0):
    """A 2 m wall across e1 = +x at the origin, stored as ℓ; target 2.5 m behind."""
    obs = wall(2.0 * half_length)
    state = HybridState(q=q, p=1, c=C0, ell_id=3, ell=(0.0, 0.0), ell_radius=RHO,
                        ell_half_axis=tuple(obs.half_axes[0]))
    ctl = HybridController(PARAMS, (2.5, 0.0))
    ctl.state = state
    return ctl, obs


@pytest.mark.parametrize('q', [1, 2])
def test_escape_inside_both_sweeps_moves_away_and_toward_the_end_passed(q):
    ctl, obs = stored_wall(q)
    x = (-0.3, 0.1)                   # 0.07 m outside the capsule, inside S ⊕ C0_1 and _2
    stored = ctl._stored_at(ctl.state)
    assert all(stored.distance(x, k)[0] < -stored.r_s for k in (1, 2))
    res = ctl.tick(x, obs)
    assert res.mode == Mode.ESCAPE and res.state.q == q and not res.inside_ball
    u = np.array(res.u)
    assert np.linalg.norm(u) == pytest.approx(PARAMS.v_max)
    assert u[0] < 0.0                                   # r̂ = −e1: away from the wall
    assert np.sign(u[1]) == (-1.0 if q == 1 else 1.0)   # toward the end q passes
    assert u @ np.array([-1.0, 0.0]) / PARAMS.v_max == pytest.approx(1 / math.sqrt(2))


def test_escape_flips_q_when_only_the_other_sweep_is_clear():
    """Inside S ⊕ C0_q but not S ⊕ C0_(3−q): q switches and u is ∇d̃ of the other side."""
    ctl, obs = stored_wall(q=1)
    x = (-0.1, 1.24)                  # beyond the upper end: in the q = 1 sweep only
    stored = ctl._stored_at(ctl.state)
    assert stored.distance(x, 1)[0] < -stored.r_s <= stored.distance(x, 2)[0] <= 0.0
    res = ctl.tick(x, obs)
    assert res.mode == Mode.ESCAPE and res.state.q == 2
    g = stored.distance(x, 2)[1]
    assert res.u == pytest.approx((PARAMS.v_max * g[0], PARAMS.v_max * g[1]))


def test_inside_the_capsule_escapes_straight_away_from_the_segment():
    ctl, obs = stored_wall(q=1)
    res = ctl.tick((0.1, 0.4), obs)
    assert res.mode == Mode.ESCAPE and res.inside_ball
    assert res.u == pytest.approx((PARAMS.v_max, 0.0))


def test_detection_margin_grows_with_the_wall_across_the_path():
    """c0_i = c0 + L·max(0, cos 2φ): detected at ρ + c0 + L across the path, ρ + c0 along."""
    r_s = PARAMS.safety_radius(RHO)
    for obs, extra in ((wall(2.0), 1.0), (wall(2.0, 90.0), 0.0), (wall(2.0, 30.0), None)):
        wedge = CapsuleWedge.build((0.0, 0.0), tuple(obs.half_axes[0]), r_s, (2.5, 0.0))
        computed = capsule_extra_margin(wedge.half_axis)
        if extra is None:                 # φ ≈ 25°: the bisector frame turns toward the wall
            assert 0.5 < computed < 0.8
        else:
            assert computed == pytest.approx(extra, abs=1e-12)
        first = None
        for s1 in np.arange(-3.0, -0.3, 1e-3):         # approach along the x axis
            if HybridController(PARAMS, (2.5, 0.0)).tick((s1, 0.0), obs).events:
                first = s1
                break
        assert first is not None
        gap = float(obs.distances((first, 0.0))[0])
        assert C0 + computed - 2e-3 < gap <= C0 + computed


def test_barrier_scale_is_capped_by_the_target_clearance_at_the_same_weight():
    """L_b,i = min(L_b0, D_t,i) with k_B = κ_B·L_b0: a target close behind a wall."""
    ctl = HybridController(PARAMS, (0.9, 0.0))
    obs = wall(1.0)
    ctl.tick((-0.5, -0.7), obs)
    stored = ctl._stored
    base = PARAMS.barrier_scale(RHO)
    assert stored.feasible and 0.0 < stored.wedge.target_clearance < base
    assert stored.length == stored.wedge.target_clearance
    assert stored.weight * stored.length == pytest.approx(PARAMS.kappa_b * base)


def test_infeasible_target_is_reported_with_the_reason():
    ctl = HybridController(PARAMS, (0.6, 0.0))          # 0.6 m behind a 2 m wall
    res = ctl.tick((-0.8, -0.3), wall(2.0))
    assert res.mode == Mode.INFEASIBLE
    assert 'obstacle 3' in res.reason and '90 deg' in res.reason
    assert math.isfinite(res.u[0]) and math.hypot(*res.u) <= PARAMS.v_max * (1 + 1e-12)


def test_state_lists_the_stored_capsule():
    ctl, obs = stored_wall()
    ctl.tick((-1.0, -0.8), obs)
    d = ctl.state.as_dict()
    assert d['ell_radius'] == RHO and d['ell_half_axis'] == pytest.approx([0.0, 1.0])


@pytest.mark.parametrize('name', ['paper_1_single', 'robot_3_four_down', 'code_4_second_evasion'])
def test_near_zero_length_capsules_follow_the_disk_run(name):
    """S = {ℓ}: the capsule code (length 1e-12) drives the same run as the disk code."""
    world = load_world(name)
    disks = world.obstacles
    tiny = Obstacles(disks.centres, disks.radii, disks.ids,
                     np.tile([1e-12, -1e-12], (len(disks), 1)))
    assert tiny.has_segments() and not disks.has_segments()
    a, b = HybridController(world.params, world.target), \
        HybridController(world.params, world.target)
    x = np.array(world.start, dtype=float)
    for k in range(int(world.max_time_s / world.params.dt)):
        ra, rb = a.tick(tuple(x), disks), b.tick(tuple(x), tiny)
        assert ra.mode == rb.mode and [e.kind for e in ra.events] == [e.kind for e in rb.events]
        assert rb.u == pytest.approx(ra.u, abs=1e-6)
        if ra.mode == Mode.REACHED:
            break
        x = x + world.params.dt * np.asarray(ra.u)
    assert ra.mode == Mode.REACHED


def test_a_disk_stored_as_a_capsule_of_zero_length_is_the_disk():
    ctl = HybridController(PARAMS, (2.5, 0.0))
    disk = Obstacles.from_segments([(0.0, 0.0)], [(0.0, 0.0)], [0.5], [1])
    res = ctl.tick((-0.8, 0.2), disk)
    assert ctl._stored.disk and res.state.ell_half_axis == (0.0, 0.0)
    plain = HybridController(PARAMS, (2.5, 0.0)).tick((-0.8, 0.2),
                                                      Obstacles.from_points([(0, 0)], 0.5, [1]))
    assert dataclasses.astuple(res.state) == dataclasses.astuple(plain.state)
    assert res.u == plain.u


def test_infeasible_rest_holds_against_noise_and_releases_beyond_the_band():
    obs = wall(2.0)
    ctl = HybridController(PARAMS, (1.0, 0.0))        # 1 m behind a 2 m wall: infeasible
    x = np.array((-3.0, 0.0))
    for _ in range(600):
        res = ctl.tick(tuple(x), obs)
        x = x + PARAMS.dt * np.asarray(res.u)
    rest = ctl._stored.rest
    assert res.mode == Mode.INFEASIBLE and res.u == (0.0, 0.0) and rest is not None
    band = PARAMS.epsilon_hold + PARAMS.v_max * PARAMS.dt
    for dx, dy in ((0.02, 0.0), (0.0, -0.03), (-0.02, 0.02)):
        assert ctl.tick((rest[0] + dx, rest[1] + dy), obs).u == (0.0, 0.0)
    away = ctl.tick((rest[0] - 1.5 * band, rest[1] - 1.5 * band), obs)
    assert away.mode == Mode.INFEASIBLE and math.hypot(*away.u) > 0.0


def test_stored_wedge_gives_the_boundary_of_the_capsule_wedge():
    ctl, obs = stored_wall(q=1)
    assert HybridController(PARAMS, (2.5, 0.0)).stored_wedge is None
    wedge = ctl.stored_wedge
    assert wedge.half_axis == pytest.approx((0.0, 1.0))
    for p in wedge.boundary(1, arm_length=2.0):
        assert wedge.distance(p, 1)[0] == pytest.approx(0.0, abs=1e-9)


def test_a_wall_seen_longer_for_the_stored_id_grows_the_stored_capsule():
    """ℓ is frozen at D1a, but a wall's far end appears as the robot comes closer: when the
    capsule reported for the stored id sticks out of ℓ, ℓ takes it (a D1a jump, q kept)."""
    from hybrid_nav_ros.control.automaton import CAPSULE_COVER_TOL_M, HybridController
    from hybrid_nav_ros.control.geometry import Obstacles
    from hybrid_nav_ros.control.params import profile
    params = profile('turtlebot')
    short = Obstacles.from_segments([[2.0, -1.0]], [[2.0, 0.5]], [0.23], ids=(4,))
    longer = Obstacles.from_segments([[2.0, -1.0]], [[2.0, 1.5]], [0.23], ids=(4,))
    noisy = Obstacles.from_segments([[2.0, -1.0]], [[2.0, 0.5 + CAPSULE_COVER_TOL_M / 2]],
                                    [0.23], ids=(4,))
    ctl = HybridController(params, (4.5, 0.0))
    x = (1.0, 0.0)
    first = ctl.tick(x, short)
    assert first.events[0].kind == 'D1a' and ctl.state.ell_half_axis[1] == 0.75
    q = ctl.state.q
    assert 'D1a' not in [e.kind for e in ctl.tick(x, noisy).events]   # within the tolerance
    grown = ctl.tick(x, longer)
    assert [e.kind for e in grown.events][:1] == ['D1a']
    assert ctl.state.ell_half_axis[1] == pytest.approx(1.25)
    assert grown.events[0].after.q == q                       # the growth keeps q
    assert ctl.state.ell == pytest.approx((2.0, 0.25))


def test_a_stored_disk_follows_its_track_when_the_centre_moves_not_when_the_fit_grows():
    """ℓ of a disk is frozen at D1a, but a person walks on: once the reported centre of the
    stored id is DISK_FOLLOW_M from ℓ, ℓ takes it (D1a, q kept) and the hold is measured from
    there; a static disk's radius growing as more arc is seen leaves ℓ (and its frame) alone."""
    from hybrid_nav_ros.control.automaton import DISK_FOLLOW_M, HybridController
    from hybrid_nav_ros.control.geometry import Obstacles
    from hybrid_nav_ros.control.params import profile
    params = profile('turtlebot')
    ctl = HybridController(params, (4.5, 0.0))
    x = (1.6, 0.0)
    first = ctl.tick(x, Obstacles([[2.5, 0.1]], [0.5], (7,)))
    assert first.events[0].kind == 'D1a' and ctl.state.ell == pytest.approx((2.5, 0.1))
    q = ctl.state.q
    grown = ctl.tick(x, Obstacles([[2.5, 0.1 + DISK_FOLLOW_M / 2]], [0.6], (7,)))
    assert 'D1a' not in [e.kind for e in grown.events]
    assert ctl.state.ell == pytest.approx((2.5, 0.1)) and ctl.state.ell_radius == 0.5
    moved = ctl.tick(x, Obstacles([[2.5, 0.1 + 2 * DISK_FOLLOW_M]], [0.5], (7,)))
    assert [e.kind for e in moved.events][:1] == ['D1a'] and moved.events[0].after.q == q
    assert ctl.state.ell == pytest.approx((2.5, 0.1 + 2 * DISK_FOLLOW_M))
    gone = ctl.tick(x, Obstacles([[2.5, 3.0]], [0.5], (7,)))    # walked away: no stale hold
    assert ctl.state.p == 0 and gone.mode.value == 'GO_TO_GOAL'
