"""World files: format, validation errors that name the field, shipped worlds."""

import pytest
import yaml

from hybrid_nav_ros.errors import WorldError
from hybrid_nav_ros.sim.worlds import default_worlds_dir, load_world, world_from_dict

GOOD = {'start': [0, 0], 'target': [5, 0], 'obstacle_radius': 0.5,
        'obstacles': [[2, 0], {'centre': [3.5, 1.5], 'radius': 0.4}]}


def test_good_world_and_per_obstacle_radius():
    w = world_from_dict(GOOD)
    assert w.obstacles.radii.tolist() == [0.5, 0.4]
    assert w.params.obstacle_radius == 0.5 and w.profile == 'robot'


@pytest.mark.parametrize('mutate, field, text', [
    (lambda d: d.pop('target'), 'target', 'missing'),
    (lambda d: d.update(start=[2.1, 0]), 'start', 'inside obstacles[0]'),
    (lambda d: d.update(target=[3.5, 1.3]), 'target', 'inside obstacles[1]'),
    (lambda d: d['obstacles'].append([2.5, 0.5]), 'obstacles[2]', 'overlaps'),
    (lambda d: d.update(obstacle_radius=-1), 'obstacle_radius', '> 0'),
    (lambda d: d.update(start=[0, 'x']), 'start', 'two finite numbers'),
    (lambda d: d['obstacles'].append({'radius': 1}), 'obstacles[2].centre', 'missing'),
    (lambda d: d.update(colour='red'), 'colour', 'unknown key'),
    (lambda d: d.update(parameters={'mu': 0.5}), 'parameters', "'mu'"),
    (lambda d: d.update(obstacles=[{'centre': [5, 5], 'radius': 3.0}], target=[9, 0]),
     'obstacles[0].radius', 'sqrt(2)'),
])
def test_bad_worlds_name_the_field(mutate, field, text):
    data = yaml.safe_load(yaml.safe_dump(GOOD))
    mutate(data)
    with pytest.raises(WorldError) as err:
        world_from_dict(data, 'w.yaml')
    assert err.value.field == field and text in str(err.value)


def test_unreadable_and_missing_files(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('start: [0, 0\n')
    with pytest.raises(WorldError, match='not valid YAML at line 2'):
        load_world(bad)
    with pytest.raises(WorldError, match='no such file'):
        load_world(tmp_path / 'absent.yaml')


def test_shipped_worlds_cover_the_paper_and_reference_code():
    names = {p.stem for p in default_worlds_dir().glob('*.yaml')}
    paper = {'paper_1_single', 'paper_2_two', 'paper_3_four_down', 'paper_4_reduction',
             'code_4_second_evasion', 'code_5_four_obstacles', 'code_custom'}
    assert paper <= names
    assert {'robot_' + n.split('_', 1)[1] if n.startswith('paper') else 'robot_' + n
            for n in paper} <= names
    for n in paper:
        assert load_world(n).profile == 'paper'
