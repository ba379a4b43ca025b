"""Reading a bag's messages with its damage found first: what ``info``, ``export``, ``analyze`` and ``play`` use.

:func:`check_bag` streams every storage file once (MCAP: each chunk's CRC, no message decoded; sqlite3:
``PRAGMA quick_check``) and raises :class:`BagError` naming the first damaged file, its byte range and the
messages lost, unless ``allow_damaged``; :func:`read_messages` then yields the intact messages in file order
(MCAP through :func:`msbs_ros.bag.scan.scan_mcap`, sqlite3 through the standard library), read-only.
"""
from __future__ import annotations

import sqlite3
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.scan import Damage, McapScan, scan_mcap

__all__ = ['BagMessage', 'check_bag', 'read_messages']


@dataclass
class BagMessage:
    """One recorded message: topic, type, log (receive) time ns, publish time ns, CDR bytes."""

    topic: str
    msgtype: str
    log_time: int
    publish_time: int
    data: bytes


def _sqlite_damage(path: Path) -> list[Damage]:
    try:
        con = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
        try:
            problems = [r[0] for r in con.execute('PRAGMA quick_check').fetchall()]
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        return [Damage(path, 0, path.stat().st_size, None, f'sqlite3: {exc}')]
    if problems == ['ok']:
        return []
    return [Damage(path, 0, path.stat().st_size, None, f'sqlite3 integrity check: {problems[0][:80]}')]


def check_bag(files: Sequence[Path], storage: str, *, allow_damaged: bool = False,
              expected: int | None = None, warn: Callable[[str], None] | None = None) -> list[Damage]:
    """Every damaged region of the bag's storage files; BagError on the first unless ``allow_damaged``.

    Args:
        files: storage files, in order.
        storage: ``'mcap'`` or ``'sqlite3'``.
        expected: message count the bag's metadata gives (to count losses a damaged index leaves unknown).
        warn: called with one line per damage when ``allow_damaged``.
    """
    damages: list[Damage] = []
    counted = 0
    for path in files:
        if storage == 'mcap':
            scan = McapScan(path)
            for _ in scan_mcap(path, scan, decode=False):
                pass
            counted += scan.messages
            damages.extend(scan.damages)
        else:
            damages.extend(_sqlite_damage(path))
    if damages and expected is not None and storage == 'mcap' and len(damages) == 1 \
            and damages[0].messages is None and expected >= counted:
        damages[0].messages = expected - counted
    if damages:
        lost = sum(d.messages or 0 for d in damages)
        first = damages[0]
        more = f' (and {len(damages) - 1} more damaged regions, {lost} messages lost in all)' if len(damages) > 1 \
            else ''
        if not allow_damaged:
            raise BagError(first.file, f'{first.describe()}{more}; give --allow-damaged to use the rest, or '
                                       'run `msbs bag reindex` on a copy')
        for d in damages:
            (warn or (lambda _t: None))(f'{d.file}: {d.describe()}')
    return damages


def read_messages(files: Sequence[Path], storage: str, topics: Sequence[str] = ()) -> Iterator[BagMessage]:
    """The intact messages of the storage files, in file order (damaged MCAP chunks skipped)."""
    wanted = set(topics)
    for path in files:
        if storage == 'mcap':
            scan = McapScan(path)
            for msg in scan_mcap(path, scan):
                ch = scan.channels.get(msg.channel_id)
                if ch is None or (wanted and ch.topic not in wanted):
                    continue
                schema = scan.schemas.get(ch.schema_id)
                yield BagMessage(ch.topic, schema.name if schema else '', msg.log_time, msg.publish_time, msg.data)
        else:
            try:
                con = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
            except sqlite3.DatabaseError as exc:
                raise BagError(path, f'cannot read: {exc}') from None
            try:
                rows = con.execute('SELECT t.name, t.type, m.timestamp, m.data FROM messages m JOIN topics t '
                                   'ON m.topic_id = t.id ORDER BY m.timestamp, m.id')
                for name, msgtype, ts, data in rows:
                    if not wanted or name in wanted:
                        yield BagMessage(name, msgtype, ts, ts, bytes(data))
            except sqlite3.DatabaseError as exc:
                raise BagError(path, f'cannot read: {exc}') from None
            finally:
                con.close()
