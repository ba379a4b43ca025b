"""Writing rosbag2 bags (metadata version 9, as Jazzy) that survive a killed recorder and detect their damage.

MCAP files go through the public ``mcap`` writer (``mcap.writer.Writer``): ``ros2`` profile, ``ros2msg``
schemas, ``cdr`` channels with rosbag2's ``offered_qos_profiles`` and ``topic_type_hash`` metadata, chunk CRCs
on, chunk compression none/zstd/lz4 (rosbag2's ``--storage-preset-profile``), and the rosbag2 metadata record
(``rosbag2`` / ``serialized_metadata``) at close, as ``rosbag2_storage_mcap`` does. sqlite3 files are written
with the standard library in rosbag2's schema version 4. Both: split files (``<bag>_0.mcap``, ...),
``ros_distro: jazzy``, and a :meth:`BagWriter.flush` the recorder calls every 0.45 s: it closes the pending MCAP
chunk (chunk + message index records handed to the OS) or commits the sqlite3 transaction, so a SIGKILL loses
at most what arrived since; ``msbs bag reindex`` then rebuilds the summary, footer and ``metadata.yaml``.
"""
from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Any, BinaryIO, Self

from rosbags.interfaces import Qos
from ruamel.yaml import YAML

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.offered_qos import dump_qos

__all__ = [
    'COMPRESSIONS',
    'EXTENSIONS',
    'PRESETS',
    'ROS_DISTRO',
    'STORAGES',
    'BagWriter',
    'FileRecord',
    'McapFile',
    'TopicRecord',
    'metadata_dict',
    'write_metadata',
    'yaml_dump',
]

VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGES = ('mcap', 'sqlite3')
EXTENSIONS = {'mcap': '.mcap', 'sqlite3': '.db3'}
COMPRESSIONS = ('none', 'zstd', 'lz4')
#: rosbag2_storage_mcap's presets (``mcap_storage.cpp``, SetOptionsForPreset): (compression, chunk size bytes)
PRESETS = {'none': ('none', 768 * 1024), 'fastwrite': ('none', 768 * 1024), 'zstd_fast': ('zstd', 768 * 1024),
           'zstd_small': ('zstd', 4 * 1024 * 1024)}
#: the library string in each MCAP header
LIBRARY = 'msbs-bag (mcap-python)'
MSGDEF_IDL_PREFIX = '=' * 80 + '\nIDL: '


def yaml_dump(data: Any) -> str:
    """YAML text with the keys in insertion order (rosbag2's field order)."""
    yaml = YAML(typ='safe', pure=True)
    yaml.default_flow_style = False
    yaml.sort_base_mapping_type_on_output = False
    yaml.width = 4096  # no folded lines (type hashes)
    stream = StringIO()
    yaml.dump(data, stream)
    return stream.getvalue()


def qos_text(profiles: Sequence[Qos]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel / sqlite3 topic row ('' for none)."""
    return yaml_dump(dump_qos(profiles)).strip() if profiles else ''


class McapFile:
    """One MCAP file written through ``mcap.writer.Writer``.

    Args:
        path: file to create (never overwritten).
        compression: chunk compression, ``'none'``, ``'zstd'`` or ``'lz4'``.
        chunk_size: bytes of records after which a chunk is closed (besides every flush).
    """

    def __init__(self, path: Path, compression: str = 'none', chunk_size: int = 768 * 1024,
                 library: str = LIBRARY) -> None:
        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise BagError(path, f'unknown compression {compression!r}; expected one of {", ".join(COMPRESSIONS)}')
        self.path = path
        try:
            self._fh: BinaryIO = path.open('xb')
        except FileExistsError:
            raise BagError(path, 'exists already, not overwriting') from None
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType[compression.upper()],
                              enable_crcs=True)
        self._writer.start(profile='ros2', library=library)
        self._schemas: dict[str, int] = {}
        self._pending = 0  # bytes of messages not yet in a closed chunk (the writer keeps them in memory)
        self._tell = 0

    def add_channel(self, topic: str, msgtype: str, msgdef: str, type_hash: str, qos: str,
                    encoding: str = 'cdr') -> int:
        """Register a channel (and its schema once per type); returns the channel id."""
        if msgtype not in self._schemas:
            schema_encoding = 'ros2idl' if msgdef.startswith(MSGDEF_IDL_PREFIX) else 'ros2msg'
            self._schemas[msgtype] = self._writer.register_schema(msgtype, schema_encoding if msgdef else '',
                                                                  msgdef.encode())
        return self._writer.register_channel(topic, encoding, self._schemas[msgtype],
                                             {'offered_qos_profiles': qos, 'topic_type_hash': type_hash})

    def write(self, channel: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        self._writer.add_message(channel, log_time, data, publish_time, sequence)
        self._pending += len(data) + 31  # message record overhead

    def flush(self) -> None:
        """Close the pending chunk if it holds messages and hand everything to the OS."""
        self._writer.flush()
        self._pending = 0

    def size(self) -> int:
        """Bytes in the file plus those still in the open chunk (uncompressed), for splitting by size."""
        tell = self._fh.tell()
        if tell != self._tell:  # the writer closed a chunk by itself
            self._tell, self._pending = tell, 0
        return tell + self._pending

    def close(self, serialized_metadata: str) -> None:
        """rosbag2 metadata record, summary (schemas, channels, statistics, indexes), footer; file closed."""
        try:
            self._writer.add_metadata('rosbag2', {'serialized_metadata': serialized_metadata})
            self._writer.finish()
        finally:
            self._fh.close()

    def abandon(self) -> None:
        """Close the file as it is (after a write error: what reached the disk stays for ``reindex``)."""
        try:
            self._fh.close()
        except OSError:
            pass


SQLITE_SCHEMA = """
CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
  serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL, type_description_hash TEXT NOT NULL);
CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL, encoding TEXT NOT NULL,
  encoded_message_definition TEXT NOT NULL, type_description_hash TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL,
  data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
"""


class Sqlite3File:
    """One rosbag2 sqlite3 file (schema version 4, as ``rosbag2_storage_sqlite3`` on Jazzy)."""

    def __init__(self, path: Path) -> None:
        if path.exists():
            raise BagError(path, 'exists already, not overwriting')
        self.path = path
        self._conn = sqlite3.connect(f'file:{path}', uri=True)
        self._conn.executescript(SQLITE_SCHEMA)
        self._conn.execute('INSERT INTO schema VALUES (4, ?)', (ROS_DISTRO,))
        self._conn.commit()
        self._types: set[str] = set()
        self._ids = 0
        self._bytes = path.stat().st_size

    def add_channel(self, topic: str, msgtype: str, msgdef: str, type_hash: str, qos: str,
                    encoding: str = 'cdr') -> int:
        if msgtype not in self._types:
            self._conn.execute('INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition,'
                               ' type_description_hash) VALUES (?, ?, ?, ?)',
                               (msgtype, 'ros2idl' if msgdef.startswith(MSGDEF_IDL_PREFIX) else 'ros2msg', msgdef,
                                type_hash))
            self._types.add(msgtype)
        self._ids += 1
        self._conn.execute('INSERT INTO topics VALUES (?, ?, ?, ?, ?, ?)',
                           (self._ids, topic, msgtype, encoding, qos, type_hash))
        return self._ids

    def write(self, channel: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        self._conn.execute('INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)',
                           (channel, log_time, data))
        self._bytes += len(data) + 24  # row overhead, roughly

    def flush(self) -> None:
        self._conn.commit()

    def size(self) -> int:
        return self._bytes

    def close(self, serialized_metadata: str) -> None:
        try:
            self._conn.execute('INSERT INTO metadata (metadata_version, metadata) VALUES (?, ?)',
                               (VERSION, serialized_metadata))
            self._conn.commit()
        finally:
            self._conn.close()

    def abandon(self) -> None:
        try:
            self._conn.close()
        except sqlite3.Error:
            pass


@dataclass
class TopicRecord:
    """A topic of the bag: what metadata.yaml says about it."""

    name: str
    type: str
    type_description_hash: str
    offered_qos_profiles: list[Qos]
    serialization_format: str = 'cdr'
    message_count: int = 0


@dataclass
class FileRecord:
    """One storage file of the bag: relative path, first and last timestamp (ns), message count."""

    path: str
    start: int = 2**63 - 1
    end: int = 0
    message_count: int = 0

    def add(self, timestamp: int) -> None:
        self.message_count += 1
        if timestamp < self.start:
            self.start = timestamp
        if timestamp > self.end:
            self.end = timestamp


def _duration(start: int, end: int, count: int) -> int:
    return max(0, end - start) if count else 0


def metadata_dict(storage: str, topics: Sequence[TopicRecord], files: Sequence[FileRecord],
                  custom_data: dict[str, str] | None = None) -> dict:
    """The ``metadata.yaml`` content in rosbag2 version 9 layout (field order of rosbag2_storage's yaml.hpp).

    ``compression_format`` stays '' for chunk compression, as with rosbag2's MCAP storage presets (the bag
    is not compressed file- or message-wise; the storage compresses its chunks).
    """
    count = sum(f.message_count for f in files)
    start = min((f.start for f in files if f.message_count), default=0)
    end = max((f.end for f in files if f.message_count), default=0)
    return {'rosbag2_bagfile_information': {
        'version': VERSION,
        'storage_identifier': storage,
        'duration': {'nanoseconds': _duration(start, end, count)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': t.serialization_format,
                                'offered_qos_profiles': dump_qos(t.offered_qos_profiles),
                                'type_description_hash': t.type_description_hash},
             'message_count': t.message_count} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [{'path': f.path,
                   'starting_time': {'nanoseconds_since_epoch': f.start if f.message_count else 0},
                   'duration': {'nanoseconds': _duration(f.start, f.end, f.message_count)},
                   'message_count': f.message_count} for f in files],
        'custom_data': custom_data or None,
        'ros_distro': ROS_DISTRO,
    }}


def write_metadata(bag: Path, meta: dict) -> None:
    """Write ``<bag>/metadata.yaml`` atomically (temp file + rename; the temp file never outlives an error)."""
    tmp = bag / '.metadata.yaml.tmp'
    try:
        tmp.write_text(yaml_dump(meta), 'utf8')
        tmp.replace(bag / 'metadata.yaml')
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@dataclass
class _Topic:
    record: TopicRecord
    msgdef: str
    channel: int = 0  #: channel id in the current file


@dataclass
class BagWriter:
    """A rosbag2 bag being written: a folder with ``metadata.yaml`` and one or more storage files.

    Args:
        path: bag folder; must not exist (never overwritten).
        storage: ``'mcap'`` (Jazzy's default) or ``'sqlite3'``.
        max_duration_ns: start a new file when a file spans more than this (0: never), ns.
        max_size: start a new file when the current one exceeds this many bytes (0: never).
        compression: MCAP chunk compression, ``'none'``, ``'zstd'`` or ``'lz4'``.
        chunk_size: MCAP chunk size, bytes (a chunk is also closed at every flush).
    """

    path: Path
    storage: str = 'mcap'
    max_duration_ns: int = 0
    max_size: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)
    compression: str = 'none'
    chunk_size: int = 768 * 1024

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        if self.storage not in STORAGES:
            raise BagError(self.path, f'unknown storage {self.storage!r}; expected one of {", ".join(STORAGES)}')
        if self.compression not in COMPRESSIONS:
            raise BagError(self.path, f'unknown compression {self.compression!r}; expected one of '
                                      f'{", ".join(COMPRESSIONS)}')
        if self.storage == 'sqlite3' and self.compression != 'none':
            raise BagError(self.path, 'sqlite3 storage has no chunk compression; use --storage mcap')
        self._topics: list[_Topic] = []
        self._files: list[FileRecord] = []
        self._file: McapFile | Sqlite3File | None = None
        self._closed = False

    # -- lifecycle ----------------------------------------------------------------------------------------
    def open(self) -> BagWriter:
        try:
            self.path.mkdir(mode=0o755, parents=True)
        except FileExistsError:
            raise BagError(self.path, 'exists already, not overwriting') from None
        except OSError as exc:
            raise BagError(self.path, f'cannot create: {exc.strerror}') from None
        self._open_file()
        return self

    def _open_file(self) -> None:
        rel = f'{self.path.name}_{len(self._files)}{EXTENSIONS[self.storage]}'
        target = self.path / rel
        self._file = (McapFile(target, self.compression, self.chunk_size) if self.storage == 'mcap'
                      else Sqlite3File(target))
        self._files.append(FileRecord(rel))
        for topic in self._topics:
            self._register(topic)

    def _register(self, topic: _Topic) -> None:
        t = topic.record
        topic.channel = self._file.add_channel(t.name, t.type, topic.msgdef, t.type_description_hash,
                                               qos_text(t.offered_qos_profiles), t.serialization_format)

    def _close_file(self) -> None:
        meta = yaml_dump(self.metadata()['rosbag2_bagfile_information']).strip()
        file, self._file = self._file, None
        file.close(meta)

    def close(self) -> None:
        """Close the storage file (MCAP summary and footer / sqlite3 commit) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        if self._file is not None:
            self._close_file()
        write_metadata(self.path, self.metadata())

    def abandon(self) -> None:
        """Stop writing after a failed write (full disk): the file stays as it reached the disk, no metadata.yaml
        (``msbs bag reindex`` recovers what was flushed)."""
        self._closed = True
        if self._file is not None:
            self._file.abandon()
            self._file = None

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()  # even after an exception: what was recorded is kept, closed and indexed

    # -- content ------------------------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, msgdef: str, type_hash: str,
                  offered_qos_profiles: Sequence[Qos] = ()) -> int:
        """Register a topic; returns the handle :meth:`write` takes. ``msgdef`` is the ros2msg definition text."""
        topic = _Topic(TopicRecord(name, msgtype, type_hash, list(offered_qos_profiles)), msgdef)
        self._topics.append(topic)
        self._register(topic)
        return len(self._topics) - 1

    def write(self, handle: int, timestamp: int, data: bytes | memoryview, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message received at ``timestamp`` (ns; MCAP log time), published at
        ``publish_time`` (ns; MCAP publish time, default ``timestamp``), splitting files if due."""
        current = self._files[-1]
        if current.message_count and (
                (self.max_duration_ns and timestamp - current.start > self.max_duration_ns)
                or (self.max_size and self._file.size() > self.max_size)):
            self._close_file()
            self._open_file()
            current = self._files[-1]
        topic = self._topics[handle]
        self._file.write(topic.channel, timestamp, data, timestamp if publish_time is None else publish_time,
                         sequence)
        topic.record.message_count += 1
        current.add(timestamp)

    def split(self) -> None:
        """Close the current file and continue in a new one (rosbag2's ``~/split_bagfile``)."""
        if self._file is not None and self._files[-1].message_count:
            self._close_file()
            self._open_file()

    def flush(self) -> None:
        """Make everything written so far survive a SIGKILL of this process."""
        if self._file is not None:
            self._file.flush()

    @property
    def current_file(self) -> Path:
        return self.path / self._files[-1].path

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self._files)

    def metadata(self) -> dict:
        return metadata_dict(self.storage, [t.record for t in self._topics], self._files, self.custom_data)
