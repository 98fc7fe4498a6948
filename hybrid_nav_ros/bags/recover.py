"""Reading an MCAP file chunk by chunk without its footer: integrity check and recovery.

A recorder that is killed leaves an MCAP without summary and footer, so an indexed reader
(rosbags) cannot open it; one that is damaged later has chunks whose CRC-32, compression
or records are broken. :func:`scan_mcap` reads the file front to back with the ``mcap``
package's ``StreamReader`` (no seeking, no footer needed), decodes each chunk on its own
and returns what every complete, intact chunk holds, plus one problem per chunk that is
not, and where the file stops being readable. :func:`recover_bag` writes those messages
into a new, closed bag (``hybrid-nav bag-recover``); :class:`..reader.BagReader` uses the
same path to read an unclosed recording through a temporary recovered copy.

What cannot be recovered: messages of a chunk that was still being filled when the
recorder died (at most ``flush_period_s`` of traffic, see :mod:`.writer`), of a damaged
chunk, and everything after a record whose length field is garbage (the stream cannot be
re-synchronised past it).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from yaml import YAMLError

from .errors import BagEmptyError, BagReadError
from .writer import BagWriter

MAGIC = b'\x89MCAP0\r\n'


@dataclass
class McapScan:
    """What a front-to-back read of one MCAP file found."""

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    chunks_ok: int = 0
    chunks_bad: int = 0
    complete: bool = False              # footer reached: the file was closed
    stopped_at: int | None = None       # byte offset where reading had to stop
    problems: list[str] = field(default_factory=list)

    def counts(self) -> dict[str, int]:
        """Readable messages per topic (channels without messages included, with 0)."""
        out = {c.topic: 0 for c in self.channels.values()}
        for m in self.messages:
            out[self.channels[m.channel_id].topic] += 1
        return out

    def summary(self) -> str:
        """One line: messages, chunks, and whether the end was reached."""
        end = ('closed (footer present)' if self.complete else
               f'not closed: no footer, readable up to byte {self.stopped_at}')
        return (f'{len(self.messages)} messages in {self.chunks_ok} intact chunk(s), '
                f'{self.chunks_bad} damaged; {end}')


def scan_mcap(path: str | Path, keep_messages: bool = True) -> McapScan:
    """Read ``path`` record by record; damaged chunks are skipped and reported.

    ``keep_messages=False`` counts and checks without holding the payloads.
    """
    scan = McapScan(Path(path))
    size = scan.path.stat().st_size
    with scan.path.open('rb') as stream:
        if stream.read(len(MAGIC)) != MAGIC:
            raise BagReadError(path, 'is not an MCAP file (bad magic)' if size else
                               'is empty (0 bytes): nothing was ever flushed to it')
        stream.seek(0)
        records = StreamReader(stream, emit_chunks=True, record_size_limit=size).records
        while True:
            offset = stream.tell()
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, ValueError, EOFError, OSError, MemoryError, struct.error) as exc:
                scan.stopped_at = offset
                if offset < size:
                    scan.problems.append(_stop_problem(stream, offset, size, exc))
                break
            _take(scan, record, offset, keep_messages)
    if not scan.complete and scan.stopped_at is None:
        scan.stopped_at = size
    _drop_orphans(scan)
    return scan


def _drop_orphans(scan: McapScan) -> None:
    """Messages whose channel was only defined in a damaged chunk cannot be attributed.

    Checked at the end: a closed file repeats its channels in the summary after the chunks.
    """
    orphans = [m for m in scan.messages if m.channel_id not in scan.channels]
    if orphans:
        scan.messages = [m for m in scan.messages if m.channel_id in scan.channels]
        ids = sorted({m.channel_id for m in orphans})
        scan.problems.append(f'{len(orphans)} message(s) of channel(s) {ids} are lost: their '
                             'channel was defined only in a damaged part of the file')


def _stop_problem(stream: BinaryIO, offset: int, size: int, exc: BaseException) -> str:
    """Why reading stopped at ``offset``: truncation (the record there, opcode byte and
    uint64 length, runs past the end of the file) or a record that does not parse."""
    stream.seek(offset)
    head = stream.read(9)
    cut = len(head) < 9 or offset + 9 + struct.unpack('<Q', head[1:])[0] > size
    what = (f'file ends inside a record at byte {offset} of {size} (truncated, or the '
            f'record\'s length is damaged): the last {size - offset} bytes are lost' if cut else
            f'unreadable record at byte {offset} of {size} ({type(exc).__name__}: {exc}); '
            f'the remaining {size - offset} bytes cannot be read')
    return f'MCAP {what}'


def _take(scan: McapScan, record: Any, offset: int, keep_messages: bool) -> None:
    """Account one top-level record (a chunk's inner records through :func:`_chunk`)."""
    if isinstance(record, Chunk):
        _chunk(scan, record, offset, keep_messages)
    elif isinstance(record, Schema):
        scan.schemas[record.id] = record
    elif isinstance(record, Channel):
        scan.channels[record.id] = record
    elif isinstance(record, Message):
        _message(scan, record, keep_messages)
    elif isinstance(record, Footer):
        scan.complete = True


def _chunk(scan: McapScan, chunk: Chunk, offset: int, keep_messages: bool) -> None:
    """Decode one chunk (CRC-32 checked when the writer stored one); all or nothing."""
    try:
        inner = breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:       # CRC, zstd/lz4, struct: any failure damages this chunk
        scan.chunks_bad += 1
        scan.problems.append(
            f'chunk at byte {offset} ({chunk.message_start_time}..{chunk.message_end_time} '
            f'ns) is damaged and skipped: {type(exc).__name__}: {exc}')
        return
    scan.chunks_ok += 1
    for rec in inner:
        if isinstance(rec, Schema):
            scan.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            scan.channels[rec.id] = rec
        elif isinstance(rec, Message):
            _message(scan, rec, keep_messages)


def _message(scan: McapScan, msg: Message, keep: bool) -> None:
    scan.messages.append(msg if keep else Message(msg.channel_id, msg.sequence, msg.log_time,
                                                  msg.publish_time, b''))


@dataclass(frozen=True)
class Recovery:
    """What ``hybrid-nav bag-recover`` did."""

    source: str
    output: str
    counts: dict[str, int]
    scan_summary: str
    problems: tuple[str, ...]
    metadata_counts: dict[str, int] | None     # the unclosed bag's last metadata.yaml

    @property
    def total(self) -> int:
        """Messages recovered."""
        return sum(self.counts.values())

    def text(self) -> str:
        """Human-readable report: recovered, and what was lost."""
        lines = [f'recovered {self.total} messages from {self.source} into {self.output}',
                 f'  source: {self.scan_summary}']
        for topic, n in self.counts.items():
            known = (self.metadata_counts or {}).get(topic)
            note = '' if known is None else f' (last metadata.yaml counted {known})'
            lines.append(f'  {topic}: {n}{note}')
        lines.extend(f'  lost: {p}' for p in self.problems)
        return '\n'.join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON of ``bag-recover --json``."""
        return {'source': self.source, 'output': self.output, 'recovered': self.total,
                'counts': self.counts, 'source_scan': self.scan_summary,
                'problems': list(self.problems), 'metadata_counts': self.metadata_counts}


def mcap_file(path: Path) -> Path:
    """The MCAP file of a bag given as a directory or as the file itself."""
    if path.is_file():
        return path
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagReadError(path, f'bag-recover needs exactly one .mcap file, found '
                           f'{len(files)}' + (' (sqlite3 bags are recovered by sqlite)'
                                              if list(path.glob('*.db3')) else ''))
    return files[0]


def recover_bag(source: str | Path, output: str | Path) -> Recovery:
    """Rebuild a closed MCAP bag at ``output`` from the readable chunks of ``source``."""
    source = Path(source)
    scan = scan_mcap(mcap_file(source))
    if not scan.messages:
        raise BagEmptyError(source, f'nothing to recover: {scan.summary()}'
                            + ''.join(f'; {p}' for p in scan.problems))
    counts = write_recovered(scan, output)
    return Recovery(str(source), str(output), counts, scan.summary(), tuple(scan.problems),
                    metadata_counts(source))


def write_recovered(scan: McapScan, output: str | Path) -> dict[str, int]:
    """Write the messages of ``scan`` as a new closed bag; returns the counts per topic.

    Each topic keeps the file's own message definition, QoS profiles and type hash.
    """
    typestore = _typestore(scan)
    with BagWriter(output, 'mcap', flush_period_s=None) as writer:
        for channel in scan.channels.values():
            schema = scan.schemas.get(channel.schema_id)
            if schema is None:
                continue
            rihs01 = channel.metadata.get('topic_type_hash') or _hash(typestore, schema.name)
            writer.add_topic(channel.topic, schema.name,
                             parse_qos(channel.metadata.get('offered_qos_profiles', '')),
                             definition=(schema.data.decode(), rihs01) if rihs01 else None)
        for msg in scan.messages:
            topic = scan.channels[msg.channel_id].topic
            if topic in writer.counts:
                writer.write(topic, msg.log_time, msg.data)
        return dict(writer.counts)


def metadata_counts(bag: Path) -> dict[str, int] | None:
    """Messages per topic in a bag directory's metadata.yaml (a recorder's last refresh)."""
    meta = bag / 'metadata.yaml'
    if not meta.is_file():
        return None
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        return {t['topic_metadata']['name']: int(t['message_count'])
                for t in info['topics_with_message_count']}
    except (OSError, YAMLError, KeyError, TypeError, ValueError):
        return None


def _typestore(scan: McapScan) -> Any:
    """A typestore with the file's own definitions (for RIHS01 hashes), Jazzy's otherwise."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for schema in scan.schemas.values():
        try:
            parse = get_types_from_msg if schema.encoding == 'ros2msg' else get_types_from_idl
            args = (schema.data.decode(), schema.name) if schema.encoding == 'ros2msg' else (
                schema.data.decode(),)
            store.register({k: v for k, v in parse(*args).items()
                            if k not in store.fielddefs})
        except Exception:        # an unparsable definition still recovers, with Jazzy's hash
            continue
    return store


def _hash(typestore: Any, msgtype: str) -> str:
    """RIHS01 of ``msgtype``, '' when its definition does not resolve."""
    try:
        return typestore.hash_rihs01(msgtype)
    except Exception:
        return ''
