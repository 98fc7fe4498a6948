"""Crash-safe MCAP bags: flushed chunks survive truncation, bag-recover rebuilds them, and
damaged chunks are reported (rather than "problems: none")."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hybrid_nav_ros.bags import BagReader, BagWriter
from hybrid_nav_ros.bags.qos import RELIABLE
from hybrid_nav_ros.bags.recover import recover_bag, scan_mcap
from hybrid_nav_ros.cli import main

from .factory import WALL_T0, twist_bytes

CHUNKS = 4
PER_CHUNK = 25


def _flushed_bag(path: Path) -> tuple[Path, list[int]]:
    """A closed MCAP bag of CHUNKS flushed chunks; returns it and each chunk's end offset."""
    ends = []
    with BagWriter(path, 'mcap', flush_period_s=None) as writer:
        writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist', [RELIABLE])
        writer.add_topic('/empty', 'geometry_msgs/msg/Twist', [RELIABLE])
        for k in range(CHUNKS):
            for i in range(PER_CHUNK):
                n = k * PER_CHUNK + i
                writer.write('/cmd_vel', WALL_T0 + n * 10_000_000, twist_bytes(0.001 * n))
            writer.flush()
            ends.append((path / f'{path.name}.mcap').stat().st_size)
    return path, ends


def _payloads(bag: Path) -> list[bytes]:
    with BagReader(bag) as reader:
        return [m.data for m in reader.messages(['/cmd_vel'])]


def test_truncated_mcap_recovers_every_complete_chunk(tmp_path):
    bag, ends = _flushed_bag(tmp_path / 'b')
    raw = (bag / 'b.mcap').read_bytes()
    expected = _payloads(bag)
    assert len(expected) == CHUNKS * PER_CHUNK
    cuts = [ends[0] + 5, (ends[1] + ends[2]) // 2, ends[2], len(raw) - 40]
    for cut in cuts:
        cut_bag = tmp_path / f'cut{cut}'
        shutil.copytree(bag, cut_bag)
        (cut_bag / 'b.mcap').write_bytes(raw[:cut])
        complete = sum(end <= cut for end in ends)
        # read directly (through a recovered copy), reported as not closed
        with BagReader(cut_bag) as reader:
            info = reader.info()
            assert any('no MCAP footer' in p and 'bag-recover' in p for p in info.problems)
            assert [m.data for m in reader.messages(['/cmd_vel'])] == \
                expected[:complete * PER_CHUNK]
        out = tmp_path / f'rec{cut}'
        recovery = recover_bag(cut_bag, out)
        assert recovery.counts == {'/cmd_vel': complete * PER_CHUNK, '/empty': 0}, cut
        assert _payloads(out) == expected[:complete * PER_CHUNK]
        with BagReader(out) as reader:
            assert reader.info().problems == ()
    assert main(['bag-recover', str(tmp_path / f'cut{cuts[1]}'), '-o',
                 str(tmp_path / 'cli'), '--json']) == 1


def test_flipped_byte_in_a_chunk_is_a_problem_and_recover_skips_that_chunk(tmp_path, capsys):
    bag, ends = _flushed_bag(tmp_path / 'b')
    store = bag / 'b.mcap'
    raw = bytearray(store.read_bytes())
    raw[(ends[0] + ends[1]) // 2] ^= 0x40                    # inside the second chunk
    store.write_bytes(bytes(raw))
    assert main(['bag-info', str(bag)]) == 1
    out = capsys.readouterr().out
    assert 'is damaged' in out and 'problems:  none' not in out
    assert main(['bag-recover', str(bag), '--json']) == 1
    report = json.loads(capsys.readouterr().out)
    assert report['recovered'] == (CHUNKS - 1) * PER_CHUNK
    assert report['output'] == str(tmp_path / 'b_recovered')
    assert len(report['problems']) == 1 and 'damaged' in report['problems'][0]


def test_garbage_scan_and_nothing_to_recover(tmp_path):
    bag, _ = _flushed_bag(tmp_path / 'b')
    store = bag / 'b.mcap'
    header_only = store.read_bytes()[:20]
    store.write_bytes(header_only)
    scan = scan_mcap(store)
    assert not scan.complete and not scan.messages
    with pytest.raises(Exception, match='nothing to recover'):
        recover_bag(bag, tmp_path / 'out')
    assert main(['bag-recover', str(bag), '-o', str(tmp_path / 'out')]) == 2


def test_writer_flushes_by_wall_time_and_keeps_metadata_current(tmp_path, monkeypatch):
    import hybrid_nav_ros.bags.writer as writer_mod
    now = [100.0]
    monkeypatch.setattr(writer_mod.time, 'monotonic', lambda: now[0])
    writer = BagWriter(tmp_path / 'w', 'mcap', flush_period_s=0.5).open()
    assert (tmp_path / 'w' / 'metadata.yaml').is_file()          # exists from the start
    writer.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist', [RELIABLE])
    for i in range(10):
        now[0] += 0.25
        writer.write('/cmd_vel', WALL_T0 + i, twist_bytes(i))
    # flushed every 0.5 s of wall time, the last at the 10th: a copy now (a SIGKILL) holds 10
    crashed = tmp_path / 'crashed'
    shutil.copytree(tmp_path / 'w', crashed)
    writer.write('/cmd_vel', WALL_T0 + 10, twist_bytes(10))      # not yet flushed
    shutil.copytree(tmp_path / 'w', tmp_path / 'crashed2')
    writer.close()
    assert len(_payloads(crashed)) == 10
    assert len(_payloads(tmp_path / 'crashed2')) == 10
    assert 'message_count: 10' in (crashed / 'metadata.yaml').read_text()
    assert len(_payloads(tmp_path / 'w')) == 11
