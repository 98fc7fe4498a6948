"""Read-only access to rosbag2 bags of every layout the package meets, with loud failures.

Accepted layouts (all through rosbags' ``Reader``, which opens sqlite3 ``immutable`` and
read-only and MCAP files ``'rb'``, so nothing in a source bag is ever modified):

* a bag directory with ``metadata.yaml`` (versions 4-9, Humble to Jazzy and later; rosbag2's
  own history is in rosbags' ``DirectoryReader`` docstring), sqlite3 or MCAP storage;
* a bare ``.mcap`` or ``.db3`` storage file (MCAP carries its own channels, schemas and QoS);
* a directory whose ``metadata.yaml`` is missing but that holds exactly one storage file
  (copied without it, or a recording that was never closed): read as a bare file, and
  reported as a problem with the right hint;
* an MCAP file without footer (a recorder that was killed), in a directory or bare: read
  chunk by chunk (:mod:`.recover`) into a temporary recovered copy, which is read instead
  and removed on :meth:`BagReader.close`; reported as a problem naming ``bag-recover``.

:meth:`BagReader.info` also reads an MCAP file front to back and reports every chunk whose
CRC-32, compression or records are damaged (rosbags' index reader would only fail once
iteration reaches it).

Every failure of the storage layer (missing, truncated, corrupted, unsupported) is raised as
one of the :mod:`.errors` classes with the bag path and the reason; a requested topic that is
absent raises :class:`BagTopicError`; iterating a bag that yields no message, or none while
the metadata counts some, raises :class:`BagEmptyError`.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

from rosbags.interfaces import Connection, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
import yaml

from .errors import (BagEmptyError, BagError, BagReadError, BagTopicError, BagTypeError,
                     BagVersionError)
from .qos import describe_qos
from .recover import McapScan, metadata_counts, scan_mcap, write_recovered

#: metadata.yaml versions this package reads: 4 (Foxy/Galactic, QoS as a YAML string) to 9.
SUPPORTED_VERSIONS = range(4, 10)
STORAGE_SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}
#: Message definitions of types a bag does not define itself (Humble sqlite3 bags have none).
FALLBACK_STORE = Stores.ROS2_JAZZY
_IDL_SEPARATOR = '=' * 80 + '\n'


@dataclass(frozen=True)
class TopicSummary:
    """One topic as the bag describes it."""

    name: str
    msgtype: str
    count: int
    offered_qos: tuple[Qos, ...]
    has_definition: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly view (QoS as short text)."""
        return {'name': self.name, 'type': self.msgtype, 'count': self.count,
                'qos': [describe_qos(q) for q in self.offered_qos],
                'definition_in_bag': self.has_definition}


@dataclass(frozen=True)
class BagInfo:
    """What ``hybrid-nav bag-info`` prints: layout, storage, version, topics and problems."""

    path: str
    layout: str                     # 'directory' or 'bare file'
    storage: str                    # 'mcap' or 'sqlite3'
    metadata_version: int | None    # None for a bare storage file
    ros_distro: str | None
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...]
    problems: tuple[str, ...] = field(default=())

    @property
    def duration_s(self) -> float:
        """Time between the first and the last message [s]."""
        return self.duration_ns / 1e9

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly view."""
        out = asdict(self)
        out['topics'] = [t.as_dict() for t in self.topics]
        out['duration_s'] = self.duration_s
        out['problems'] = list(self.problems)
        return out

    def text(self) -> str:
        """Human-readable report, one topic per line."""
        version = ('none (bare file)' if self.metadata_version is None
                   else str(self.metadata_version))
        lines = [f'bag:       {self.path}',
                 f'layout:    {self.layout}, storage {self.storage}, metadata version {version}'
                 f', ros_distro {self.ros_distro or "unknown"}',
                 f'messages:  {self.message_count} in {self.duration_s:.3f} s']
        width = max([len(t.name) for t in self.topics] + [5])
        for t in self.topics:
            qos = ', '.join(describe_qos(q) for q in t.offered_qos) or 'no QoS recorded'
            definition = '' if t.has_definition else '  (no definition in bag)'
            lines.append(f'  {t.name:<{width}}  {t.msgtype:<30} {t.count:>7}  {qos}{definition}')
        lines.append('problems:  ' + ('none' if not self.problems else ''))
        lines.extend(f'  - {p}' for p in self.problems)
        return '\n'.join(lines)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, log (receive) time and the untouched CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


class BagReader:
    """A bag opened read-only; use as a context manager.

    ``BagReader(path)`` only resolves the layout; :meth:`open` (or ``with``) reads metadata
    and indexes. Deserialisation uses the bag's own message definitions, falling back to the
    ROS 2 Jazzy typestore for types the bag does not define.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._problems: list[str] = []
        self._storage_path, self._layout, self._version = self._resolve(self.path)
        self._reader: Reader | None = None
        self._typestore: Typestore | None = None
        self._recovered_dir: Path | None = None
        self._scan: McapScan | None = None

    # -- opening ------------------------------------------------------------------------
    def _resolve(self, path: Path) -> tuple[Path, str, int | None]:
        """Which file or directory to hand to rosbags, the layout and the metadata version."""
        if path.name == 'metadata.yaml' and path.is_file():
            path = path.parent
        if not path.exists():
            raise BagReadError(path, 'does not exist')
        if path.is_file():
            if path.suffix not in STORAGE_SUFFIXES:
                raise BagReadError(path, f'unknown storage file type {path.suffix!r}; expected '
                                   'a bag directory, a .mcap or a .db3 file')
            return path, 'bare file', None
        meta = path / 'metadata.yaml'
        if meta.is_file():
            return path, 'directory', _metadata_version(path, meta)
        files = sorted(p for p in path.iterdir() if p.suffix in STORAGE_SUFFIXES)
        if len(files) != 1:
            found = ', '.join(p.name for p in files) or 'no .mcap or .db3 file'
            raise BagReadError(path, f'not a rosbag2 bag: no metadata.yaml, and {found}')
        self._problems.append(f'metadata.yaml is missing: {files[0].name} is read on its own'
                              + (' (an MCAP file carries its topics, types and QoS); '
                                 f'hybrid-nav bag-recover {path} writes a complete bag '
                                 'directory with metadata.yaml'
                                 if files[0].suffix == '.mcap' else
                                 ' (a sqlite3 store without metadata has no QoS or '
                                 'ros_distro)'))
        return files[0], 'bare file', None

    def open(self) -> 'BagReader':
        """Read metadata and indexes; raises :class:`BagReadError` if the bag is unusable.

        An MCAP file without footer is read through a recovered copy (module docstring).
        """
        try:
            reader = Reader(self._storage_path)
            reader.open()
        except Exception as exc:     # rosbags/apsw/OS errors alike: one clear message
            error = BagReadError(self.path, f'cannot be opened: {_reason(exc)}')
            reader = self._open_recovered(error)
            if reader is None:
                raise error from exc
        self._reader = reader
        self._check_counts()
        return self

    def _mcap_file(self) -> Path | None:
        """The bag's single MCAP file, None for sqlite3 (or several storage files)."""
        if self._storage_path.is_file():
            return self._storage_path if self._storage_path.suffix == '.mcap' else None
        files = sorted(self._storage_path.glob('*.mcap'))
        return files[0] if len(files) == 1 else None

    def _open_recovered(self, error: BagReadError) -> Reader | None:
        """A reader on a recovered copy of a footer-less MCAP; None if that does not apply."""
        mcap = self._mcap_file()
        if mcap is None:
            return None
        try:
            scan = scan_mcap(mcap)
        except BagReadError:
            return None
        if scan.complete:
            return None
        if not scan.messages:
            raise BagReadError(self.path, f'{error.problem}; the recording was not closed and '
                               f'holds no readable message: {scan.summary()}'
                               + ''.join(f'; {p}' for p in scan.problems))
        self._recovered_dir = Path(tempfile.mkdtemp(prefix='hybrid_nav_recovered_'))
        copy = self._recovered_dir / 'bag'
        counts = write_recovered(scan, copy)
        known = metadata_counts(self._storage_path if self._storage_path.is_dir()
                                else self.path)
        lost = ('' if known is None else
                f'; its last metadata.yaml counted {sum(known.values())}')
        self._problems.append(
            f'recording was not closed: {mcap.name} has no MCAP footer; read through a '
            f'recovered copy of {sum(counts.values())} messages ({scan.summary()}{lost}); '
            f'hybrid-nav bag-recover {self.path} writes it as a closed bag')
        self._problems.extend(scan.problems)
        self._scan = scan
        reader = Reader(copy)
        reader.open()
        return reader

    def close(self) -> None:
        """Close the storage files and remove a recovered copy (idempotent)."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()
        recovered, self._recovered_dir = self._recovered_dir, None
        if recovered is not None:
            shutil.rmtree(recovered, ignore_errors=True)

    def __enter__(self) -> 'BagReader':
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def _open_reader(self) -> Reader:
        if self._reader is None:
            raise BagReadError(self.path, 'is not open (use "with BagReader(path) as bag")')
        return self._reader

    # -- description ----------------------------------------------------------------------
    @property
    def storage(self) -> str:
        """'mcap' or 'sqlite3'."""
        suffix = self._storage_path.suffix
        if suffix in STORAGE_SUFFIXES:
            return STORAGE_SUFFIXES[suffix]
        return _metadata(self._storage_path / 'metadata.yaml').get('storage_identifier', '?')

    def topics(self) -> list[TopicSummary]:
        """Every topic in the bag, in the bag's order, with metadata counts and QoS."""
        out: dict[str, TopicSummary] = {}
        for conn in self._open_reader.connections:
            previous = out.get(conn.topic)
            qos = tuple(getattr(conn.ext, 'offered_qos_profiles', ()))
            has_def = conn.msgdef.format != MessageDefinitionFormat.NONE
            if previous is None:
                out[conn.topic] = TopicSummary(conn.topic, conn.msgtype, conn.msgcount, qos,
                                               has_def)
            else:
                out[conn.topic] = TopicSummary(
                    conn.topic, previous.msgtype, previous.count + conn.msgcount,
                    previous.offered_qos + qos, previous.has_definition and has_def)
        return list(out.values())

    def info(self, verify: bool = True) -> BagInfo:
        """Everything ``bag-info`` reports, problems included (types that do not resolve).

        ``verify``: also read an MCAP file front to back and report damaged chunks (a full
        pass over the file). A topic without messages is listed with count 0, no problem.
        """
        reader = self._open_reader
        problems = list(self._problems)
        for topic in self.topics():
            try:
                self.check_type(topic.msgtype, topic.name)
            except BagTypeError as err:
                problems.append(err.problem)
        if verify:
            problems.extend(self._integrity_problems())
        count = reader.message_count
        return BagInfo(
            path=str(self.path), layout=self._layout, storage=self.storage,
            metadata_version=self._version, ros_distro=reader.ros_distro,
            start_ns=reader.start_time if count else 0,
            duration_ns=max(reader.duration - 1, 0) if count else 0,
            message_count=count, topics=tuple(self.topics()), problems=tuple(problems))

    def _integrity_problems(self) -> list[str]:
        """Damaged chunks of a closed MCAP file (a recovered one was scanned already)."""
        mcap = self._mcap_file()
        if mcap is None or self._scan is not None:
            return []
        try:
            self._scan = scan_mcap(mcap, keep_messages=False)
        except BagReadError as err:
            return [err.problem]
        return list(self._scan.problems)

    @property
    def problems(self) -> list[str]:
        """Problems found so far (missing metadata, count mismatches)."""
        return list(self._problems)

    def _check_counts(self) -> None:
        """Metadata total vs per-topic counts: a mismatch hints at a hand-edited bag."""
        reader = self._open_reader
        per_topic = sum(c.msgcount for c in reader.connections)
        if per_topic != reader.message_count:
            self._problems.append(f'metadata counts {reader.message_count} messages in total '
                                  f'but {per_topic} over its topics')

    # -- selection and iteration -------------------------------------------------------------
    def select(self, topics: Sequence[str] | None = None) -> list[TopicSummary]:
        """The summaries of ``topics`` (all when None or empty); absent ones raise.

        Names are compared with and without the leading slash (``odom`` == ``/odom``).
        """
        available = self.topics()
        if not topics:
            return available
        by_name = {t.name.lstrip('/'): t for t in available}
        missing = [t for t in topics if t.lstrip('/') not in by_name]
        if missing:
            have = ', '.join(t.name for t in available) or 'none'
            raise BagTopicError(self.path, f'requested topic(s) {", ".join(missing)} not in '
                                f'the bag (it has: {have})')
        return [by_name[t.lstrip('/')] for t in topics]

    def messages(self, topics: Sequence[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` in log-time order, as the recorder received them.

        Raises :class:`BagReadError` when the storage breaks mid-way and
        :class:`BagEmptyError` when the whole iteration yields nothing.
        """
        selected = self.select(topics)
        names = {t.name for t in selected}
        conns = [c for c in self._open_reader.connections if c.topic in names]
        expected = sum(t.count for t in selected)
        yielded = 0
        try:
            for conn, t_ns, raw in self._open_reader.messages(conns, start_ns, stop_ns):
                yielded += 1
                yield BagMessage(conn.topic, conn.msgtype, t_ns, bytes(raw))
        except BagError:
            raise
        except Exception as exc:
            raise BagReadError(self.path, f'read failed after {yielded} message(s): '
                               f'{_reason(exc)} (hybrid-nav bag-info lists damaged chunks; '
                               'hybrid-nav bag-recover copies the intact ones)') from exc
        if yielded == 0:
            window = '' if start_ns is None and stop_ns is None else ' in the requested window'
            raise BagEmptyError(self.path, f'yielded no message{window} from '
                                f'{", ".join(sorted(names)) or "any topic"} although the '
                                f'metadata counts {expected}'
                                + (' (do metadata.yaml and the storage file disagree on '
                                   'topics or QoS?)' if expected else ''))

    # -- types ---------------------------------------------------------------------------------
    @property
    def typestore(self) -> Typestore:
        """Types defined in the bag, plus the Jazzy standard types it does not define."""
        if self._typestore is None:
            self._typestore = _typestore_for(self._open_reader.connections)
        return self._typestore

    def check_type(self, msgtype: str, topic: str = '') -> None:
        """Raise :class:`BagTypeError` if ``msgtype`` has no definition anywhere."""
        if msgtype not in self.typestore.fielddefs:
            where = f' of topic {topic}' if topic else ''
            raise BagTypeError(self.path, f'type {msgtype}{where} is neither defined in the '
                               f'bag nor a ROS 2 Jazzy standard type')

    def deserialize(self, message: BagMessage) -> Any:
        """The rosbags dataclass of ``message`` (numpy arrays for sequences)."""
        self.check_type(message.msgtype, message.topic)
        try:
            return self.typestore.deserialize_cdr(message.data, message.msgtype)
        except Exception as exc:
            raise BagReadError(self.path, f'message on {message.topic} at '
                               f'{message.log_time_ns} ns does not decode as '
                               f'{message.msgtype}: {_reason(exc)}') from exc


def header_stamp_ns(msg: Any) -> int | None:
    """``header.stamp`` of a deserialised message in ns, None if it has no header."""
    header = getattr(msg, 'header', None)
    stamp = getattr(header, 'stamp', None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _typestore_for(connections: Sequence[Connection]) -> Typestore:
    """A typestore with the bag's definitions first, Jazzy's for everything else."""
    store = get_typestore(Stores.EMPTY)
    typs: dict[str, Any] = {}
    for conn in connections:
        if conn.msgdef.format == MessageDefinitionFormat.MSG:
            typs.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        elif conn.msgdef.format == MessageDefinitionFormat.IDL:
            for idl in _idl_documents(conn.msgdef.data):
                typs.update(get_types_from_idl(idl))
    if typs:
        store.register(typs)
    fallback = get_typestore(FALLBACK_STORE).fielddefs
    store.register({k: v for k, v in fallback.items() if k not in store.fielddefs})
    return store


def _idl_documents(text: str) -> list[str]:
    """The IDL files of a definition: several, each after an ``IDL: name`` header, or one."""
    if not text.startswith(_IDL_SEPARATOR + 'IDL: '):
        return [text]
    return [part.split('\n', 1)[1] for part in text.split(_IDL_SEPARATOR)[1:]]


def _metadata(meta: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a metadata.yaml."""
    try:
        doc = yaml.safe_load(meta.read_text())
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BagReadError(meta.parent, f'metadata.yaml is unreadable: {_reason(exc)}') from exc
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagReadError(meta.parent, 'metadata.yaml has no rosbag2_bagfile_information')
    return info


def _metadata_version(path: Path, meta: Path) -> int:
    """The metadata version, checked against :data:`SUPPORTED_VERSIONS`."""
    version = _metadata(meta).get('version')
    if not isinstance(version, int) or version not in SUPPORTED_VERSIONS:
        raise BagVersionError(path, f'metadata version {version!r} is not supported (this '
                              f'package reads versions {SUPPORTED_VERSIONS.start}-'
                              f'{SUPPORTED_VERSIONS.stop - 1})')
    return version


def _reason(exc: BaseException) -> str:
    """Exception text without rosbags' trailing noise, with its class for context."""
    text = str(exc).strip() or repr(exc)
    return f'{type(exc).__name__}: {text}'
