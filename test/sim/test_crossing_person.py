"""Closed loop through the scan with a person crossing at 0.3 and 0.5 m/s (REAL_WORLD R5): the
shipped TurtleBot setup, collision gate and moving-track growth on, σ = 1 cm, 5 % dropouts,
20 seeds per speed (test.sim.crossing_runs)."""

import pytest

from hybrid_nav_ros.sim.worlds import load_world
from test.sim.crossing_runs import WORLDS, configurations, crossing_run


@pytest.mark.parametrize('name', WORLDS)
def test_the_crossing_person_is_never_touched_over_20_seeds(name):
    world = load_world(name)
    gate, moving = configurations(world)['both']
    runs = [crossing_run(world, seed, gate, moving) for seed in range(20)]
    assert not [r for r in runs if r.contact]
    assert all(r.mode == 'REACHED' for r in runs)
    # the body kept at least the gate's stop margin from the person
    assert min(r.clearance for r in runs) >= gate.stop_margin_m


def test_the_gate_alone_keeps_more_room_than_no_layer_at_0_3_m_s():
    """Without the growth, the gate's interventions (counted) widen the closest approach."""
    world = load_world('tb_person_crossing_03')
    configs = configurations(world)
    bare = [crossing_run(world, seed, *configs['neither']) for seed in range(3)]
    gated = [crossing_run(world, seed, *configs['gate']) for seed in range(3)]
    assert all(r.interventions == 0 for r in bare) and all(r.interventions for r in gated)
    assert min(r.clearance for r in gated) > min(r.clearance for r in bare) + 0.03
