"""``msbs bag reindex``: rebuild a bag whose recorder died or whose files are damaged (like ``ros2 bag reindex``).

MCAP: the file is read as a stream (:mod:`msbs_ros.bag.scan`, one chunk in memory at a time). A file that is
complete and undamaged is left byte for byte as it is. Otherwise (no summary/footer after a kill or a full disk,
a damaged chunk) every intact message is copied, in order and with its log and publish times, into a new file
written by ``mcap``'s Writer (same chunk compression), which then replaces the original by an atomic rename; the
new file is written as ``.<name>.reindex`` in the bag folder and removed on any error or interrupt (a leftover
of a reindex killed by SIGKILL is removed by the next run). sqlite3: opening the database read-write rolls back
the hot journal of the transaction in flight at the kill; what the recorder committed stays.
Then ``metadata.yaml`` is rebuilt from the storage files in rosbag2's version 9 layout. Messages that could not be
recovered are counted (from the message index after a damaged chunk, or against the counts the bag recorded) and
reported, and recorded in ``custom_data`` as ``msbs_reindex_lost``.
"""
from __future__ import annotations

import errno
import os
import re
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.offered_qos import parse_qos
from msbs_ros.bag.scan import McapScan, scan_mcap
from msbs_ros.bag.storage import FileRecord, McapFile, TopicRecord, metadata_dict, write_metadata

__all__ = ['ReindexReport', 'reindex']

_JOURNAL_MAGIC = bytes.fromhex('d9d505f920a163d7')


@dataclass
class ReindexReport:
    """What reindex did: per file what was recovered, and what was lost (None: unknown)."""

    bag: Path
    storage: str
    files: int = 0
    messages: int = 0
    topics: int = 0
    recovered: list[str] = field(default_factory=list)
    lost: int | None = 0
    damage: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        text = f'Reindexed {self.bag}: {self.files} {self.storage} file(s), {self.messages} messages, ' \
               f'{self.topics} topics'
        if self.recovered:
            text += f'; recovered {", ".join(self.recovered)}'
        if self.damage:
            text += f'; damaged: {"; ".join(self.damage)}'
        if self.lost:
            text += f'; could not recover {self.lost} messages'
        elif self.lost is None:
            text += '; could not recover an unknown number of messages'
        return text


def _type_hash(msgtype: str, recorded: str) -> str:
    if recorded:
        return recorded
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    return store.hash_rihs01(msgtype) if msgtype in store.types else ''


def _tmp_name(path: Path) -> Path:
    return path.with_name(f'.{path.name}.reindex')


def _rewrite_mcap(path: Path, rec: FileRecord, compression: str) -> tuple[McapScan, dict[int, int]]:
    """Copy the intact messages of ``path`` into a new MCAP file that replaces it.

    Returns the scan of the original and the messages written per original channel id; fills ``rec``.
    """
    scan = McapScan(path)
    written: dict[int, int] = {}
    tmp = _tmp_name(path)
    tmp.unlink(missing_ok=True)
    out = None
    try:
        out = McapFile(tmp, compression or 'none', library='msbs-bag reindex (mcap-python)')
        ids: dict[int, int] = {}
        for msg in scan_mcap(path, scan):
            cid = ids.get(msg.channel_id)
            if cid is None:
                ch = scan.channels.get(msg.channel_id)
                if ch is None:
                    continue  # its channel record was in a damaged chunk: not recoverable
                schema = scan.schemas.get(ch.schema_id)
                cid = ids[msg.channel_id] = out.add_channel(
                    ch.topic, schema.name if schema else '', schema.data.decode() if schema else '',
                    ch.metadata.get('topic_type_hash', ''), ch.metadata.get('offered_qos_profiles', ''),
                    ch.message_encoding)
            out.write(cid, msg.log_time, msg.data, msg.publish_time, msg.sequence)
            written[msg.channel_id] = written.get(msg.channel_id, 0) + 1
            rec.add(msg.log_time)
        out.close('')
        out = None
        os.replace(tmp, path)
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            raise BagError(path, 'no space left to write the rebuilt file; copy the bag to a disk with room '
                                 'and reindex it there') from None
        raise BagError(path, f'cannot rewrite: {exc.strerror or exc}') from None
    finally:
        if out is not None:
            out.abandon()
        tmp.unlink(missing_ok=True)
    return scan, written


def _reindex_mcap(path: Path, topic, report: ReindexReport, recorded: dict[str, int] | None) -> FileRecord:
    first = McapScan(path)
    for _ in scan_mcap(path, first, decode=False):  # CRC check of every chunk, no message decoded
        pass
    rec = FileRecord(path.name)
    if first.complete and not first.damages:
        stats = first.statistics
        counts = dict(stats.channel_message_counts) if stats is not None else first.counts
        if stats is not None and stats.message_count:
            rec = FileRecord(path.name, stats.message_start_time, stats.message_end_time, stats.message_count)
        else:
            for msg in scan_mcap(path, McapScan(path)):
                rec.add(msg.log_time)
        scan = first
    else:
        scan, counts = _rewrite_mcap(path, rec, first.compression)
        report.recovered.append(f'{path.name} ({rec.message_count} messages recovered)')
        report.damage.extend(f'{path.name} {d.describe()}' for d in scan.damages)
        if scan.truncated_at is not None:
            report.damage.append(f'{path.name} ends inside a record at byte {scan.truncated_at} (cut short)')
        expected = (recorded or {}).get(path.name)
        if expected is not None and expected >= rec.message_count:
            lost = expected - rec.message_count  # the counts of a closed bag are the reference
        else:
            lost = scan.lost
            if scan.truncated_at is not None and scan.truncated_opcode == 0x06:
                lost = None  # a chunk cut short: its message index never reached the disk
        report.lost = None if lost is None or report.lost is None else report.lost + lost
    for cid, ch in scan.channels.items():
        schema = scan.schemas.get(ch.schema_id)
        t = topic(ch.topic, schema.name if schema else '', ch.metadata.get('offered_qos_profiles', ''),
                  ch.metadata.get('topic_type_hash', ''), ch.message_encoding)
        t.message_count += counts.get(cid, 0)
    return rec


def _drop_cold_journal(db: Path) -> None:
    """Remove a rollback journal SQLite calls not hot (zeroed magic: its transaction never reached the database
    file, which therefore holds the last commit); such a leftover only confuses tools that see it."""
    journal = db.with_name(db.name + '-journal')
    if not journal.exists():
        return
    with journal.open('rb') as fh:
        magic = fh.read(8)
    if magic == _JOURNAL_MAGIC:
        raise BagError(journal, 'hot journal could not be rolled back (is a recorder still writing?)')
    journal.unlink()


def _index(name: str) -> int:
    m = re.search(r'_(\d+)\.(mcap|db3)$', name)
    return int(m.group(1)) if m else -1


def _recorded_counts(bag: Path) -> dict[str, int] | None:
    """Message count per file name from an existing metadata.yaml (what the recorder wrote at close)."""
    from msbs_ros.bag.info import read_metadata

    try:
        info = read_metadata(bag)
        return {Path(str(f['path'])).name: int(f['message_count']) for f in info.get('files') or []}
    except (BagError, KeyError, TypeError, ValueError):
        return None


def reindex(bag: Path) -> ReindexReport:
    """Rebuild ``bag`` (a folder of ``*.mcap`` or ``*.db3`` files); BagError for what is not a bag."""
    if bag.is_symlink() and not bag.exists():
        raise BagError(bag, 'broken symbolic link or symbolic link loop')
    if not bag.is_dir():
        raise BagError(bag, 'not a bag folder' if bag.exists() else 'no such file or directory')
    try:
        entries = list(bag.iterdir())
    except OSError as exc:
        raise BagError(bag, f'cannot list: {exc.strerror}') from None
    for leftover in entries:
        if leftover.name.startswith('.') and leftover.name.endswith('.reindex') and leftover.is_file():
            leftover.unlink()  # of a reindex that was killed
    mcaps = sorted((p for p in entries if p.suffix == '.mcap' and p.is_file()), key=lambda p: (_index(p.name), p.name))
    dbs = sorted((p for p in entries if p.suffix == '.db3' and p.is_file()), key=lambda p: (_index(p.name), p.name))
    if mcaps and dbs:
        raise BagError(bag, 'holds both .mcap and .db3 files; expected one storage')
    if not (mcaps or dbs):
        raise BagError(bag, 'no .mcap or .db3 storage file to reindex')
    recorded = _recorded_counts(bag)
    storage = 'mcap' if mcaps else 'sqlite3'
    report = ReindexReport(bag, storage)
    topics: dict[tuple[str, str], TopicRecord] = {}
    files: list[FileRecord] = []

    def topic(name: str, msgtype: str, qos: str, type_hash: str, fmt: str) -> TopicRecord:
        key = (name, msgtype)
        if key not in topics:
            try:
                offered = parse_qos(qos)
            except ValueError:
                offered = []
            topics[key] = TopicRecord(name, msgtype, _type_hash(msgtype, type_hash), offered, fmt)
        return topics[key]

    for path in mcaps:
        files.append(_reindex_mcap(path, topic, report, recorded))
    for path in dbs:
        files.append(_reindex_sqlite3(path, topic, report))
    custom = None if report.lost == 0 else {'msbs_reindex_lost': 'unknown' if report.lost is None
                                            else str(report.lost)}
    write_metadata(bag, metadata_dict(storage, list(topics.values()), files, custom))
    report.files, report.topics = len(files), len(topics)
    report.messages = sum(f.message_count for f in files)
    return report


def _reindex_sqlite3(path: Path, topic, report: ReindexReport) -> FileRecord:
    had_journal = path.with_name(path.name + '-journal').exists()
    try:
        con = sqlite3.connect(f'file:{path}', uri=True)
        try:
            con.execute('BEGIN IMMEDIATE')  # takes the write lock: SQLite rolls back a hot journal here
            con.commit()
            problems = [r[0] for r in con.execute('PRAGMA quick_check').fetchall()]
            rows = con.execute('SELECT * FROM topics ORDER BY id').fetchall()
            cols = [d[0] for d in con.execute('SELECT * FROM topics LIMIT 0').description]
            stats = {tid: (n, lo, hi) for tid, n, lo, hi in con.execute(
                'SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id')}
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        raise BagError(path, f'not a readable sqlite3 bag: {exc}') from None
    if problems != ['ok']:
        raise BagError(path, f'damaged sqlite3 database ({problems[0][:80]}); sqlite3 bags cannot be repaired here')
    _drop_cold_journal(path)
    rec = FileRecord(path.name)
    for row in rows:
        r = dict(zip(cols, row, strict=True))
        n, lo, hi = stats.get(r['id'], (0, 0, 0))
        t = topic(r['name'], r['type'], r.get('offered_qos_profiles', ''), r.get('type_description_hash', ''),
                  r.get('serialization_format', 'cdr'))
        t.message_count += n
        if n:
            rec.message_count += n
            rec.start, rec.end = min(rec.start, lo), max(rec.end, hi)
    if had_journal:
        report.recovered.append(f'{path.name} (journal rolled back, {rec.message_count} committed messages kept)')
    return rec

