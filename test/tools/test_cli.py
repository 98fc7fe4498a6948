"""``hybrid-nav run`` / ``figures``: the JSON contract, exit statuses, figures."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from hybrid_nav_ros.cli import main

KEYS = {'reached', 'collided', 'blocked', 'time_s', 'path_length_m', 'min_clearance_m',
        'jumps', 'escapes', 'q_switches'}


def test_run_json_is_exactly_one_object_with_the_contract(capsys):
    assert main(['run', 'paper_4_reduction', '--json']) == 0
    out = capsys.readouterr().out
    data = json.loads(out)                              # exactly one JSON document
    assert out.strip().count('\n') == 0
    assert KEYS <= set(data)
    assert set(data['jumps']) == {'D1a', 'D1b', 'D2', 'D3'}
    assert data['reached'] is True and data['jumps']['D1b'] >= 2


def test_run_overrides_profile_and_noise_change_the_result(capsys):
    main(['run', 'robot_1_single', '--json', '--set', 'v_max=0.2'])
    slow = json.loads(capsys.readouterr().out)
    main(['run', 'robot_1_single', '--json'])
    fast = json.loads(capsys.readouterr().out)
    assert slow['time_s'] > fast['time_s'] * 1.3
    main(['run', 'robot_1_single', '--json', '--noise', '0.01', '--seed', '4'])
    noisy = json.loads(capsys.readouterr().out)
    assert noisy['reached'] and noisy['path_length_m'] != fast['path_length_m']


@pytest.mark.parametrize('argv, text', [
    (['run', 'paper_1_single', '--set', 'mu=0.9'], "'mu'"),
    (['run', 'paper_1_single', '--set', 'lam=0.5'], "'lam'"),
    (['run', 'paper_1_single', '--set', 'nonsense'], 'NAME=VALUE'),
    (['run', 'paper_1_single', '--profile', 'warp'], 'unknown profile'),
    (['run', 'paper_1_single', '--noise', 'nan'], '--noise'),
    (['run', 'no_such_world'], 'no such file'),
])
def test_bad_input_exits_2_with_the_reason(capsys, argv, text):
    assert main(argv) == 2
    assert text in capsys.readouterr().err


def test_malformed_world_file_via_console_script(tmp_path):
    bad = tmp_path / 'w.yaml'
    bad.write_text('start: [0, 0]\ntarget: [5, 0]\nobstacle_radius: 0.5\n')
    exe = shutil.which('hybrid-nav', path=os.path.dirname(sys.executable))
    proc = subprocess.run([exe, 'run', str(bad), '--json'], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ''
    assert 'obstacles: missing required key' in proc.stderr


def test_plot_and_figures_write_pngs(tmp_path, capsys):
    png = tmp_path / 'one.png'
    assert main(['run', 'paper_2_two', '--plot', str(png)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert main(['figures', str(tmp_path / 'figs')]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    made = sorted(p.stem for p in (tmp_path / 'figs').glob('*.png'))
    assert len(made) == 7 and all('reached=True' in line for line in lines[1:])


def test_controller_option_selects_a_baseline(capsys):
    """APF stops at the saddle behind the obstacle (controller.md §6.1); the hybrid passes it."""
    assert main(['run', 'paper_1_single', '--json', '--controller', 'apf',
                 '--max-time', '12']) == 0
    apf = json.loads(capsys.readouterr().out)
    assert apf['controller'] == 'apf' and not apf['reached'] and apf['path_length_m'] < 0.5
    assert main(['run', 'paper_1_single', '--controller', 'warp']) == 2


def test_turtlebot_worlds_run_the_unicycle_offline(capsys):
    """The turtlebot profile drives the differential-drive model by default (controller.md §7)."""
    assert main(['run', 'turtlebot_1_single', '--json', '--mapping', 'heading']) == 0
    heading = json.loads(capsys.readouterr().out)
    assert heading['controller'] == 'hybrid-unicycle-heading' and heading['reached']
    assert heading['min_clearance_m'] > 0.0                   # clearance of the robot body
    assert main(['run', 'turtlebot_1_single', '--json', '--robot-model', 'holonomic']) == 0
    assert json.loads(capsys.readouterr().out)['controller'] == 'hybrid'
