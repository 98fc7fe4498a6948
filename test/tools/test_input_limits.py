"""Hostile worlds and flags through every verb: exit 2 naming the field, never a traceback."""

import os
import shutil
import subprocess
import sys

import pytest

from hybrid_nav_ros.cli import main
from hybrid_nav_ros.nodes import bringup
from test.sim.test_world_limits import HEAD, SECRET, alias_bomb

EXE = shutil.which('hybrid-nav', path=os.path.dirname(sys.executable))


def world_file(tmp_path, text: str | bytes, name: str = 'w.yaml') -> str:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return str(path)


#: (file content, text the message must contain): each failure found by the attacker.
HOSTILE_WORLDS = {
    'alias bomb': (alias_bomb(), 'anchors and aliases'),
    'non-UTF-8': (HEAD.encode() + b'name: "\xff"\n', 'not UTF-8'),
    'integer over 309 digits': (HEAD.replace('5, 0', '1' * 400 + ', 0'), 'target'),
    'list as profile': (HEAD + 'profile: [paper]\n', 'profile: expected a string'),
    'dict as profile': (HEAD + 'profile: {a: 1}\n', 'profile: expected a string'),
    'non-string parameters key': (HEAD + 'parameters: {1: 2}\n', 'parameters: keys must'),
    'deep nesting': (HEAD + 'description: ' + '[' * 50_000 + ']' * 50_000, 'nested deeper'),
    'huge max_time_s': (HEAD + 'max_time_s: 1.0e+300\n', 'max_time_s: 1e+300 s'),
    'YAML syntax error': (f'start: [0, 0]\nsecret: {SECRET}: x\n', 'line 2, column'),
}


@pytest.mark.parametrize('case', HOSTILE_WORLDS)
def test_hostile_world_files_exit_2_naming_the_field(tmp_path, capsys, case):
    text, expected = HOSTILE_WORLDS[case]
    assert main(['run', world_file(tmp_path, text), '--json']) == 2
    out, err = capsys.readouterr()
    assert out == '' and expected in err and 'Traceback' not in err
    assert SECRET not in err


def test_far_target_with_huge_horizon_is_refused_before_running(tmp_path, capsys):
    far = HEAD.replace('[5, 0]', '[900000, 0]')
    path = world_file(tmp_path, far + 'max_time_s: 100000000\n')
    assert main(['run', path]) == 2
    assert 'max_time_s: 1e+08 s at 20 Hz is more than 100000' in capsys.readouterr().err
    assert main(['run', world_file(tmp_path, far, 'far.yaml'), '--max-time', '1e12']) == 2
    assert 'argument' not in capsys.readouterr().err        # the tick rule, after the world


def test_max_time_among_many_obstacles_is_bounded(tmp_path, capsys):
    rows = ''.join(f'  - [{2 * (k % 40) + 3}, {2 * (k // 40)}]\n' for k in range(1000))
    path = world_file(tmp_path, 'start: [0, -3]\ntarget: [0, 3]\nobstacle_radius: 0.5\n'
                      'obstacles:\n' + rows)
    assert main(['run', path, '--max-time', '1001']) == 2
    assert '--max-time: 1001 s at 20 Hz with 1000 obstacles' in capsys.readouterr().err


@pytest.mark.parametrize('flags, text', [
    (['--max-time', '-1'], 'argument --max-time: expected a finite number > 0'),
    (['--max-time', 'nan'], 'argument --max-time'),
    (['--max-time', 'inf'], 'argument --max-time'),
    (['--max-time', '1e6'], '--max-time: 1e+06 s at 100 Hz is more than 100000 control ticks'),
    (['--seed', '-1'], 'argument --seed: expected an integer in [0, '),
    (['--seed', '1' * 400], 'argument --seed'),
    (['--noise', 'inf'], 'argument --noise'),
    (['--noise', '1e300'], 'argument --noise'),
    (['--plot', '/etc/hostname/sub/f.png'], 'argument --plot'),   # under a file
    (['--plot', 'figure.xyz'], 'argument --plot: expected a file name ending in one of'),
    (['--plot', 'figure'], 'argument --plot'),
    (['--set', 'k=1e999'], "'k': must be finite"),
    (['--set', 'control_rate_hz=1e300'], "'control_rate_hz'"),
])
def test_bad_run_flags_exit_2_naming_the_option(capsys, flags, text):
    assert main(['run', 'paper_1_single', *flags]) == 2
    err = capsys.readouterr().err
    assert text in err and 'Traceback' not in err


def test_plot_to_a_folder_is_refused(tmp_path, capsys):
    (tmp_path / 'f.png').mkdir()
    assert main(['run', 'paper_1_single', '--plot', str(tmp_path / 'f.png')]) == 2
    assert 'is a folder' in capsys.readouterr().err


def test_figures_into_an_impossible_folder_exit_2(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main(['figures', str(blocker / 'sub')]) == 2
    assert 'outdir: cannot write' in capsys.readouterr().err


@pytest.mark.parametrize('flags, text', [
    (['--n', '0'], 'argument --n'),
    (['--n', '10000000'], 'argument --n: expected an integer in [1, 100000]'),
    (['--seeds', '-3'], 'argument --seeds'),
    (['--workers', '0'], 'argument --workers'),
    (['--world-seed', '-1'], 'argument --world-seed'),
])
def test_bad_bench_flags_exit_2_before_any_suite_runs(tmp_path, capsys, flags, text):
    assert main(['bench', 'montecarlo', '--out', str(tmp_path), *flags]) == 2
    assert text in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_bench_out_that_cannot_be_created_exits_2(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main(['bench', 'compute', '--quick', '--out', str(blocker / 'x')]) == 2
    assert '--out: cannot write' in capsys.readouterr().err


@pytest.mark.parametrize('flags, text', [
    (['--timeout', 'nan'], 'argument --timeout'),
    (['--timeout', '-2'], 'argument --timeout'),
    (['--real-time-factor', '0'], 'argument --real-time-factor'),
    (['--real-time-factor', 'inf'], 'argument --real-time-factor'),
    (['--plot', 'x.nope'], 'argument --plot'),
])
def test_bringup_flags_are_checked_by_argparse(capsys, flags, text):
    assert bringup.main(['paper_1_single', *flags]) == 2
    assert text in capsys.readouterr().err


@pytest.mark.parametrize('case', ['alias bomb', 'non-UTF-8', 'deep nesting', 'list as profile'])
def test_bringup_world_argument_exits_2_before_ros_starts(tmp_path, capsys, case):
    assert bringup.main([world_file(tmp_path, HOSTILE_WORLDS[case][0]), '--no-record']) == 2
    err = capsys.readouterr().err
    assert err.startswith('bringup: ') and HOSTILE_WORLDS[case][1] in err


def test_bringup_timeout_beyond_the_tick_cap_exits_2(capsys):
    assert bringup.main(['paper_1_single', '--timeout', '5000', '--no-record']) == 2
    assert '--timeout: 5000 s at 100 Hz' in capsys.readouterr().err


@pytest.mark.parametrize('argv_of', [
    lambda p: ['run', world_file(p, alias_bomb())],
    lambda p: ['run', world_file(p, b'\xff\xfe\x00bad')],
    lambda p: ['run', 'paper_1_single', '--seed', '-1'],
    lambda p: ['run', world_file(p, f'start: [0, 0]\nx: {SECRET}: y\n')],
], ids=['alias-bomb', 'binary', 'seed', 'secret-syntax-error'])
def test_console_script_exit_status_is_2_without_traceback(tmp_path, argv_of):
    proc = subprocess.run([EXE, *argv_of(tmp_path)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and proc.stdout == ''
    assert proc.stderr.strip() and 'Traceback' not in proc.stderr
    assert SECRET not in proc.stderr


def test_evaluate_plot_path_is_checked_before_the_bag_is_read(tmp_path, capsys):
    assert main(['evaluate', str(tmp_path / 'no_bag'), '--plot', 'x.nope']) == 2
    assert 'argument --plot' in capsys.readouterr().err


def test_unicycle_report_refuses_hostile_worlds_and_flags(tmp_path, capsys):
    from hybrid_nav_ros.tools import unicycle_report
    assert unicycle_report.main(['--worlds', world_file(tmp_path, alias_bomb())]) == 2
    assert 'aliases' in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        unicycle_report.main(['--noise', 'nan'])
    assert stop.value.code == 2 and 'argument --noise' in capsys.readouterr().err
