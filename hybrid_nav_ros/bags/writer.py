"""Writing rosbag2 bags from serialized (CDR) bytes, as ``ros2 bag record`` on Jazzy does.

:class:`BagWriter` wraps rosbags' ``Writer`` (controller.md §8.9): metadata version 9, MCAP by
default or sqlite3, each topic with the offered QoS of its publishers and its message
definition and RIHS01 hash from the Jazzy typestore, so a reader needs no typestore. The
bytes are written untouched. :meth:`BagWriter.close` always finalises the bag (index,
footer, metadata.yaml), also after an error, so whatever was recorded stays readable;
rosbags' own ``__exit__`` would abort and lose it.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Sequence

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .errors import BagTypeError, BagWriteError

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
METADATA_VERSION = 9
WRITER_STORE = Stores.ROS2_JAZZY


def timestamped_bag_path(parent: str | Path, prefix: str = 'run', now: datetime | None = None
                         ) -> Path:
    """``parent/<prefix>_YYYYmmdd_HHMMSS`` (rosbag2's ``rosbag2_<date>`` naming, our prefix)."""
    stamp = (now or datetime.now()).strftime('%Y%m%d_%H%M%S')
    return Path(parent) / f'{prefix}_{stamp}'


class BagWriter:
    """A new bag at ``path`` (which must not exist) taking raw CDR messages per topic."""

    def __init__(self, path: str | Path, storage: str = 'mcap',
                 version: int = METADATA_VERSION) -> None:
        if storage not in STORAGES:
            raise BagWriteError(path, f'unknown storage {storage!r}; choose one of '
                                f'{sorted(STORAGES)}')
        self.path = Path(path)
        if self.path.exists():
            raise BagWriteError(self.path, 'exists already; a recording never overwrites')
        self.storage = storage
        self._writer = Writer(self.path, version=version, storage_plugin=STORAGES[storage])
        self._typestore = get_typestore(WRITER_STORE)
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self._open = False

    def open(self) -> 'BagWriter':
        """Create the directory and the storage file."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer.open()
        except Exception as exc:
            raise BagWriteError(self.path, f'cannot be created: {exc}') from exc
        self._open = True
        return self

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos]) -> None:
        """Register ``topic`` once with its type and the QoS profiles its publishers offer."""
        if topic in self._connections:
            known = self._connections[topic].msgtype
            if known != msgtype:
                raise BagWriteError(self.path, f'topic {topic} is recorded as {known}; '
                                    f'a second type {msgtype} is not supported')
            return
        if msgtype not in self._typestore.fielddefs:
            raise BagTypeError(self.path, f'type {msgtype} of topic {topic} is not a ROS 2 '
                               'Jazzy standard type; its definition cannot be written')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one message of a registered topic, byte for byte."""
        if not self._open:
            raise BagWriteError(self.path, 'is not open (or already closed)')
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.counts[topic] += 1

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
