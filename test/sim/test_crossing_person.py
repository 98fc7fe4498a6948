"""Closed loop through the scan with a person crossing at 0.3 and 0.5 m/s (REAL_WORLD R5): the
shipped TurtleBot setup, collision gate and moving-track growth on, σ = 1 cm, 5 % dropouts,
20 seeds per speed (test.sim.crossing_runs); the benchmark's runs that touched the person; the
velocity-aware gate against the same runs with moving returns treated as static."""

import dataclasses

import pytest

from hybrid_nav_ros.control.pipeline import default_gate
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.sim.scan_loop import run_scan_loop
from hybrid_nav_ros.sim.worlds import load_world
from test.sim.crossing_runs import WORLDS, configurations, crossing_run, phased_world


@pytest.mark.parametrize('name', WORLDS)
def test_the_crossing_person_is_never_touched_over_20_seeds(name):
    world = load_world(name)
    gate, moving = configurations(world)['both']
    runs = [crossing_run(world, seed, gate, moving) for seed in range(20)]
    assert not [r for r in runs if r.contact]
    assert all(r.mode == 'REACHED' for r in runs)
    # the body kept at least the gate's stop margin from the person
    assert min(r.clearance for r in runs) >= gate.stop_margin_m


def test_the_seeds_that_walked_into_the_unicycle_now_keep_the_margin_through_the_scan_loop():
    """The two benchmark runs (scan loop: a scan every tick) that touched the person at
    0.5 m/s: the stored ℓ of the person stayed where it was first seen, the hold rule kept
    it, and the robot circled that empty spot on the person's line for 10 s until the person
    came back through it. With ℓ following the track the robot goes on once it has passed."""
    world = load_world('tb_person_crossing_05')
    for seed in (1, 3):
        res = run_scan_loop(world, robot=UnicycleParams(), seed=seed)
        assert res.outcome == 'reached' and res.contacts == 0
        assert res.min_body_clearance_m >= default_gate(world.params).stop_margin_m


@pytest.mark.parametrize('seed', [5, 7])
def test_a_person_walking_into_the_robot_from_the_side_is_yielded_to_not_waited_for(seed):
    """Phased timings where the person meets the robot on its line: with moving returns
    treated as static (sweep_step_m = 0) the gate sees the person too late, stops, and the
    person walks into the stopped robot; predicted along its velocity the gate backs off."""
    world = phased_world('tb_person_crossing_05', seed)
    gate, moving = configurations(load_world('tb_person_crossing_05'))['both']
    static = crossing_run(world, seed, dataclasses.replace(gate, sweep_step_m=0.0), moving)
    assert static.contact
    run = crossing_run(world, seed, gate, moving)
    assert not run.contact and run.mode == 'REACHED' and run.interventions
    assert run.clearance >= gate.stop_margin_m
