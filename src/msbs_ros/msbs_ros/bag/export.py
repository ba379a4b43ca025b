"""``msbs bag export --format csv``: one CSV table per topic, message fields flattened with their names.

Columns: ``timestamp`` (receive time, ns), then every leaf field as a dotted path (``pose.position.x``,
``header.stamp.sec``); array elements get an index (``effort[3]``), sized by the longest array in the topic.
"""
from __future__ import annotations

import csv
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.info import read_bag_info

__all__ = ['export_csv', 'flatten', 'read_topics']


def flatten(msg: Any, prefix: str = '') -> Iterator[tuple[str, Any]]:
    """``(dotted name, value)`` for every leaf of a rosbags message (a dataclass), in field order."""
    fields = getattr(msg, '__dataclass_fields__', None)
    if fields is None:
        yield prefix, msg
        return
    for name in fields:
        if name == '__msgtype__':
            continue
        value = getattr(msg, name)
        key = f'{prefix}.{name}' if prefix else name
        if isinstance(value, np.ndarray | list | tuple):
            for i, item in enumerate(value):
                yield from flatten(item.item() if isinstance(item, np.generic) else item, f'{key}[{i}]')
        else:
            yield from flatten(value, key)


def read_topics(bag: Path, topics: Sequence[str] = (), *, allow_damaged: bool = False,
                warn=None) -> dict[str, tuple[str, list[tuple[int, Any]]]]:
    """Decoded messages per topic: ``{topic: (type, [(timestamp ns, message), ...])}`` (rosbags' Jazzy typestore).

    The bag is checked for damage first (BagError unless ``allow_damaged``; see :mod:`msbs_ros.bag.reader`).
    """
    from rosbags.typesys import Stores, get_typestore

    from msbs_ros.bag.reader import read_messages

    info = read_bag_info(bag, allow_damaged=allow_damaged, warn=warn)
    wanted = {t if t.startswith('/') else f'/{t}' for t in topics}
    missing = wanted - {t.name for t in info.topics}
    if missing:
        raise BagError(info.path, f'no topic {", ".join(sorted(missing))} in this bag')
    store = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, tuple[str, list[tuple[int, Any]]]] = {}
    for t in info.topics:
        if wanted and t.name not in wanted:
            continue
        if t.type not in store.types:
            raise BagError(info.path, f'topic {t.name}: message type {t.type!r} is not in the ROS 2 Jazzy typestore, '
                                      'cannot decode it; leave it out with --topics')
        out[t.name] = (t.type, [])
    for m in read_messages(info.storage_files, info.storage, list(out)):
        entry = out.get(m.topic)
        if entry is None or m.msgtype != entry[0]:
            continue  # a second type on the same topic name: not described by metadata.yaml
        try:
            entry[1].append((m.log_time, store.deserialize_cdr(m.data, m.msgtype)))
        except Exception:  # noqa: BLE001 - rosbags raises several types for bytes that do not decode
            raise BagError(info.path, f'topic {m.topic}: a message at log time {m.log_time} ns does not decode as '
                                      f'{m.msgtype}') from None
    return out


def _filename(topic: str) -> str:
    return topic.strip('/').replace('/', '__') + '.csv'


def export_csv(bag: Path, output: Path | None = None, topics: Sequence[str] = (), *, allow_damaged: bool = False,
               warn=None) -> list[Path]:
    """Write one ``<topic>.csv`` per topic into ``output`` (default ``<bag>_csv``); returns the files."""
    data = read_topics(bag, topics, allow_damaged=allow_damaged, warn=warn)
    bag = bag.parent if bag.is_file() else bag
    output = output or bag.with_name(bag.name + '_csv')
    output.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, (_msgtype, rows) in data.items():
        flat = [(ts, dict(flatten(msg))) for ts, msg in rows]
        columns: dict[str, None] = {}
        for _, fields in flat:
            columns.update(dict.fromkeys(fields))
        path = output / _filename(topic)
        with path.open('w', newline='') as fh:
            writer = csv.writer(fh)
            writer.writerow(['timestamp', *columns])
            for ts, fields in flat:
                writer.writerow([ts, *(fields.get(c, '') for c in columns)])
        written.append(path)
    return written
