"""Worlds of physical shapes: format, derived radii, old disk worlds unchanged, moving shapes."""

import dataclasses

import numpy as np
import pytest
import yaml

from hybrid_nav_ros.control.params import profile
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.errors import WorldError
from hybrid_nav_ros.sim.closed_loop import segment_clearance, simulate
from hybrid_nav_ros.sim.shapes import Circle, MovingCircle, Polygon, Segment
from hybrid_nav_ros.sim.unicycle_model import arc_sagitta, body_obstacles, simulate_unicycle
from hybrid_nav_ros.sim.worlds import default_worlds_dir, load_world, world_from_dict

SHAPES = {'profile': 'turtlebot', 'start': [0, 0], 'target': [6, 0], 'shapes': [
    {'circle': {'centre': [2, 0.5], 'radius': 0.1}},
    {'segment': {'a': [3, -1], 'b': [3, -0.3]}},
    {'polygon': [[4, 0.3], [4.6, 0.3], [4.6, 0.9], [4, 0.9]]},
    {'moving_circle': {'radius': 0.25, 'waypoints': [[5, -2], [5, 2]], 'speed': 0.5}},
    {'moving_circle': {'radius': 0.2, 'centre': [1, -3], 'velocity': [0, 0.3]}},
]}


def copy(data):
    return yaml.safe_load(yaml.safe_dump(data))


def test_shapes_load_physical_and_inflate_by_rho():
    w = world_from_dict(copy(SHAPES))
    rho = w.params.robot_radius + w.params.safety_margin
    assert w.inflation == rho == pytest.approx(0.23)
    kinds = [type(s) for s in w.shapes]
    assert kinds == [Circle, Segment, Polygon, MovingCircle, MovingCircle]
    assert w.shapes[0].radius == 0.1                       # physical, as written
    assert w.obstacles.radii.tolist() == pytest.approx([0.1 + rho] + [rho] * 5
                                                       + [0.25 + rho, 0.2 + rho])
    assert len(w.obstacles) == 1 + 1 + 4 + 2
    assert not w.is_static and not w.is_disk_world


def test_moving_shapes_at_time_t():
    w = world_from_dict(copy(SHAPES))
    assert w.shapes_at(4.0).shapes[3] == Circle((5.0, 0.0), 0.25)
    assert w.shapes_at(10.0).shapes[4].centre == pytest.approx((1.0, 0.0))
    ids = w.obstacles_at(4.0).ids
    assert ids == w.obstacles.ids and ids == w.obstacles_at(9.0).ids
    assert w.obstacles_at(4.0).centres[6].tolist() == [5.0, 0.0]
    assert w.obstacles_at(0.0).centres.tolist() == w.obstacles.centres.tolist()


def test_parameters_state_the_robot_once():
    data = copy(SHAPES)
    data['parameters'] = {'robot_radius': 0.2, 'safety_margin': 0.1}
    w = world_from_dict(data)
    assert w.obstacles.radii[0] == pytest.approx(0.1 + 0.3)


def test_old_disk_world_derives_physical_radii_and_keeps_b_o():
    w = load_world('turtlebot_2_two')
    assert w.obstacles.radii.tolist() == [0.43, 0.53]                  # b_o, unchanged
    assert [s.radius for s in w.shapes] == pytest.approx([0.2, 0.3])   # b_o - rho
    assert w.is_disk_world and w.is_static
    paper = load_world('paper_1_single')                               # a point robot
    assert paper.inflation == 0.0 and paper.shapes[0].radius == 0.3


@pytest.mark.parametrize('mutate, field, text', [
    (lambda d: d.update(obstacle_radius=0.2), 'obstacle_radius', 'not larger than rho'),
    (lambda d: d['obstacles'].append({'centre': [4, 2], 'radius': 0.2}),
     'obstacles[1].radius', 'not larger than rho'),
    (lambda d: d.pop('obstacles'), 'obstacles', 'or shapes'),
    (lambda d: d.update(obstacles=[[2, 0]], obstacle_radius=None) or d.pop('obstacle_radius'),
     'obstacle_radius', 'missing'),
])
def test_old_worlds_too_small_for_the_robot_are_rejected_naming_the_field(mutate, field, text):
    data = {'profile': 'turtlebot', 'start': [0, 0], 'target': [5, 0], 'obstacle_radius': 0.43,
            'obstacles': [[2, 0]]}
    mutate(data)
    with pytest.raises(WorldError) as err:
        world_from_dict(data, 'w.yaml')
    assert err.value.field == field and text in str(err.value)


@pytest.mark.parametrize('mutate, field, text', [
    (lambda d: d['shapes'].append({'square': {}}), 'shapes[5]', 'one key'),
    (lambda d: d['shapes'].append({'circle': {'centre': [9, 9]}}), 'shapes[5].circle.radius',
     'missing'),
    (lambda d: d['shapes'].append({'circle': {'centre': [9, 9], 'radius': -1}}),
     'shapes[5].circle.radius', '> 0'),
    (lambda d: d['shapes'].append({'segment': {'a': [9, 9], 'b': [9, 9]}}),
     'shapes[5].segment', 'differ'),
    (lambda d: d['shapes'].append({'polygon': [[9, 9], [10, 9], [11, 9]]}),
     'shapes[5].polygon', 'convex'),
    (lambda d: d['shapes'][3]['moving_circle'].update(speed=0), 'shapes[3].moving_circle.speed',
     '> 0'),
    (lambda d: d['shapes'][3]['moving_circle'].update(loop='yes'),
     'shapes[3].moving_circle.loop', 'true or false'),
    (lambda d: d['shapes'][4]['moving_circle'].update(speed=1),
     'shapes[4].moving_circle.speed', 'unknown key'),
    (lambda d: d.update(start=[2, 0.3]), 'start', 'shapes[0]'),
    (lambda d: d.update(target=[3.1, -0.5]), 'target', 'shapes[1]'),
    (lambda d: d.update(shapes={}), 'shapes', 'list'),
])
def test_bad_shapes_name_the_field(mutate, field, text):
    data = copy(SHAPES)
    mutate(data)
    with pytest.raises(WorldError) as err:
        world_from_dict(data, 'w.yaml')
    assert err.value.field == field and text in str(err.value)


# -- old worlds give the same runs; the physical rebuilds give the same runs ----------------------
@pytest.mark.parametrize('name', ['turtlebot_1_single', 'turtlebot_3_four_down',
                                  'turtlebot_4_reduction'])
def test_physical_rebuild_runs_exactly_like_the_disk_world(name):
    """tb_phys_k states r_i and ρ; turtlebot_k states b_o,i: same controller input, same runs,
    holonomic and unicycle, so the shape path (capsules, sweeps vs physical shapes) equals
    the disk path."""
    disks = load_world(name)
    rebuilt = load_world('tb_phys_' + name.split('_', 1)[1])
    assert np.allclose(rebuilt.obstacles.radii, disks.obstacles.radii, atol=1e-15)

    def same(a, b):
        sa, sb = a.summary(), b.summary()
        sa.pop('world'), sb.pop('world')
        assert sa == sb

    same(simulate(disks), simulate(rebuilt))
    same(simulate(disks, noise_sigma=0.01, seed=2), simulate(rebuilt, noise_sigma=0.01, seed=2))
    same(simulate_unicycle(disks, UnicycleParams()), simulate_unicycle(rebuilt, UnicycleParams()))


@pytest.mark.parametrize('name', ['robot_2_two', 'paper_3_four_down', 'code_custom'])
def test_old_disk_world_json_equals_the_disk_path(name):
    """`hybrid-nav run --json` of an old world: the contact check against physical disks grown
    by ρ gives exactly the old check against the b_o disks along the same steps."""
    world = load_world(name)
    run = simulate(world)
    xs = run.trajectory.positions()
    old = min(segment_clearance(a, b, world.obstacles) for a, b in zip(xs, xs[1:]))
    assert run.reached and run.min_clearance_m == pytest.approx(old, abs=1e-12)


@pytest.mark.parametrize('name', ['turtlebot_2_two', 'robot_3_four_down'])
def test_old_disk_world_unicycle_body_clearance_equals_the_disk_path(name):
    """The body disk vs the physical disks (r = b_o − ρ) is the old axle vs b_o − margin."""
    world = load_world(name)
    robot = UnicycleParams(mapping='heading')
    run = simulate_unicycle(world, robot)
    body = body_obstacles(world.obstacles, robot)
    tr, dt = run.trajectory, world.params.dt
    old = min(segment_clearance(a, b, body) - arc_sagitta(v, w, dt)
              for a, b, (v, w) in zip(tr.x, tr.x[1:], tr.twist))
    assert run.reached and run.min_clearance_m == pytest.approx(old, abs=1e-12)


def test_a_point_robot_world_on_a_body_needs_the_body_stated():
    """A paper world has ρ = 0 (a point robot): its disks are 0.3 m physical. A unicycle with a
    0.18 m body must say so, and then the world's b_o = 0.3 m leaves r = 0.07 m."""
    world = load_world('paper_1_single', overrides={'robot_radius': 0.18,
                                                    'safety_margin': 0.05})
    assert world.shapes[0].radius == pytest.approx(0.07)
    run = simulate_unicycle(world, UnicycleParams())
    assert run.reached and not run.collided
    assert run.min_clearance_m > UnicycleParams().safety_margin_m


def test_every_shipped_scene_loads():
    names = sorted(p.stem for p in default_worlds_dir().glob('tb_*.yaml'))
    expected = {'tb_mixed_radii', 'tb_person_crossing_03', 'tb_person_crossing_05',
                'tb_phys_1_single', 'tb_phys_2_two', 'tb_phys_3_four_down',
                'tb_phys_4_reduction', 'tb_corridor_box', 'tb_two_boxes_gap', 'tb_u_trap',
                'tb_l_shape', 'tb_corridor_turn'}
    expected |= {f'tb_wall_{n}m{a}' for n in (1, 2, 4) for a in ('', '_30deg')}
    expected |= {f'tb_rooms_door_{w}_{s}' for w in ('09', '12') for s in ('on', 'off')}
    assert expected <= set(names)
    for name in names:
        w = load_world(name)
        assert w.profile == 'turtlebot' and w.inflation == pytest.approx(0.23)
        assert not w.is_disk_world


def test_with_params_keeps_the_physical_shapes():
    w = load_world('tb_mixed_radii')
    other = w.with_params(profile('turtlebot', k=2.0))
    assert other.shapes == w.shapes and other.params.k == 2.0
    assert dataclasses.replace(w, params=other.params).shapes == w.shapes
