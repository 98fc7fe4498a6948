"""The paper's claims on the shipped scenarios (Figs. 5–9) and the hysteresis (§5.3)."""

import math

import numpy as np
import pytest

from hybrid_nav_ros.control.params import ControllerParams
from hybrid_nav_ros.sim.closed_loop import simulate
from hybrid_nav_ros.sim.worlds import default_worlds_dir, load_world, world_from_dict

SHIPPED = sorted(p.stem for p in default_worlds_dir().glob('*.yaml')
                 if not p.stem.startswith('turtlebot'))


@pytest.fixture(scope='module')
def runs():
    return {name: simulate(load_world(name)) for name in SHIPPED}


@pytest.mark.parametrize('name', SHIPPED)
def test_every_shipped_scenario_is_reached_with_positive_clearance(runs, name):
    res = runs[name]
    assert res.reached and not res.collided and not res.blocked
    assert res.min_clearance_m > 0.0


@pytest.mark.parametrize('name', SHIPPED)
def test_potential_never_increases_along_flows(runs, name):
    """Paper Fig. 6: V_q decreases along flows (jumps may change it)."""
    tr = runs[name].trajectory
    checked = 0
    for mode, v, v_next in zip(tr.mode, tr.potential, tr.potential_next):
        if mode in ('GO_TO_GOAL', 'AVOIDING'):
            assert v_next <= v + 1e-12 * max(1.0, v)
            checked += 1
    assert checked > 0.9 * len(tr.mode)


def test_fig5_single_obstacle_passed_below(runs):
    tr = runs['paper_1_single'].trajectory
    xy = tr.positions()
    near = np.abs(xy[:, 0] - 1.0) < 0.05
    assert (xy[near, 1] < 2.1 - 0.3).all()
    assert set(tr.q) == {1}


def test_fig8_row_of_four_passed_with_q1_throughout(runs):
    res = runs['paper_3_four_down']
    assert set(res.trajectory.q) == {1} and res.q_switches == 0
    xy = res.trajectory.positions()
    for cx, cy in load_world('paper_3_four_down').obstacles.centres:
        near = np.abs(xy[:, 0] - cx) < 0.03
        assert (xy[near, 1] < cy).all()                  # below every obstacle


def test_fig9_simultaneous_detection_reduces_c_and_passes_between(runs):
    res = runs['paper_4_reduction']
    assert res.jumps['D1b'] >= 2
    d1b = [e for e, _ in res.trajectory.events if e.kind == 'D1b']
    assert d1b[0].before.c == pytest.approx(0.3)          # detected both at the nominal c0
    assert min(e.after.c for e in d1b) < 0.1
    xy = res.trajectory.positions()
    at_gap = xy[np.argmin(np.abs(xy[:, 0] - 1.0))]
    assert 1.75 + 0.3 < at_gap[1] < 2.45 - 0.3           # between the two balls


ON_AXIS = {'start': [0.0, 0.0], 'target': [5.0, 0.0], 'obstacle_radius': 0.5,
           'obstacles': [[1.5, 0.0]], 'max_time_s': 40.0}


def on_axis_run(h: float, sigma: float, seed: int | None):
    """Robot profile, one obstacle on the start-target axis, hysteresis h = μ − λ."""
    world = world_from_dict(ON_AXIS, 'on-axis')
    values = {**world.params.to_dict(), 'mu': 1.2, 'lam': 1.2 - h}
    params = ControllerParams.unchecked(**values)   # h = 1 breaks a rule on purpose
    return simulate(world.with_params(params), noise_sigma=sigma, seed=seed)


def test_hysteresis_stops_chattering_under_noise():
    """h = 1.1: 0–1 q switches with 2 cm noise; h = 1.0 (no hysteresis): many (§5.3)."""
    with_h = [on_axis_run(1.1, 0.02, seed) for seed in range(5)]
    without = [on_axis_run(1.0, 0.02, seed) for seed in range(5)]
    assert all(r.q_switches <= 1 and r.reached for r in with_h)
    assert min(r.q_switches for r in without) >= 5


def test_without_hysteresis_the_axis_tie_is_zeno():
    """h = 1, no noise: V_1 = V_2 on the axis, G2 fires until J_MAX within one tick."""
    res = on_axis_run(1.0, 0.0, None)
    assert res.trajectory.mode[-1] == 'JUMP_LIMIT' and not res.reached
    assert res.q_switches >= res.trajectory.j[-1] - 1
    assert on_axis_run(1.1, 0.0, None).q_switches == 0


def test_noise_run_is_reproducible_by_seed():
    a, b = on_axis_run(1.1, 0.02, 3), on_axis_run(1.1, 0.02, 3)
    assert a.summary() == b.summary()
    assert math.isfinite(a.path_length_m)
