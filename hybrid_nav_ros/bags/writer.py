"""Writing rosbag2 bags from serialized (CDR) bytes, as ``ros2 bag record`` on Jazzy does.

:class:`BagWriter` wraps rosbags' ``Writer`` (controller.md §8.9): metadata version 9, MCAP by
default or sqlite3, each topic with the offered QoS of its publishers and its message
definition and RIHS01 hash from the Jazzy typestore, so a reader needs no typestore. The
bytes are written untouched. :meth:`BagWriter.close` always finalises the bag (index,
footer, metadata.yaml), also after an error, so whatever was recorded stays readable;
rosbags' own ``__exit__`` would abort and lose it.

Crash safety (a recorder killed with SIGKILL cannot close anything): MCAP storage goes
through the ``mcap`` package's writer (:class:`FlushableMcapStorage`, plugged into rosbags'
``Writer``), whose chunks carry CRC-32 checksums and which can end a chunk on demand.
:meth:`BagWriter.flush` writes the pending chunk to the file (sqlite3: commits) and
refreshes ``metadata.yaml``; :meth:`BagWriter.write` calls it once ``flush_period_s`` of wall
time has passed since the last one, and the recorder calls :meth:`BagWriter.flush_if_due`
from a wall-time timer for quiet periods. A killed recording therefore loses at most the
messages of the last ``flush_period_s`` (or of one chunk of :data:`CHUNK_SIZE` bytes, which
is written as soon as it is full); what was flushed is in the kernel's page cache, so only a
power loss (no fsync) could lose more. The file then lacks its footer and index:
:mod:`.recover` reads it chunk by chunk, and :class:`..reader.BagReader` does so on its own.
"""

from __future__ import annotations

import time
from datetime import datetime
from importlib.metadata import version as package_version
from pathlib import Path
from typing import Any, Sequence, cast

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v8, dump_qos_v9
from rosbags.typesys import Stores, get_typestore

from .errors import BagTypeError, BagWriteError

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
METADATA_VERSION = 9
WRITER_STORE = Stores.ROS2_JAZZY
#: MCAP chunk size [bytes] before a chunk is written anyway: rosbag2_storage_mcap's default.
CHUNK_SIZE = 786_432
#: Wall time [s] between flushes by default: the most a killed recording loses.
FLUSH_PERIOD_S = 0.5
LIBRARY = f'hybrid_nav_ros (mcap {package_version("mcap")}, rosbags {package_version("rosbags")})'


def timestamped_bag_path(parent: str | Path, prefix: str = 'run', now: datetime | None = None
                         ) -> Path:
    """``parent/<prefix>_YYYYmmdd_HHMMSS`` (rosbag2's ``rosbag2_<date>`` naming, our prefix)."""
    stamp = (now or datetime.now()).strftime('%Y%m%d_%H%M%S')
    return Path(parent) / f'{prefix}_{stamp}'


class FlushableMcapStorage:
    """rosbags' MCAP storage protocol on the ``mcap`` package's writer: CRC'd, flushable.

    Schemas and channels go into the chunk that holds their first messages (as rosbag2
    does), so every complete chunk is self-describing and a truncated file stays readable
    up to its last complete chunk. Channel metadata carries ``offered_qos_profiles`` and
    ``topic_type_hash`` like rosbag2_storage_mcap on Jazzy.
    """

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        _ = compression                    # chunks are always zstd-compressed
        self.path = path / f'{path.name}.mcap'
        self._file = self.path.open('xb')
        self._mcap = McapWriter(self._file, chunk_size=CHUNK_SIZE,
                                compression=CompressionType.ZSTD)
        self._mcap.start(profile='ros2', library=LIBRARY)
        self._file.flush()
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}

    def add_msgtype(self, connection: Connection) -> None:
        """Register the schema (message definition) of ``connection``'s type."""
        encoding = ('ros2msg' if connection.msgdef.format == MessageDefinitionFormat.MSG
                    else 'ros2idl')
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode())

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Register a channel for ``connection`` with its QoS text and type hash."""
        ext = cast(ConnectionExtRosbag2, connection.ext)
        self._channels[connection.id] = self._mcap.register_channel(
            connection.topic, ext.serialization_format, self._schemas[connection.msgtype],
            {'offered_qos_profiles': offered_qos_profiles,
             'topic_type_hash': connection.digest})

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Add one message (log time = publish time = ``timestamp``)."""
        self._mcap.add_message(self._channels[connection.id], timestamp, bytes(data),
                               timestamp)

    def flush(self) -> None:
        """End the pending chunk (if it has messages) and hand everything to the OS."""
        self._mcap.flush()

    def close(self, version: int, metadata: str) -> None:
        """Write the rosbag2 metadata record, summary, footer; close the file."""
        _ = version
        self._mcap.flush()
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        """Close without summary and footer (the complete chunks stay recoverable)."""
        self._file.close()


class _FlushableWriter(Writer):
    """rosbags' ``Writer`` with MCAP through :class:`FlushableMcapStorage`."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: FlushableMcapStorage}


class BagWriter:
    """A new bag at ``path`` (which must not exist) taking raw CDR messages per topic.

    ``flush_period_s``: wall time between automatic flushes (see the module docstring);
    None flushes only on :meth:`flush` and :meth:`close`.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap',
                 version: int = METADATA_VERSION,
                 flush_period_s: float | None = FLUSH_PERIOD_S) -> None:
        if storage not in STORAGES:
            raise BagWriteError(path, f'unknown storage {storage!r}; choose one of '
                                f'{sorted(STORAGES)}')
        self.path = Path(path)
        if self.path.exists():
            raise BagWriteError(self.path, 'exists already; a recording never overwrites')
        self.storage = storage
        self.flush_period_s = flush_period_s
        self._writer = _FlushableWriter(self.path, version=version,
                                        storage_plugin=STORAGES[storage])
        self._typestore = get_typestore(WRITER_STORE)
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self._open = False
        self._last_flush = time.monotonic()
        self._unflushed = 0

    def open(self) -> 'BagWriter':
        """Create the directory, the storage file and a first metadata.yaml."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer.open()
        except Exception as exc:
            raise BagWriteError(self.path, f'cannot be created: {exc}') from exc
        self._open = True
        self._write_metadata()
        return self

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos],
                  definition: tuple[str, str] | None = None) -> None:
        """Register ``topic`` once with its type and the QoS profiles its publishers offer.

        ``definition``: (message definition text, RIHS01 hash) to write instead of the
        Jazzy typestore's, e.g. a recovered bag's own.
        """
        if topic in self._connections:
            known = self._connections[topic].msgtype
            if known != msgtype:
                raise BagWriteError(self.path, f'topic {topic} is recorded as {known}; '
                                    f'a second type {msgtype} is not supported')
            return
        if definition is None and msgtype not in self._typestore.fielddefs:
            raise BagTypeError(self.path, f'type {msgtype} of topic {topic} is not a ROS 2 '
                               'Jazzy standard type; its definition cannot be written')
        msgdef, rihs01 = definition if definition is not None else (None, None)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, msgdef=msgdef, rihs01=rihs01,
            offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0
        self._write_metadata()

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one message of a registered topic, byte for byte; flush when due."""
        if not self._open:
            raise BagWriteError(self.path, 'is not open (or already closed)')
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.counts[topic] += 1
        self._unflushed += 1
        self.flush_if_due()

    def flush_if_due(self) -> bool:
        """:meth:`flush` if ``flush_period_s`` of wall time passed since the last flush."""
        if (self.flush_period_s is None or not self._unflushed
                or time.monotonic() - self._last_flush < self.flush_period_s):
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Write what is pending to the file (MCAP: end the chunk; sqlite3: commit) and
        refresh metadata.yaml, so a killed process leaves it readable up to here."""
        if not self._open:
            return
        storage = self._writer.storage
        if isinstance(storage, FlushableMcapStorage):
            storage.flush()
        else:
            getattr(storage, 'conn').commit()
        self._last_flush = time.monotonic()
        self._unflushed = 0
        self._write_metadata()

    def _write_metadata(self) -> None:
        """metadata.yaml as rosbags' ``Writer.close`` writes it, for what is flushed so far
        (atomically replaced, so a reader never sees half a file)."""
        w = self._writer
        count = sum(w.counts.values())
        start = w.min_timestamp if count else 0
        duration = max(0, w.max_timestamp - w.min_timestamp) if count else 0
        dump_qos = dump_qos_v9 if w.version >= 9 else dump_qos_v8
        name = cast(Any, w.storage).path.name
        info = {
            'version': w.version, 'storage_identifier': self.storage,
            'relative_file_paths': [name], 'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': c.topic, 'type': c.msgtype,
                    'serialization_format': cast(ConnectionExtRosbag2, c.ext).serialization_format,
                    'offered_qos_profiles': dump_qos(
                        cast(ConnectionExtRosbag2, c.ext).offered_qos_profiles),
                    'type_description_hash': c.digest},
                 'message_count': w.counts[c.id]} for c in w.connections],
            'compression_format': '', 'compression_mode': '',
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None, 'ros_distro': 'rosbags'}
        text = yaml.safe_dump({'rosbag2_bagfile_information': info}, default_flow_style=False,
                              sort_keys=False)
        tmp = w.metapath.with_suffix('.yaml.tmp')
        tmp.write_text(text, 'utf8')
        tmp.replace(w.metapath)

    def close(self) -> None:
        """Finalise the bag (idempotent); the bag is readable afterwards."""
        if not self._open:
            return
        self._open = False
        self._writer.close()

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()
