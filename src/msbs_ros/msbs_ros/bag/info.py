"""``msbs bag info``: what ``ros2 bag info`` (Jazzy) prints, from ``metadata.yaml`` or from a bare ``.mcap`` file.

A bag folder is described by its ``metadata.yaml``; each listed storage file gets O(1) checks (exists; MCAP head
and tail magic; sqlite3 header, page count and hot journal) and then a streaming damage check (every MCAP chunk's
CRC, sqlite3's quick_check; :mod:`msbs_ros.bag.reader`), so a truncated, unfinished or damaged bag is reported
instead of described. A bare ``.mcap`` file is described from its own summary (channels, statistics) and the
rosbag2 metadata record inside it. No message type needs to be known: counting needs no decoding. Service event
topics (``<service>/_service_event``, ``pkg/srv/Name_Event``) are listed as services, as Jazzy does
(``rosbag2_py/format_bag_metadata.cpp``). Nothing is ever written: files are opened read-only.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from msbs_ros.bag.errors import BagError

__all__ = ['BagInfo', 'check_storage_file', 'format_info', 'is_service_event', 'known_type', 'read_bag_info',
           'read_metadata']

MCAP_MAGIC = b'\x89MCAP0\r\n'
SERVICE_EVENT_SUFFIX = '/_service_event'
METADATA_LIMIT = 16 * 2**20  #: bytes of metadata.yaml read at most
SQLITE_MAGIC = b'SQLite format 3\x00'
_REINDEX = 'run `msbs bag reindex` to recover it'


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    serialization_format: str
    offered_qos_profiles: Any
    type_description_hash: str


@dataclass
class BagInfo:
    """The facts ``ros2 bag info`` prints. Times in ns since the epoch, sizes in bytes."""

    path: Path
    files: list[str]
    bag_size: int
    storage: str
    ros_distro: str
    duration: int
    start: int
    message_count: int
    topics: list[TopicInfo]
    version: int
    damages: list = field(default_factory=list)  #: Damage records (only with allow_damaged)
    reindex_lost: str = ''  #: what a reindex recorded as not recovered ('' if none)

    @property
    def storage_files(self) -> list[Path]:
        return [self.path / f for f in self.files] if self.path.is_dir() else [self.path]

    @property
    def end(self) -> int:
        return self.start + self.duration


def _get(meta: dict, file: Path, *keys: str) -> Any:
    node: Any = meta
    for i, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            raise BagError(file, f'missing key {".".join(keys[:i + 1])}; expected a rosbag2 metadata file')
        node = node[key]
    return node


#: deepest nesting accepted in metadata.yaml (rosbag2 writes about 6 levels); checked on the event stream, so a
#: deeply nested file is refused at once instead of after the recursive loader's long way to a RecursionError
METADATA_DEPTH = 64


def _check_events(file: Path, events) -> None:
    """Anchors (alias bombs) and nesting depth, on the parser's event stream; BagError naming ``file``."""
    from ruamel.yaml.events import CollectionEndEvent, CollectionStartEvent

    depth = 0
    for event in events:
        if getattr(event, 'anchor', None):
            raise BagError(file, 'uses YAML anchors/aliases, which rosbag2 never writes (refused: alias bombs)')
        if isinstance(event, CollectionStartEvent):
            depth += 1
            if depth > METADATA_DEPTH:
                raise BagError(file, f'nested too deeply (more than {METADATA_DEPTH} levels); not rosbag2 metadata')
        elif isinstance(event, CollectionEndEvent):
            depth -= 1


def read_metadata(bag: Path) -> dict:
    """The parsed ``<bag>/metadata.yaml`` (the ``rosbag2_bagfile_information`` mapping); BagError if unusable."""
    if not bag.exists():
        raise BagError(bag, 'broken symbolic link or symbolic link loop' if bag.is_symlink()
                       else 'no such file or directory')
    if bag.is_file():
        if (bag.parent / 'metadata.yaml').is_file() and bag.suffix in ('.db3', '.yaml'):
            bag = bag.parent
        else:
            raise BagError(bag, 'not a bag: expected a bag folder holding metadata.yaml or an .mcap file')
    file = bag / 'metadata.yaml'
    if not file.is_file():
        storage = sorted(p.name for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
        hint = f'; it holds {", ".join(storage)}, {_REINDEX}' if storage else ''
        raise BagError(bag, f'not a bag: no metadata.yaml{hint}')
    try:
        if file.stat().st_size > METADATA_LIMIT:
            raise BagError(file, f'{file.stat().st_size} bytes; rosbag2 metadata is far smaller (limit '
                                 f'{METADATA_LIMIT // 2**20} MiB)')
        text = file.read_text('utf8')
        loader = YAML(typ='safe', pure=True)
        _check_events(file, loader.parse(text))
        meta = loader.load(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(file, f'cannot read: {str(exc)[:120]}') from None
    except RecursionError:
        raise BagError(file, 'nested too deeply; not rosbag2 metadata') from None
    except YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or type(exc).__name__
        raise BagError(file, f'not valid YAML{where} ({problem}); truncated or not rosbag2 metadata') from None
    info = _get(meta, file, 'rosbag2_bagfile_information')
    for key in ('version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                'topics_with_message_count', 'relative_file_paths'):
        _get(info, file, key)
    if not isinstance(info['version'], int) or not 1 <= info['version'] <= 9:
        raise BagError(file, f'unsupported rosbag2 metadata version {info["version"]!r}; expected 1..9')
    return info


def check_storage_file(path: Path, storage: str) -> None:
    """O(1) sanity checks of one storage file (no message is read); BagError naming the problem."""
    if not path.is_file():
        raise BagError(path, 'listed in metadata.yaml but missing')
    size = path.stat().st_size
    with path.open('rb') as fh:
        head = fh.read(16)
        if storage == 'mcap':
            if not head.startswith(MCAP_MAGIC):
                raise BagError(path, 'not an MCAP file (bad magic)' if head else 'empty file')
            fh.seek(max(0, size - 8))
            if size < 16 + 37 or fh.read(8) != MCAP_MAGIC:
                raise BagError(path, f'truncated: no MCAP footer (recorder killed before closing?); {_REINDEX}')
        elif storage == 'sqlite3':
            if head != SQLITE_MAGIC:
                raise BagError(path, 'not an sqlite3 database (bad header)' if head else 'empty file')
            hdr = head + fh.read(84)
            page = int.from_bytes(hdr[16:18], 'big')
            page = 65536 if page == 1 else page
            pages = int.from_bytes(hdr[28:32], 'big')
            if page and pages and size < page * pages:
                raise BagError(path, f'truncated: {size} bytes, the header says {page * pages}')
    journal = path.with_name(path.name + '-journal')
    if storage == 'sqlite3' and journal.is_file() and journal.stat().st_size > 0:
        raise BagError(path, f'has an uncommitted journal (recorder killed before closing?); {_REINDEX}')


def is_service_event(name: str, msgtype: str) -> bool:
    """rosbag2's test (``rosbag2_cpp/service_utils.cpp``): ``<service>/_service_event`` of ``pkg/srv/Name_Event``."""
    return (len(name) > len(SERVICE_EVENT_SUFFIX) and name.endswith(SERVICE_EVENT_SUFFIX)
            and '/srv/' in msgtype and msgtype.endswith('_Event'))


def known_type(msgtype: str) -> bool:
    """Whether rosbags' Jazzy typestore or an installed ROS package defines ``msgtype``."""
    from rosbags.typesys import Stores, get_typestore

    if msgtype in get_typestore(Stores.ROS2_JAZZY).types:
        return True
    from msbs_ros.topics import message_class
    try:
        message_class(msgtype)
    except LookupError:
        return False
    return True


def read_bag_info(bag: Path, *, check_types: bool = False, verify: bool = True, allow_damaged: bool = False,
                  warn=None) -> BagInfo:
    """Describe ``bag`` (a bag folder, or a bare ``.mcap`` file) after checking its storage files.

    Args:
        check_types: refuse a topic whose message type is unknown here (``play`` needs the classes).
        verify: stream every storage file for damage (CRCs); BagError on damage unless ``allow_damaged``.
        warn: called with one line per damaged region when ``allow_damaged``.
    """
    from msbs_ros.bag.reader import check_bag

    if bag.is_file() and bag.suffix == '.mcap':
        info = _bare_mcap_info(bag)
    else:
        info = _folder_info(bag)
    if check_types:
        for topic in info.topics:
            if not known_type(topic.type):
                raise BagError(info.path / 'metadata.yaml' if info.path.is_dir() else info.path,
                               f'topic {topic.name} has unknown message type {topic.type!r} '
                               '(not in the ROS 2 Jazzy typestore, no such package installed)')
    if verify:
        info.damages = check_bag(info.storage_files, info.storage, allow_damaged=allow_damaged,
                                 expected=info.message_count, warn=warn)
    return info


def _folder_info(bag: Path) -> BagInfo:
    info = read_metadata(bag)
    bag = bag.parent if bag.is_file() else bag
    file = bag / 'metadata.yaml'
    storage = str(info['storage_identifier'])
    files = [str(p) for p in info['relative_file_paths'] or []]
    for rel in files:
        check_storage_file(bag / rel, storage)
    topics = []
    for entry in info['topics_with_message_count'] or []:
        tm = _get(entry, file, 'topic_metadata')
        topics.append(TopicInfo(str(_get(tm, file, 'name')), str(_get(tm, file, 'type')),
                                int(_get(entry, file, 'message_count')), str(tm.get('serialization_format', 'cdr')),
                                tm.get('offered_qos_profiles', []), str(tm.get('type_description_hash', ''))))
    try:
        duration = int(_get(info, file, 'duration', 'nanoseconds'))
        start = int(_get(info, file, 'starting_time', 'nanoseconds_since_epoch'))
        count = int(info['message_count'])
    except (TypeError, ValueError):
        raise BagError(file, 'duration, starting_time or message_count is not an integer') from None
    size = sum((bag / rel).stat().st_size for rel in files) + file.stat().st_size
    custom = info.get('custom_data') or {}
    lost = str(custom.get('msbs_reindex_lost', '')) if isinstance(custom, dict) else ''
    return BagInfo(bag, files, size, storage, str(info.get('ros_distro') or 'unknown'), duration, start, count,
                   topics, int(info['version']), reindex_lost=lost)


def _bare_mcap_info(path: Path) -> BagInfo:
    """Info of one ``.mcap`` file from its summary and its rosbag2 metadata record."""
    from msbs_ros.bag.offered_qos import dump_qos, parse_qos
    from msbs_ros.bag.scan import McapScan, scan_mcap

    check_storage_file(path, 'mcap')
    scan = McapScan(path)
    for _ in scan_mcap(path, scan, decode=False):
        pass
    if not scan.complete:
        raise BagError(path, f'truncated: no MCAP footer (recorder killed before closing?); {_REINDEX}')
    stats = scan.statistics
    counts = dict(stats.channel_message_counts) if stats is not None else scan.counts
    topics = []
    for cid, ch in sorted(scan.channels.items()):
        schema = scan.schemas.get(ch.schema_id)
        try:
            qos = dump_qos(parse_qos(ch.metadata.get('offered_qos_profiles', '')))
        except ValueError:
            qos = []
        topics.append(TopicInfo(ch.topic, schema.name if schema else '', int(counts.get(cid, 0)),
                                ch.message_encoding, qos, ch.metadata.get('topic_type_hash', '')))
    distro = 'unknown'
    serialized = scan.metadata.get('rosbag2', {}).get('serialized_metadata', '')
    if serialized:
        try:
            meta = YAML(typ='safe', pure=True).load(serialized)
            distro = str(meta.get('ros_distro') or 'unknown') if isinstance(meta, dict) else 'unknown'
        except YAMLError:
            pass
    count = sum(t.count for t in topics)
    start = stats.message_start_time if stats is not None and count else 0
    end = stats.message_end_time if stats is not None and count else 0
    return BagInfo(path, [path.name], path.stat().st_size, 'mcap', distro, max(0, end - start), start, count,
                   topics, 9)


def _size(n: int) -> str:
    units = ('B', 'KiB', 'MiB', 'GiB', 'TiB')
    value, i = float(n), 0
    while value >= 1024 and i < len(units) - 1:
        value /= 1024
        i += 1
    return f'{value:.0f} {units[i]}' if i == 0 else f'{value:.1f} {units[i]}'


def _seconds(ns: int) -> str:
    return f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


def _time_point(ns: int) -> str:
    sec = ns // 1_000_000_000
    tm = time.localtime(sec)
    day = f'{tm.tm_mday:2d}'
    return (f'{time.strftime("%b", tm)} {day} {tm.tm_year} {time.strftime("%H:%M:%S", tm)}.'
            f'{ns % 1_000_000_000:09d} ({_seconds(ns)})')


def format_info(info: BagInfo) -> str:
    """The text ``ros2 bag info`` (Jazzy) prints for this bag: 19-column labels, one topic per line, service
    event topics under ``Service information`` and not in ``Messages``; then any damage found."""
    pad = ' ' * 19
    topics = [t for t in info.topics if not is_service_event(t.name, t.type)]
    services = [t for t in info.topics if is_service_event(t.name, t.type)]
    lines = ['']
    lines.append('Files:             ' + (f'\n{pad}'.join(info.files)))
    lines.append(f'Bag size:          {_size(info.bag_size)}')
    lines.append(f'Storage id:        {info.storage}')
    lines.append(f'ROS Distro:        {info.ros_distro}')
    lines.append(f'Duration:          {_seconds(info.duration)}s')
    lines.append(f'Start:             {_time_point(info.start)}')
    lines.append(f'End:               {_time_point(info.end)}')
    lines.append(f'Messages:          {info.message_count - sum(t.count for t in services)}')
    topic_lines = [f'Topic: {t.name} | Type: {t.type} | Count: {t.count} | Serialization Format: '
                   f'{t.serialization_format}' for t in topics]
    lines.append('Topic information: ' + (f'\n{pad}'.join(topic_lines)))
    lines.append(f'Service:           {len(services)}')
    service_lines = [f'Service: {t.name[:-len(SERVICE_EVENT_SUFFIX)]} | Type: {t.type[:-len("_Event")]} | '
                     f'Event Count: {t.count} | Serialization Format: {t.serialization_format}' for t in services]
    lines.append('Service information: ' + (f'\n{pad}  '.join(service_lines)))
    if info.reindex_lost:
        lines.append(f'Reindex lost:      {info.reindex_lost} messages could not be recovered')
    for d in info.damages:
        lines.append(f'Damaged:           {d.file.name} {d.describe()}')
    return '\n'.join(lines) + '\n'
