"""Unicycle results table: aggregates match the runs, unfit worlds become noted rows."""

import math

import pytest

from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.sim.unicycle_model import simulate_unicycle
from hybrid_nav_ros.sim.worlds import load_world
from hybrid_nav_ros.tools.unicycle_report import main, markdown, rows


def test_rows_aggregate_the_offline_runs_of_both_mappings():
    table = rows(['turtlebot_1_single'], seeds=(0,))
    assert [r['mapping'] for r in table] == ['lookahead', 'heading']
    world = load_world('turtlebot_1_single')
    for row in table:
        run = simulate_unicycle(world, UnicycleParams(), row['mapping'])
        assert row['runs'] == 1 and row['success_rate'] == 1.0 and row['collisions'] == 0
        assert row['min_body_clearance_m'] == run.min_clearance_m > 0.0
        assert row['time_to_goal_s'] == run.time_s
        assert row['path_length_m'] == run.path_length_m


def test_noisy_seeds_take_the_worst_clearance_and_the_mean_time():
    (row,) = rows(['turtlebot_2_two'], ['lookahead'], seeds=(0, 1), noise=0.01)
    world = load_world('turtlebot_2_two')
    runs = [simulate_unicycle(world, UnicycleParams(), 'lookahead', noise_sigma=0.01, seed=s)
            for s in (0, 1)]
    assert runs[0].time_s != runs[1].time_s                     # the seeds really differ
    assert row['min_body_clearance_m'] == min(r.min_clearance_m for r in runs)
    assert row['time_to_goal_s'] == pytest.approx(sum(r.time_s for r in runs) / 2)


def test_world_that_does_not_fit_the_lookahead_is_a_noted_row():
    table = rows(['robot_code_4_second_evasion'], seeds=(0,))     # gaps 0.13 m < 2l = 0.2 m
    lookahead, heading = table
    assert lookahead['runs'] == 0 and 'lookahead_m' in lookahead['note']
    assert math.isnan(lookahead['success_rate'])
    assert heading['runs'] == 1 and heading['note'] == ''
    text = markdown(table)
    assert text.splitlines()[2].count('–') == 4 and 'overlap' in text


def test_cli_prints_one_line_per_cell(capsys):
    assert main(['--worlds', 'turtlebot_4_reduction', '--mappings', 'heading']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and lines[2].startswith('| turtlebot_4_reduction | heading | 1 |')
