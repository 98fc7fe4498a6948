"""Physical shapes through the controller's real scan path (sim/scan_loop.py).

The fake sensor casts the physical surfaces (REAL_WORLD R1); the ControlPipeline is driven as
the controller node drives it, with the ``turtlebot`` profile and default ScanParams and
UnicycleParams (the values of ``config/controller_turtlebot.yaml``), σ = 1 cm range noise and
5 % dropouts. The body clearance is measured against the physical shapes over every step.
"""

import math

import pytest

from hybrid_nav_ros.baselines import CONTROLLERS
from hybrid_nav_ros.control.automaton import HybridState, Mode, TickResult
from hybrid_nav_ros.control.gate import GateParams
from hybrid_nav_ros.control.geometry import Vec
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.sim.scan_loop import ScanLoopSettings, run_scan_loop
from hybrid_nav_ros.sim.worlds import load_world, world_from_dict

ROBOT = UnicycleParams()
MARGIN = 0.05                   # turtlebot profile safety_margin


@pytest.mark.parametrize('name', ['tb_phys_1_single', 'tb_phys_2_two', 'tb_phys_3_four_down'])
def test_profile_radius_worlds_keep_the_margin_through_the_scan(name):
    """The look-ahead guarantee (body clearance ≥ margin) survives the real scan."""
    for seed in range(2):
        res = run_scan_loop(load_world(name), robot=ROBOT, seed=seed)
        assert res.outcome == 'reached'
        assert res.contacts == 0
        assert res.min_body_clearance_m > MARGIN - 0.01          # σ = 1 cm range noise


def test_physical_disks_of_mixed_radii_keep_the_designed_clearance():
    """REAL_WORLD R1/R3: legs (0.1 m), a bin (0.3 m) and a pillar (0.8 m), a radius fitted per
    object: the holonomic robot reaches with the designed clearance; the unicycle (disks grown
    by its look-ahead) never touches them, reached or stopped."""
    world = load_world('tb_mixed_radii')
    for seed in range(2):
        res = run_scan_loop(world, seed=seed)
        assert res.outcome == 'reached' and res.contacts == 0
        assert res.min_body_clearance_m > MARGIN - 0.01
        uni = run_scan_loop(world, robot=ROBOT, seed=seed)
        assert uni.contacts == 0 and uni.min_body_clearance_m > 0.0


@pytest.mark.parametrize('name', ['tb_wall_4m_30deg', 'tb_wall_2m', 'tb_corridor_turn'])
def test_walls_seen_from_afar_are_passed_without_contact(name):
    """A wall's far end appears as the robot comes closer; ℓ follows it (automaton
    ``_grown_capsule``), so the robot never cuts the real end (before: body 0.09–0.18 m
    inside a 4 m wall at 30° in every run)."""
    for robot in (None, ROBOT):
        res = run_scan_loop(load_world(name), robot=robot, seed=0)
        assert res.outcome == 'reached', (robot, res.outcome, res.modes)
        assert res.contacts == 0 and res.min_body_clearance_m > 0.0


def _corridor(start: Vec, target: Vec) -> dict:
    """A straight 1 m corridor along x with a wall across its end at x = 3."""
    return {'profile': 'turtlebot', 'start': list(start), 'target': list(target),
            'max_time_s': 20,
            'shapes': [{'segment': {'a': [-1, 0.5], 'b': [4, 0.5]}},
                       {'segment': {'a': [-1, -0.5], 'b': [4, -0.5]}},
                       {'segment': {'a': [3, -0.5], 'b': [3, 0.5]}}]}


def test_contacts_are_counted_and_the_run_ends_collided():
    """A law that drives straight at the goal through a wall: the harness sees the contact."""
    class Straight:
        def __init__(self, params, target):
            self.params, self.target = params, target
            self.state = HybridState()

        def set_target(self, target):
            self.target = target

        def reset(self):
            pass

        def tick(self, x, obstacles, t=0.0):
            dx, dy = self.target[0] - x[0], self.target[1] - x[1]
            n = math.hypot(dx, dy)
            u = (0.0, 0.0) if n < 0.05 else (0.2 * dx / n, 0.2 * dy / n)
            return TickResult(u, Mode.GO_TO_GOAL if n >= 0.05 else Mode.REACHED, self.state)

    world = world_from_dict(_corridor((0.0, 0.0), (3.8, 0.0)))
    settings = ScanLoopSettings(max_time_s=30.0)
    res = run_scan_loop(world, controller=Straight, seed=0, settings=settings,
                        gate=GateParams(enabled=False))
    assert res.contacts >= 1 and res.outcome == 'collided'
    assert res.min_body_clearance_m < 0.0
    # the collision gate (the node's default) stops the same law short of the wall
    gated = run_scan_loop(world, controller=Straight, seed=0, settings=settings)
    assert gated.contacts == 0 and gated.gate_interventions > 0
    assert gated.min_body_clearance_m >= 0.05 - 0.011          # stop margin, σ = 1 cm


def test_a_stopped_robot_is_reported_blocked_and_a_baseline_runs_through_the_scan():
    """A goal just behind a 6 m wall is infeasible: the hybrid rests (INFEASIBLE), the
    harness calls it blocked or stuck (it never got closer), nothing is touched."""
    world = world_from_dict({'profile': 'turtlebot', 'start': [0, 0], 'target': [2.6, 0],
                             'max_time_s': 40,
                             'shapes': [{'segment': {'a': [2, -3], 'b': [2, 3]}}]})
    res = run_scan_loop(world, seed=0, settings=ScanLoopSettings(stall_s=2.0))
    assert res.outcome in ('blocked', 'stuck') and res.contacts == 0
    assert res.modes.get('INFEASIBLE', 0) > 0
    apf = run_scan_loop(load_world('tb_phys_1_single'), controller=CONTROLLERS['apf'], seed=0)
    assert apf.time_s > 0.0 and apf.path_length_m > 0.5


@pytest.mark.parametrize('name, robot', [('tb_rooms_door_12_off', None),
                                         ('tb_l_shape', ROBOT)])
def test_rooms_scenes_are_reached_following_the_plan(name, robot):
    """Issue 15: with the planner's plan the door off the line (point mass) and the L-shape
    (unicycle) are reached without contact; before, near carrots infeasible for a room's walls
    kept the robot dithering in the first room (STUCK) and the goal beside the L's wall left
    the unicycle at rest on a wedge boundary (BLOCKED)."""
    res = run_scan_loop(load_world(name), robot=robot, seed=0 if robot is None else 1,
                        settings=ScanLoopSettings(plan=True))
    assert res.outcome == 'reached' and res.contacts == 0
    assert res.time_s < 40.0


def test_the_gap_between_two_boxes_is_passed_through_the_scan():
    """A 0.9 m gap between two boxes (wider than the inflated body, 2ρ = 0.46 m): before,
    ghost circles of the box faces (0.6–1.2 m, a face plus one return of the box's side)
    closed the gap and every run stopped BLOCKED in front of it; now the beams beside such a
    circle refute it, and a group of capsules that overlap reaches the automaton as its
    nearest member. (tb_corridor_box gets through its gap too, but some runs end INFEASIBLE
    near the target, where the lower wall running past it is ℓ: docs/design.md "Boxes and
    walls together".)"""
    res = run_scan_loop(load_world('tb_two_boxes_gap'), seed=0)
    assert res.outcome == 'reached', (res.outcome, res.modes)
    assert res.contacts == 0 and res.min_body_clearance_m > 0.0


@pytest.mark.parametrize('name', ['tb_corridor_box', 'tb_two_boxes_gap'])
def test_the_unicycle_passes_the_gaps_beside_boxes_through_the_scan(name):
    """The 0.85 m gap beside the corridor's box and the 0.9 m gap between two boxes, for the
    TurtleBot: before, every run stopped BLOCKED in front of the gap (obstacles grown by the
    look-ahead l = 0.15 m: 2(ρ + l + δ) = 0.86 m, no room for the controlled point; a box's
    face seen edge-on as a circle bulging into the gap; the L of a box's two sides merged into
    a tilted cover across it). docs/controller.md §7a.2, docs/design.md "Boxes and walls"."""
    res = run_scan_loop(load_world(name), robot=ROBOT, seed=0)
    assert res.outcome == 'reached', (res.outcome, res.modes)
    assert res.contacts == 0 and res.min_body_clearance_m > 0.0


def test_the_recoveries_a_run_started_are_counted():
    # the paper's four touching disks at σ = 1 cm: seed 0 dithers at a reduced c until the
    # watchdog says STUCK and the supervisor backs off once; seed 1 passes without
    world = load_world('paper_3_four_down')
    runs = {seed: run_scan_loop(world, seed=seed) for seed in (0, 1)}
    assert runs[1].reached and runs[1].recoveries == 0 and 'RECOVERING' not in runs[1].modes
    assert runs[0].reached and runs[0].recoveries >= 1 and runs[0].modes['RECOVERING'] > 0
