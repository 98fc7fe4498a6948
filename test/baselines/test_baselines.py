"""Baselines of controller.md §6: the behaviour §6.5 predicts, and the exact 2-D QP solve."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.baselines import CONTROLLERS, make_controller
from hybrid_nav_ros.baselines.apf import ApfController
from hybrid_nav_ros.baselines.cbf_qp import solve_qp_2d
from hybrid_nav_ros.baselines.common import (ApfConstants, CbfConstants, nearest_points,
                                             scaled_constants, surface_geometry)
from hybrid_nav_ros.control.automaton import Mode
from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.errors import HybridNavError
from hybrid_nav_ros.sim.closed_loop import simulate
from hybrid_nav_ros.sim.worlds import load_world

BASELINES = [name for name in CONTROLLERS if name != 'hybrid']


def run(world_name, controller, noise=0.0, seed=0, max_time_s=None):
    world = load_world(world_name)
    ctl = make_controller(controller, world.params, world.target)
    return simulate(world, ctl, noise_sigma=noise, seed=seed, name=controller,
                    max_time_s=max_time_s), ctl


def apf_saddle_offset(d, r, k_att, k_rep, rho0):
    """s solving k_att(D + s) = k_rep(1/(s − r) − 1/ρ0)/(s − r)² by bisection (APF saddle)."""
    lo, hi = r + 1e-9, r + rho0

    def f(s: float) -> float:
        return k_rep * (1 / (s - r) - 1 / rho0) / (s - r) ** 2 - k_att * (d + s)

    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_apf_is_stuck_at_the_predicted_saddle_of_scenario_1_without_noise():
    world = load_world('paper_1_single')
    c = ApfConstants()
    o = world.obstacles.centres[0]
    s = apf_saddle_offset(world.target[0] - o[0], world.obstacles.radii[0], c.k_att, c.k_rep,
                          c.rho0)
    res, _ = run('paper_1_single', 'apf', max_time_s=15.0)
    assert not res.reached and not res.collided
    end = res.trajectory.x[-1]
    assert end == pytest.approx((o[0] - s, o[1]), abs=2e-3)


def test_apf_escapes_the_saddle_with_noise():
    res, _ = run('paper_1_single', 'apf', noise=0.01, seed=3)
    assert res.reached and not res.collided


def test_cbf_qp_stalls_at_the_boundary_equilibrium_and_keeps_its_margin():
    world = load_world('paper_1_single')
    delta = CbfConstants().delta
    res, _ = run('paper_1_single', 'cbf-qp', max_time_s=15.0)
    assert not res.reached
    o, r = world.obstacles.centres[0], world.obstacles.radii[0]
    assert res.trajectory.x[-1] == pytest.approx((o[0] - r - delta, o[1]), abs=5e-3)
    assert res.min_clearance_m >= delta - 2e-3


def test_cbf_qp_reaches_scenario_1_with_noise_keeping_clearance():
    res, _ = run('paper_1_single', 'cbf-qp', noise=0.01, seed=2)
    assert res.reached
    assert res.min_clearance_m >= CbfConstants().delta - 5e-3


def test_vortex_fixed_is_stuck_in_the_reduction_gap_and_cross_passes():
    fixed, _ = run('paper_4_reduction', 'vortex-fixed', max_time_s=15.0)
    cross, _ = run('paper_4_reduction', 'vortex-cross', max_time_s=15.0)
    assert not fixed.reached and not fixed.collided
    assert cross.reached and not cross.collided


def test_vortex_cross_counts_sign_flips_under_noise_on_the_axis():
    quiet, quiet_ctl = run('paper_1_single', 'vortex-cross')
    noisy, noisy_ctl = run('paper_1_single', 'vortex-cross', noise=0.01, seed=1)
    assert quiet.reached and noisy.reached
    assert quiet_ctl.side_switches == 0
    assert noisy_ctl.side_switches > 0


def test_cbt_hybrid_reaches_scenario_1():
    res, _ = run('paper_1_single', 'cbt-hybrid')
    assert res.reached and not res.collided


@pytest.mark.parametrize('name', BASELINES)
def test_every_baseline_saturates_stops_at_the_goal_and_rejects_nan(name):
    params = profile('paper')
    obstacles = Obstacles.from_points([(1.0, 0.05)], 0.3)
    ctl = make_controller(name, params, (3.0, 0.0))
    far = ctl.tick((-20.0, 0.0), obstacles)
    assert math.hypot(*far.u) == pytest.approx(params.v_max)
    assert far.mode == Mode.GO_TO_GOAL
    near = ctl.tick((0.62, 0.0), obstacles)
    assert near.mode == Mode.AVOIDING and math.hypot(*near.u) <= params.v_max * (1 + 1e-12)
    done = ctl.tick((3.0 + 0.5 * params.goal_tolerance, 0.0), obstacles)
    assert done.mode == Mode.REACHED and done.u == (0.0, 0.0)
    with pytest.raises(HybridNavError):
        ctl.tick((math.nan, 0.0), obstacles)
    with pytest.raises(HybridNavError):
        ctl.tick((0.0, 0.0), Obstacles.from_points([(math.inf, 0.0)], 0.3))


def test_exact_qp_matches_a_brute_force_grid_solve():
    rng = np.random.default_rng(7)
    grid = np.linspace(-3.0, 3.0, 601)
    gx, gy = np.meshgrid(grid, grid)
    points = np.column_stack((gx.ravel(), gy.ravel()))
    solved = 0
    for _ in range(40):
        m = int(rng.integers(1, 6))
        a = rng.normal(size=(m, 2))
        b = rng.normal(size=m) - 0.5
        nominal = rng.uniform(-2.0, 2.0, 2)
        u = solve_qp_2d(nominal, a, b)
        ok = (points @ a.T >= b).all(axis=1)
        if not ok.any():
            continue
        assert u is not None and (a @ u >= b - 1e-9).all()
        best = points[ok][np.argmin(np.sum((points[ok] - nominal) ** 2, axis=1))]
        # Optimal: no feasible grid point is cheaper, and the grid optimum is next to it.
        assert np.sum((u - nominal) ** 2) <= np.sum((best - nominal) ** 2) + 1e-12
        assert np.hypot(*(u - best)) < 0.05
        solved += 1
    assert solved >= 30


def test_qp_reports_infeasibility():
    a = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert solve_qp_2d(np.zeros(2), a, np.array([1.0, 1.0])) is None


def test_constants_scale_with_the_profile_length():
    robot = profile('robot')
    scale = robot.obstacle_radius / 0.3
    apf = scaled_constants(ApfConstants(), robot)
    assert apf.rho0 == pytest.approx(0.3 * scale)
    assert apf.k_rep == pytest.approx(0.002 * scale ** 4)
    assert apf.k_att == 1.0
    assert ApfController(profile('paper'), (1, 0)).constants == ApfConstants()


def test_unknown_controller_name_lists_the_choices():
    with pytest.raises(HybridNavError, match='cbf-qp'):
        make_controller('dwa', profile('paper'), (1.0, 0.0))


def test_capsule_distance_and_normal_are_taken_at_the_nearest_point_of_the_segment():
    wall = Obstacles.from_segments([[2.0, -1.0]], [[2.0, 1.0]], [0.3])
    x = np.array([0.0, 0.5])
    np.testing.assert_allclose(nearest_points(x, wall), [[2.0, 0.5]])
    rho, normals = surface_geometry(x, wall)
    assert rho[0] == pytest.approx(2.0 - 0.3)
    np.testing.assert_allclose(normals, [[-1.0, 0.0]])
    beyond = np.array([2.0, 3.0])
    np.testing.assert_allclose(nearest_points(beyond, wall), [[2.0, 1.0]])


@pytest.mark.parametrize('name', sorted(set(CONTROLLERS) - {'hybrid'}))
def test_every_baseline_avoids_a_wall_capsule_across_the_path(name):
    """A 1 m wall (capsule ρ = 0.3) between start and goal: no baseline enters it."""
    params = profile('robot')
    wall = Obstacles.from_segments([[2.0, -0.5]], [[2.0, 0.5]], [0.3])
    controller = make_controller(name, params, (4.0, 0.3))
    x, least = np.array([0.0, 0.0]), np.inf
    for k in range(1200):
        res = controller.tick(x, wall, k * params.dt)
        if res.mode.value in ('REACHED', 'BLOCKED') or not np.isfinite(res.u).all():
            break
        x = x + params.dt * np.asarray(res.u)
        least = min(least, wall.clearance(x))
    assert least > 0.0
