"""BagReader on every layout the player must read, and loud failures on broken bags."""

from __future__ import annotations

from pathlib import Path

import pytest

from hybrid_nav_ros.bags import (BagEmptyError, BagReader, BagReadError, BagTopicError,
                                 BagTypeError, BagVersionError, BagWriteError, BagWriter,
                                 header_stamp_ns)
from hybrid_nav_ros.bags.qos import RELIABLE, SENSOR_DATA, playback_qos
from rosbags.interfaces import QosDurability, QosReliability

from .factory import (WALL_T0, bare_mcap, downgrade_metadata, humble_sqlite, synthetic_run,
                      tree_digest, twist_bytes, write_bag)

RUN = synthetic_run(n=10)


def _read_all(path: Path) -> list:
    with BagReader(path) as bag:
        return [(m.topic, m.log_time_ns, m.data) for m in bag.messages()]


def _expected() -> list:
    return sorted(((m.topic, m.t_ns, m.data) for m in RUN), key=lambda r: r[1])


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
@pytest.mark.parametrize('version', [4, 5, 6, 7, 8, 9])
def test_every_metadata_version_reads_byte_for_byte(tmp_path, storage, version):
    bag = write_bag(tmp_path / 'b', RUN, storage, version=9 if version == 9 else 8)
    if version < 8:
        downgrade_metadata(bag, version)
    with BagReader(bag) as reader:
        info = reader.info()
        odom_qos = next(t for t in info.topics if t.name == '/odom').offered_qos
    assert info.metadata_version == version and info.storage == storage
    assert {t.name: t.count for t in info.topics} == {'/odom': 10, '/cmd_vel': 10}
    assert odom_qos[0].reliability == QosReliability.RELIABLE
    assert _read_all(bag) == _expected()


def test_humble_sqlite_without_definitions_falls_back_to_jazzy_types(tmp_path):
    bag = write_bag(tmp_path / 'b', RUN, 'sqlite3', version=8)
    downgrade_metadata(bag, 5)
    humble_sqlite(bag)
    with BagReader(bag) as reader:
        info = reader.info()
        msg = next(reader.messages(['/cmd_vel']))
        assert reader.deserialize(msg).linear.x == pytest.approx(0.2)
    assert not any(t.has_definition for t in info.topics)
    assert info.problems == ()


def test_bare_mcap_file_and_unclosed_directory(tmp_path):
    bag = write_bag(tmp_path / 'b', RUN, 'mcap')
    bare = bare_mcap(bag, tmp_path / 'run.mcap')
    with BagReader(bare) as reader:
        info = reader.info()
    assert info.layout == 'bare file' and info.metadata_version is None
    assert {t.name: t.count for t in info.topics} == {'/odom': 10, '/cmd_vel': 10}
    assert _read_all(bare) == _expected()
    # a directory that lost its metadata.yaml (recorder killed) is read through its store
    folder = tmp_path / 'unclosed'
    folder.mkdir()
    bare.rename(folder / 'unclosed_0.mcap')
    with BagReader(folder) as reader:
        assert 'metadata.yaml is missing' in reader.info().problems[0]


def test_sim_time_stamps_with_wall_clock_log_times(tmp_path):
    run = synthetic_run(n=5, stamp0_ns=3_000_000_000)
    bag = write_bag(tmp_path / 'b', run, 'mcap')
    with BagReader(bag) as reader:
        first = next(reader.messages(['odom']))
        assert first.log_time_ns == WALL_T0
        assert header_stamp_ns(reader.deserialize(first)) == 3_000_000_000


def test_source_bag_is_never_modified(tmp_path):
    for storage in ('sqlite3', 'mcap'):
        bag = write_bag(tmp_path / storage, RUN, storage)
        before = tree_digest(bag)
        mtimes = {p: p.stat().st_mtime_ns for p in bag.iterdir()}
        _read_all(bag)
        with BagReader(bag) as reader:
            reader.info()
        assert tree_digest(bag) == before
        assert {p: p.stat().st_mtime_ns for p in bag.iterdir()} == mtimes
        assert sorted(bag.iterdir()) == sorted(mtimes)      # no -wal/-shm/journal left


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_truncated_store_fails_loudly(tmp_path, storage):
    bag = write_bag(tmp_path / 'b', RUN, storage)
    store = next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
    store.write_bytes(store.read_bytes()[: store.stat().st_size // 2])
    with pytest.raises(BagReadError, match=str(bag)):
        _read_all(bag)


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_corrupted_store_fails_loudly(tmp_path, storage):
    bag = write_bag(tmp_path / 'b', RUN, storage)
    store = next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
    raw = bytearray(store.read_bytes())
    raw[:16] = b'\xff' * 16                  # magic / sqlite header destroyed
    store.write_bytes(bytes(raw))
    with pytest.raises(BagReadError, match='cannot be opened'):
        _read_all(bag)


def test_empty_and_miscounted_bags_fail_loudly(tmp_path):
    empty = write_bag(tmp_path / 'empty', [], 'mcap')
    with pytest.raises(BagEmptyError, match='metadata counts 0'):
        _read_all(empty)
    (tmp_path / 'zero.mcap').write_bytes(b'')
    with pytest.raises(BagReadError, match='empty'):
        _read_all(tmp_path / 'zero.mcap')
    # metadata says 20 messages but the store holds none
    bag = write_bag(tmp_path / 'b', RUN, 'sqlite3')
    import sqlite3
    con = sqlite3.connect(next(bag.glob('*.db3')))
    con.execute('DELETE FROM messages')
    con.commit()
    con.close()
    with pytest.raises(BagEmptyError, match='metadata counts 20'):
        _read_all(bag)


def test_bad_paths_versions_topics_and_types(tmp_path):
    with pytest.raises(BagReadError, match='does not exist'):
        BagReader(tmp_path / 'nope')
    (tmp_path / 'x.bag').write_bytes(b'ROSBAG')
    with pytest.raises(BagReadError, match='unknown storage file type'):
        BagReader(tmp_path / 'x.bag')
    with pytest.raises(BagReadError, match='not a rosbag2 bag'):
        BagReader(tmp_path)
    bag = write_bag(tmp_path / 'b', RUN, 'mcap')
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('version: 9', 'version: 3'))
    with pytest.raises(BagVersionError, match='version 3 is not supported'):
        BagReader(bag)
    meta.write_text(meta.read_text().replace('version: 3', 'version: 9'))
    with BagReader(bag) as reader:
        with pytest.raises(BagTopicError, match=r'scan not in the bag \(it has: /odom, /cmd'):
            list(reader.messages(['odom', 'scan']))
        with pytest.raises(BagTypeError, match='acme_msgs/msg/Thing'):
            reader.check_type('acme_msgs/msg/Thing', '/thing')


def test_writer_refuses_overwrite_unknown_types_and_keeps_data_on_error(tmp_path):
    target = tmp_path / 'w'
    with pytest.raises(RuntimeError):
        with BagWriter(target, 'mcap') as writer:
            writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist', [RELIABLE])
            writer.write('/cmd_vel', WALL_T0, twist_bytes(0.1))
            with pytest.raises(BagTypeError):
                writer.add_topic('/x', 'acme_msgs/msg/Thing', [RELIABLE])
            raise RuntimeError('crash mid-recording')
    assert [m[2] for m in _read_all(target)] == [twist_bytes(0.1)]
    with pytest.raises(BagWriteError, match='exists already'):
        BagWriter(target)


def test_playback_qos_follows_recorded_publishers():
    assert playback_qos([]).reliability == QosReliability.RELIABLE
    assert playback_qos([SENSOR_DATA]).reliability == QosReliability.BEST_EFFORT
    assert playback_qos([RELIABLE, SENSOR_DATA]).reliability == QosReliability.BEST_EFFORT
    latched = RELIABLE._replace(durability=QosDurability.TRANSIENT_LOCAL)
    assert playback_qos([latched]).durability == QosDurability.TRANSIENT_LOCAL
    assert playback_qos([latched, RELIABLE]).durability == QosDurability.VOLATILE
