"""``msbs bag reindex``: rebuild a bag whose recorder died before closing it (like ``ros2 bag reindex``).

sqlite3: opening the database read-write rolls back the hot journal of the transaction in flight at the kill;
what the recorder committed (at least once a second) stays. MCAP: the file ends after the last chunk the
recorder flushed, usually followed by a partial record and without summary or footer; the complete records are
read back and the file is rewritten with index, summary and footer (temp file, then an atomic rename).
In both cases ``metadata.yaml`` is then rebuilt from the storage files, in rosbag2's version 9 layout.
"""
from __future__ import annotations

import os
import re
import sqlite3
import struct
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import decompress

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.info import MCAP_MAGIC
from msbs_ros.bag.storage import (
    VERSION,
    FileRecord,
    McapFile,
    TopicRecord,
    metadata_dict,
    write_metadata,
    yaml_dump,
)

__all__ = ['McapScan', 'reindex', 'scan_mcap']

_JOURNAL_MAGIC = bytes.fromhex('d9d505f920a163d7')
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')


def _str(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


@dataclass
class McapScan:
    """What an MCAP file holds up to its last complete record."""

    schemas: dict[int, tuple[str, str, str]] = field(default_factory=dict)  #: id -> (name, encoding, data)
    #: id -> (schema, topic, encoding, metadata)
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  #: (channel id, log time ns, data)
    complete: bool = False  #: the data section ended with DataEnd (the file was closed)
    good_bytes: int = 0  #: bytes up to the last complete record


def _records(buf: memoryview, pos: int, end: int, scan: McapScan, *, top: bool) -> int:
    while pos + 9 <= end:
        op = buf[pos]
        (length,) = _U64.unpack_from(buf, pos + 1)
        body_at, nxt = pos + 9, pos + 9 + length
        if nxt > end:
            break  # partial record: the recorder died while writing it
        if op == 0x03:
            (sid,) = _U16.unpack_from(buf, body_at)
            name, p = _str(buf, body_at + 2)
            enc, p = _str(buf, p)
            data, _ = _str(buf, p)
            scan.schemas[sid] = (name, enc, data)
        elif op == 0x04:
            cid, sid = struct.unpack_from('<HH', buf, body_at)
            topic, p = _str(buf, body_at + 4)
            enc, p = _str(buf, p)
            (mlen,) = _U32.unpack_from(buf, p)
            p, mend, meta = p + 4, p + 4 + mlen, {}
            while p < mend:
                key, p = _str(buf, p)
                meta[key], p = _str(buf, p)
            scan.channels[cid] = (sid, topic, enc, meta)
        elif op == 0x05:
            (cid,) = _U16.unpack_from(buf, body_at)
            (log_time,) = _U64.unpack_from(buf, body_at + 6)
            scan.messages.append((cid, log_time, bytes(buf[body_at + 22:nxt])))
        elif op == 0x06 and top:
            _, _, usize, crc = struct.unpack_from('<QQQI', buf, body_at)
            comp, p = _str(buf, body_at + 28)
            (clen,) = _U64.unpack_from(buf, p)
            raw = decompress(bytes(buf[p + 8:p + 8 + clen]), comp, usize, crc)
            _records(memoryview(raw), 0, len(raw), scan, top=False)
        elif op == 0x0F and top:
            scan.complete = True
            scan.good_bytes = nxt
            return nxt
        pos = nxt
        if top:
            scan.good_bytes = pos
    return pos


def scan_mcap(path: Path) -> McapScan:
    """Read every complete record of an MCAP file (closed or not). BagError if it is not MCAP at all."""
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise BagError(path, 'not an MCAP file (bad magic)' if data else 'empty file (nothing was flushed)')
    scan = McapScan()
    try:
        _records(memoryview(data), 8, len(data), scan, top=True)
    except (struct.error, UnicodeDecodeError, ValueError) as exc:
        raise BagError(path, f'corrupt MCAP record after byte {scan.good_bytes}: {exc}') from None
    return scan


def _connection(cid: int, scan: McapScan) -> Connection:
    sid, topic, enc, meta = scan.channels[cid]
    name, sch_enc, text = scan.schemas.get(sid, ('', '', ''))
    fmt = {'ros2msg': MessageDefinitionFormat.MSG, 'ros2idl': MessageDefinitionFormat.IDL}.get(
        sch_enc, MessageDefinitionFormat.NONE)
    return Connection(cid, topic, name, MessageDefinition(fmt, text), meta.get('topic_type_hash', ''), 0,
                      ConnectionExtRosbag2(enc, parse_qos(meta.get('offered_qos_profiles', ''))), None)


def _type_hash(msgtype: str, recorded: str) -> str:
    if recorded:
        return recorded
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    return store.hash_rihs01(msgtype) if msgtype in store.types else ''


def _rewrite_mcap(path: Path, scan: McapScan) -> None:
    tmp = path.with_name(path.name + '.reindex.tmp')
    tmp.unlink(missing_ok=True)
    out = McapFile(tmp, 'msbs-bag reindex')
    conns = {}
    types: set[str] = set()
    for cid in sorted(scan.channels):
        conn = _connection(cid, scan)
        if conn.msgtype not in types:
            out.add_msgtype(conn)
            types.add(conn.msgtype)
        qos = conn.ext.offered_qos_profiles
        from rosbags.rosbag2.metadata import dump_qos_v9
        out.add_connection(conn, yaml_dump(dump_qos_v9(qos)).strip() if qos else '')
        conns[cid] = conn
    for cid, ts, data in scan.messages:
        if cid in conns:
            out.write(conns[cid], ts, data)
    out.close(VERSION, '')
    os.replace(tmp, path)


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


def reindex(bag: Path) -> str:
    """Rebuild ``bag`` (a folder of ``*.mcap`` or ``*.db3`` files); returns a one-line report."""
    if not bag.is_dir():
        raise BagError(bag, 'not a bag folder' if bag.exists() else 'no such directory')
    mcaps = sorted((p for p in bag.iterdir() if p.suffix == '.mcap'), key=lambda p: (_index(p.name), p.name))
    dbs = sorted((p for p in bag.iterdir() if p.suffix == '.db3'), key=lambda p: (_index(p.name), p.name))
    if mcaps and dbs:
        raise BagError(bag, 'holds both .mcap and .db3 files; expected one storage')
    if not (mcaps or dbs):
        raise BagError(bag, 'no .mcap or .db3 storage file to reindex')
    topics: dict[tuple[str, str], TopicRecord] = {}
    files: list[FileRecord] = []
    recovered: list[str] = []

    def topic(name: str, msgtype: str, qos: str, type_hash: str, fmt: str) -> TopicRecord:
        key = (name, msgtype)
        if key not in topics:
            topics[key] = TopicRecord(name, msgtype, _type_hash(msgtype, type_hash), parse_qos(qos), fmt)
        return topics[key]

    for path in mcaps:
        scan = scan_mcap(path)
        rec = FileRecord(path.name)
        for cid, ts, _ in scan.messages:
            rec.add(ts)
            sid, name, enc, meta = scan.channels[cid]
            topic(name, scan.schemas.get(sid, ('',))[0], meta.get('offered_qos_profiles', ''),
                  meta.get('topic_type_hash', ''), enc).message_count += 1
        for sid, name, enc, meta in scan.channels.values():  # topics without messages are topics too
            topic(name, scan.schemas.get(sid, ('',))[0], meta.get('offered_qos_profiles', ''),
                  meta.get('topic_type_hash', ''), enc)
        if not scan.complete:
            _rewrite_mcap(path, scan)
            recovered.append(f'{path.name} ({len(scan.messages)} messages recovered)')
        files.append(rec)
    for path in dbs:
        had_journal = path.with_name(path.name + '-journal').exists()
        try:
            con = sqlite3.connect(f'file:{path}', uri=True)
            try:
                con.execute('BEGIN IMMEDIATE')  # takes the write lock: SQLite rolls back a hot journal here
                con.commit()
                rows = con.execute('SELECT * FROM topics ORDER BY id').fetchall()
                cols = [d[0] for d in con.execute('SELECT * FROM topics LIMIT 0').description]
                stats = {tid: (n, lo, hi) for tid, n, lo, hi in con.execute(
                    'SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id')}
            finally:
                con.close()
        except sqlite3.DatabaseError as exc:
            raise BagError(path, f'not a readable sqlite3 bag: {exc}') from None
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
            recovered.append(f'{path.name} (journal rolled back, {rec.message_count} committed messages kept)')
        files.append(rec)
    storage = 'mcap' if mcaps else 'sqlite3'
    write_metadata(bag, metadata_dict(storage, list(topics.values()), files))
    total = sum(f.message_count for f in files)
    extra = f'; recovered {", ".join(recovered)}' if recovered else ''
    return f'Reindexed {bag}: {len(files)} {storage} file(s), {total} messages, {len(topics)} topics{extra}'
