"""Writing rosbag2 bags (metadata version 9, as Jazzy) that survive a killed recorder.

Built on the storage plugins of the pure-Python ``rosbags`` library (pinned 0.11.9), with what rosbag2 does and
``rosbags.rosbag2.Writer`` does not: split files (``<bag>_0.mcap``, ``<bag>_1.mcap``, ...), ``ros_distro: jazzy``,
the type hash in the MCAP channel metadata, and a :meth:`BagWriter.flush` the recorder calls at least once a
second. A flush closes the pending MCAP chunk (chunk + message index records, written and flushed to the OS) or
commits the sqlite3 transaction, so a SIGKILL loses at most what arrived since the last flush; ``msbs bag
reindex`` then rebuilds the summary, footer and ``metadata.yaml``.
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from io import BytesIO, StringIO
from pathlib import Path
from typing import Any, Self

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import (
    Channel,
    McapWriter,
    PendingChunk,
    write_channel,
    write_record,
    write_string,
)
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from ruamel.yaml import YAML

from msbs_ros.bag.errors import BagError

__all__ = [
    'EXTENSIONS',
    'ROS_DISTRO',
    'STORAGES',
    'BagWriter',
    'FileRecord',
    'TopicRecord',
    'metadata_dict',
    'write_metadata',
    'yaml_dump',
]

VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGES = ('mcap', 'sqlite3')
EXTENSIONS = {'mcap': '.mcap', 'sqlite3': '.db3'}


def yaml_dump(data: Any) -> str:
    """YAML text with the keys in insertion order (rosbag2's field order)."""
    yaml = YAML(typ='safe', pure=True)
    yaml.default_flow_style = False
    yaml.sort_base_mapping_type_on_output = False
    yaml.width = 4096  # no folded lines (type hashes)
    stream = StringIO()
    yaml.dump(data, stream)
    return stream.getvalue()


class McapFile(McapWriter):
    """rosbags' MCAP storage writer with a file name of our choosing and the type hash in the channel metadata."""

    def __init__(self, path: Path, library: str) -> None:
        self.path = path
        self.bio = path.open('xb')
        self.bio.write(b'\x89MCAP\x30\r\n')
        rec = BytesIO()
        write_string(rec, 'ros2')
        write_string(rec, library)
        write_record(self.bio, 0x01, rec)
        self.schemas = []
        self.channels = []
        self.chunks = []
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        self.compression = ''
        self.compressor = lambda x: x
        self.message_start_time = 2**63 - 1
        self.message_end_time = 0
        self.channel_stats = {}

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        # rosbag2's mcap plugin stores offered_qos_profiles and topic_type_hash; rosbags only the first
        meta = BytesIO()
        write_string(meta, 'offered_qos_profiles')
        write_string(meta, offered_qos_profiles)
        write_string(meta, 'topic_type_hash')
        write_string(meta, connection.digest)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic, 'cdr', meta.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def flush(self) -> None:
        """Close the pending chunk if it holds messages and hand everything to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
        self.bio.flush()

    def size(self) -> int:
        return self.bio.tell() + self.chunk.bio.tell()


class _Sqlite3File(Sqlite3Writer):
    """rosbags' sqlite3 storage writer with our file name, ``ros_distro`` jazzy, and commits on flush."""

    def __init__(self, path: Path) -> None:
        import sqlite3

        if path.exists():
            raise BagError(path, 'exists already, not overwriting')
        self.path = path
        self.conn = sqlite3.connect(f'file:{path}', uri=True)
        self.conn.executescript(self.SQLITE_SCHEMA.replace("'rosbags'", f"'{ROS_DISTRO}'"))
        self.cursor = self.conn.cursor()
        self._bytes = path.stat().st_size

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        super().write(connection, timestamp, data)
        self._bytes += len(data) + 24  # row overhead, roughly

    def flush(self) -> None:
        self.conn.commit()

    def size(self) -> int:
        return self._bytes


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
        self.start = min(self.start, timestamp)
        self.end = max(self.end, timestamp)


def _duration(start: int, end: int, count: int) -> int:
    return max(0, end - start) if count else 0


def metadata_dict(storage: str, topics: Sequence[TopicRecord], files: Sequence[FileRecord],
                  custom_data: dict[str, str] | None = None) -> dict:
    """The ``metadata.yaml`` content in rosbag2 version 9 layout (field order of rosbag2_storage's yaml.hpp)."""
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
                                'offered_qos_profiles': dump_qos_v9(t.offered_qos_profiles),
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
    """Write ``<bag>/metadata.yaml`` atomically (temp file + rename)."""
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(yaml_dump(meta), 'utf8')
    tmp.replace(bag / 'metadata.yaml')


@dataclass
class _Conn:
    topic: TopicRecord
    connection: Connection


@dataclass
class BagWriter:
    """A rosbag2 bag being written: a folder with ``metadata.yaml`` and one or more storage files.

    Args:
        path: bag folder; must not exist (never overwritten).
        storage: ``'mcap'`` (Jazzy's default) or ``'sqlite3'``.
        max_duration_ns: start a new file when a file spans more than this (0: never), ns.
        max_size: start a new file when the current one exceeds this many bytes (0: never).
    """

    path: Path
    storage: str = 'mcap'
    max_duration_ns: int = 0
    max_size: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        if self.storage not in STORAGES:
            raise BagError(self.path, f'unknown storage {self.storage!r}; expected one of {", ".join(STORAGES)}')
        self._conns: list[_Conn] = []
        self._types: set[str] = set()
        self._files: list[FileRecord] = []
        self._file: McapFile | _Sqlite3File | None = None
        self._closed = False

    # -- lifecycle ----------------------------------------------------------------------------------------
    def open(self) -> BagWriter:
        try:
            self.path.mkdir(mode=0o755, parents=True)
        except FileExistsError:
            raise BagError(self.path, 'exists already, not overwriting') from None
        self._open_file()
        return self

    def _open_file(self) -> None:
        from importlib.metadata import version

        rel = f'{self.path.name}_{len(self._files)}{EXTENSIONS[self.storage]}'
        target = self.path / rel
        if self.storage == 'mcap':
            self._file = McapFile(target, f'msbs-bag; rosbags-{version("rosbags")}')
        else:
            self._file = _Sqlite3File(target)
        self._files.append(FileRecord(rel))
        self._types = set()
        for conn in self._conns:
            self._register(conn)

    def _register(self, conn: _Conn) -> None:
        assert self._file is not None
        if conn.connection.msgtype not in self._types:
            self._file.add_msgtype(conn.connection)
            self._types.add(conn.connection.msgtype)
        dumped = yaml_dump(dump_qos_v9(conn.topic.offered_qos_profiles)).strip() \
            if conn.topic.offered_qos_profiles else ''
        self._file.add_connection(conn.connection, dumped)

    def _close_file(self) -> None:
        assert self._file is not None
        meta = yaml_dump(self.metadata()['rosbag2_bagfile_information']).strip()
        self._file.close(VERSION, meta)
        self._file = None

    def close(self) -> None:
        """Close the storage file (MCAP summary and footer / sqlite3 commit) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        if self._file is not None:
            self._close_file()
        write_metadata(self.path, self.metadata())

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()  # even after an exception: what was recorded is kept, closed and indexed

    # -- content ------------------------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, msgdef: str, type_hash: str,
                  offered_qos_profiles: Sequence[Qos] = ()) -> int:
        """Register a topic; returns the handle :meth:`write` takes. ``msgdef`` is the ros2msg definition text."""
        fmt = MessageDefinitionFormat.IDL if msgdef.startswith('=' * 80 + '\nIDL: ') else MessageDefinitionFormat.MSG
        cid = len(self._conns) + 1
        connection = Connection(id=cid, topic=name, msgtype=msgtype, msgdef=MessageDefinition(fmt, msgdef),
                                digest=type_hash, msgcount=0,
                                ext=ConnectionExtRosbag2('cdr', list(offered_qos_profiles)), owner=self)
        conn = _Conn(TopicRecord(name, msgtype, type_hash, list(offered_qos_profiles)), connection)
        self._conns.append(conn)
        self._register(conn)
        return cid - 1

    def write(self, handle: int, timestamp: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message received at ``timestamp`` (ns), splitting files if due."""
        current = self._files[-1]
        if current.message_count and (
                (self.max_duration_ns and timestamp - current.start > self.max_duration_ns)
                or (self.max_size and self._file.size() > self.max_size)):
            self._close_file()
            self._open_file()
            current = self._files[-1]
        conn = self._conns[handle]
        self._file.write(conn.connection, timestamp, data)
        conn.topic.message_count += 1
        current.add(timestamp)

    def flush(self) -> None:
        """Make everything written so far survive a SIGKILL of this process."""
        if self._file is not None:
            self._file.flush()

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self._files)

    def metadata(self) -> dict:
        return metadata_dict(self.storage, [c.topic for c in self._conns], self._files, self.custom_data)

