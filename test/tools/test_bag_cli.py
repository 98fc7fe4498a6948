"""``hybrid-nav bag-info`` and ``hybrid-nav evaluate`` through the CLI entry point (no ROS)."""

from __future__ import annotations

import json

import pytest

from hybrid_nav_ros.cli import main
from test.bags.factory import (WALL_T0, Recorded, downgrade_metadata, odom_bytes, synthetic_run,
                               tree_digest, write_bag)


def test_bag_info_reports_format_topics_and_exit_status(tmp_path, capsys):
    bag = write_bag(tmp_path / 'b', synthetic_run(n=6), 'sqlite3', version=8)
    downgrade_metadata(bag, 5)
    assert main(['bag-info', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'storage sqlite3, metadata version 5' in out
    assert '/odom' in out and 'nav_msgs/msg/Odometry' in out and 'problems:  none' in out
    assert main(['bag-info', '--json', str(bag)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {t['name']: t['count'] for t in info['topics']} == {'/odom': 6, '/cmd_vel': 6}
    assert info['duration_s'] == 0.251       # last cmd_vel: 5 periods of 50 ms + 1 ms
    # a directory that lost its metadata.yaml is read, with the problem reported (exit 1)
    unclosed = write_bag(tmp_path / 'u', synthetic_run(n=2), 'mcap')
    (unclosed / 'metadata.yaml').unlink()
    assert main(['bag-info', str(unclosed)]) == 1
    assert 'metadata.yaml is missing' in capsys.readouterr().out


def test_bag_info_and_evaluate_fail_loudly_on_bad_bags(tmp_path, capsys):
    (tmp_path / 'x.mcap').write_bytes(b'not an mcap')
    assert main(['bag-info', str(tmp_path / 'x.mcap')]) == 2
    assert 'cannot be opened' in capsys.readouterr().err
    only_cmd = write_bag(tmp_path / 'c', [m for m in synthetic_run(n=3)
                                          if m.topic == '/cmd_vel'], 'mcap')
    assert main(['evaluate', str(only_cmd)]) == 2
    assert 'evaluate needs recorded odom and scan' in capsys.readouterr().err
    assert main(['evaluate', str(only_cmd), '--set', 'nope=1']) == 2
    assert "parameter 'nope'" in capsys.readouterr().err


def test_evaluate_on_a_recorded_run_prints_json_and_plot(tmp_path, capsys):
    # odom and obstacles (PoseArray) only: ticks on the control grid, no recorded cmd_vel
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    arr = T['geometry_msgs/msg/PoseArray'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
                                        frame_id='odom'),
        poses=[T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=1.5, y=0.05, z=0.0),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))])
    goal = T['geometry_msgs/msg/PoseStamped'](header=arr.header, pose=arr.poses[0].__class__(
        position=T['geometry_msgs/msg/Point'](x=3.0, y=0.0, z=0.0),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))
    msgs = [Recorded('/goal_pose', 'geometry_msgs/msg/PoseStamped', WALL_T0,
                     bytes(ts.serialize_cdr(goal, 'geometry_msgs/msg/PoseStamped')))]
    for i in range(40):                   # robot creeping toward the obstacle, 10 Hz
        t = WALL_T0 + 1 + i * 100_000_000
        msgs.append(Recorded('/odom', 'nav_msgs/msg/Odometry', t, odom_bytes(0.03 * i, 0.0, t)))
        msgs.append(Recorded('/obstacles', 'geometry_msgs/msg/PoseArray', t + 1,
                             bytes(ts.serialize_cdr(arr, 'geometry_msgs/msg/PoseArray'))))
    bag = write_bag(tmp_path / 'run', msgs, 'mcap')
    before = tree_digest(bag)
    plot = tmp_path / 'ev.png'
    assert main(['evaluate', str(bag), '--json', '--plot', str(plot)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['tick_source'] == 'grid at control_rate_hz'
    assert report['commands']['compared_ticks'] == 0
    assert report['modes']['recomputed'][0].startswith('GO_TO_GOAL')
    assert any(m.startswith('AVOIDING') for m in report['modes']['recomputed'])
    assert report['metrics']['jumps']['D1a'] >= 1
    assert report['metrics']['path_length_m'] == 0.03 * 39
    assert plot.stat().st_size > 10_000
    # a smaller detection margin detects the obstacle later: fewer AVOIDING ticks
    assert main(['evaluate', str(bag), '--json', '--set', 'c0=0.45']) == 0
    later = json.loads(capsys.readouterr().out)

    def avoiding(rep):
        return sum(int(m.split('x')[-1]) for m in rep['modes']['recomputed']
                   if m.startswith('AVOIDING'))
    assert avoiding(later) < avoiding(report)
    assert tree_digest(bag) == before


def test_bag_info_empty_topic_and_bare_mcap_folder(tmp_path, capsys):
    from hybrid_nav_ros.bags import BagWriter
    from hybrid_nav_ros.bags.qos import RELIABLE
    with BagWriter(tmp_path / 'e', 'mcap') as writer:
        for topic in ('/odom', '/goal_pose'):
            writer.add_topic(topic, 'nav_msgs/msg/Odometry', [RELIABLE])
        writer.write('/odom', WALL_T0, odom_bytes(0.0, 0.0, WALL_T0))
    assert main(['bag-info', '--json', str(tmp_path / 'e')]) == 0     # an empty topic is fine
    info = json.loads(capsys.readouterr().out)
    assert {t['name']: t['count'] for t in info['topics']} == {'/odom': 1, '/goal_pose': 0}
    assert info['problems'] == []
    # a folder with a closed .mcap and no metadata.yaml: read, hint names bag-recover
    folder = tmp_path / 'copied'
    folder.mkdir()
    (tmp_path / 'e' / 'e.mcap').rename(folder / 'anything.mcap')
    assert main(['bag-info', str(folder)]) == 1
    out = capsys.readouterr().out
    assert 'anything.mcap is read on its own' in out and 'bag-recover' in out
    assert main(['bag-recover', str(folder)]) == 0
    assert main(['bag-info', str(tmp_path / 'copied_recovered')]) == 0
    assert 'problems:  none' in capsys.readouterr().out


def test_evaluate_topic_options_pick_namespaced_topics(tmp_path, capsys):
    run = []
    for ns in ('/a', '/b'):
        for i in range(30):
            t = WALL_T0 + i * 100_000_000
            x = 0.02 * i if ns == '/a' else 0.05 * i
            run.append(Recorded(f'{ns}/odom', 'nav_msgs/msg/Odometry', t, odom_bytes(x, 0.0, t)))
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    arr = T['geometry_msgs/msg/PoseArray'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
                                        frame_id='odom'), poses=[])
    for ns in ('/a', '/b'):
        run.append(Recorded(f'{ns}/obstacles', 'geometry_msgs/msg/PoseArray', WALL_T0 + 1,
                            bytes(ts.serialize_cdr(arr, 'geometry_msgs/msg/PoseArray'))))
    bag = write_bag(tmp_path / 'two', sorted(run, key=lambda m: m.t_ns), 'mcap')
    lengths = {}
    for ns in ('/a', '/b'):
        assert main(['evaluate', str(bag), '--json', '--namespace', ns]) == 0
        lengths[ns] = json.loads(capsys.readouterr().out)['metrics']['path_length_m']
    assert lengths['/a'] == pytest.approx(0.02 * 29) and lengths['/b'] == pytest.approx(0.05 * 29)
    assert main(['evaluate', str(bag), '--json', '--odom-topic', 'b/odom']) == 0
    assert json.loads(capsys.readouterr().out)['metrics']['path_length_m'] == \
        pytest.approx(0.05 * 29)
    assert main(['evaluate', str(bag), '--odom-topic', '/c/odom']) == 2
    assert '/c/odom has no messages' in capsys.readouterr().err
    assert main(['evaluate', str(bag), '--json']) == 0            # default: first by suffix
    assert json.loads(capsys.readouterr().out)['metrics']['path_length_m'] == \
        pytest.approx(0.02 * 29)
