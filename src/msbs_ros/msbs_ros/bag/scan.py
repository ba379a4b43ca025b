"""Streaming read of one MCAP file that finds its damage: records one at a time, chunk CRCs checked.

Each top-level record is framed here (opcode, length, byte offset) and parsed by ``mcap.stream_reader.StreamReader``
(chunk payloads after their CRC check), so memory stays at one chunk whatever the file size. A chunk whose CRC or
decompression fails is a :class:`Damage` with its byte range and the message count of the message index records
that follow it; an unknown opcode or an impossible length starts a search for the next valid chunk (the damage
then spans the bytes skipped). A record cut by the end of the file is the truncated tail of a killed recorder.
MCAP format: https://mcap.dev/spec (record layout, chunk CRC = CRC-32 of the uncompressed records).
"""
from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

from msbs_ros.bag.errors import BagError

__all__ = ['MAGIC', 'Damage', 'McapScan', 'scan_mcap']

MAGIC = b'\x89MCAP0\r\n'
_KNOWN = frozenset(int(op) for op in Opcode)
#: a record longer than this is taken as a damaged length field (our chunks are < 5 MiB)
MAX_RECORD = 256 * 2**20
_FOOTER_TAIL = struct.pack('<BQQQI', Opcode.FOOTER, 20, 0, 0, 0) + MAGIC
_CHUNK_FIXED = struct.Struct('<BQQQQI')  # opcode, length, start, end, uncompressed size, crc
_WINDOW = 1 << 20


@dataclass
class Damage:
    """Bytes ``start``..``end`` of ``file`` could not be read; ``messages`` lost there (None: not known)."""

    file: Path
    start: int
    end: int
    messages: int | None
    reason: str

    def describe(self) -> str:
        lost = f'{self.messages} messages lost' if self.messages is not None else 'message count unknown'
        return f'bytes {self.start}-{self.end} damaged ({self.reason}), {lost}'


@dataclass
class McapScan:
    """What a streaming pass over one MCAP file found."""

    path: Path
    size: int = 0
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)  #: messages read per channel id
    damages: list[Damage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    statistics: Statistics | None = None  #: from the summary, if the file was closed
    compression: str = ''  #: of the first chunk
    complete: bool = False  #: footer and closing magic reached
    truncated_at: int | None = None  #: offset of a record cut by the end of the file
    truncated_opcode: int = 0  #: its opcode (0: its header was cut too)
    summary: bool = False  #: inside the summary section (after Data End)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def lost(self) -> int | None:
        """Messages known lost in damaged chunks (None if some damage has no known count)."""
        if any(d.messages is None for d in self.damages):
            return None
        return sum(d.messages for d in self.damages)


def _payload(chunk: Chunk) -> bytes:
    """The chunk's uncompressed records after the CRC check; ValueError naming the problem."""
    if chunk.uncompressed_size > MAX_RECORD:
        raise ValueError(f'implausible uncompressed size {chunk.uncompressed_size}')
    if chunk.compression == '':
        data = chunk.data
    elif chunk.compression == 'zstd':
        import zstandard
        try:
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        except zstandard.ZstdError as exc:
            raise ValueError(f'zstd: {exc}') from None
    elif chunk.compression == 'lz4':
        import lz4.frame
        try:
            data = lz4.frame.decompress(chunk.data)
        except RuntimeError as exc:
            raise ValueError(f'lz4: {exc}') from None
    else:
        raise ValueError(f'unknown compression {chunk.compression!r}')
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f'{len(data)} bytes uncompressed, header says {chunk.uncompressed_size}')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError('CRC mismatch')
    return data


def _records(raw: bytes) -> Iterator:
    """Records of ``raw`` (whole records, no magic) parsed by mcap's StreamReader."""
    reader = StreamReader(io.BytesIO(raw + _FOOTER_TAIL), skip_magic=True, emit_chunks=True, record_size_limit=None)
    for record in reader.records:
        if record.__class__.__name__ == 'Footer':
            return
        yield record


def _plausible_chunk(fh, at: int, size: int) -> bool:
    fh.seek(at)
    head = fh.read(_CHUNK_FIXED.size + 4)
    if len(head) < _CHUNK_FIXED.size + 4:
        return False
    op, length, start, end, usize, _crc = _CHUNK_FIXED.unpack_from(head)
    (clen,) = struct.unpack_from('<I', head, _CHUNK_FIXED.size)
    if op != Opcode.CHUNK or at + 9 + length > size or start > end or usize > MAX_RECORD or clen > 4:
        return False
    comp = fh.read(clen)
    if comp not in (b'', b'zstd', b'lz4'):
        return False
    raw_len = fh.read(8)
    return len(raw_len) == 8 and 40 + clen + struct.unpack('<Q', raw_len)[0] == length


def _resync(fh, start: int, size: int) -> int | None:
    """Offset of the next plausible chunk record at or after ``start``, or None."""
    at = start
    while at < size:
        fh.seek(at)
        window = fh.read(_WINDOW)
        i = window.find(b'\x06')
        while i >= 0:
            if _plausible_chunk(fh, at + i, size):
                return at + i
            i = window.find(b'\x06', i + 1)
        at += len(window)
    return None


def scan_mcap(path: Path, scan: McapScan | None = None, *, decode: bool = True) -> Iterator[Message]:
    """Stream ``path``: yield every message of every intact chunk, in file order, filling ``scan``.

    Args:
        path: the MCAP file (never written).
        scan: filled with schemas, channels, counts, damages, metadata and completeness as the file is read.
        decode: parse the chunks' records (messages yielded); False: CRC-check chunks and count their
            messages from the message index records only (fast; channels then come from the summary).
    Raises:
        BagError: the file cannot be opened or does not start with the MCAP magic.
    """
    scan = scan if scan is not None else McapScan(path)
    try:
        fh = path.open('rb')
    except OSError as exc:
        raise BagError(path, f'cannot read: {exc.strerror}') from None
    with fh:
        scan.size = path.stat().st_size
        head = fh.read(8)
        if head != MAGIC:
            raise BagError(path, 'not an MCAP file (bad magic)' if head else 'empty file (nothing was flushed)')
        yield from _Scanner(path, fh, scan, decode).messages()


class _Scanner:
    """One pass over the records of an MCAP file after its magic (see :func:`scan_mcap`)."""

    def __init__(self, path: Path, fh, scan: McapScan, decode: bool) -> None:
        self.path, self.fh, self.scan, self.decode = path, fh, scan, decode
        self.damaged_chunk: Damage | None = None  #: the last record was this damaged chunk: count its message index

    def messages(self) -> Iterator[Message]:
        fh, scan, size = self.fh, self.scan, self.scan.size
        pos = 8
        while True:
            fh.seek(pos)
            hdr = fh.read(9)
            if not hdr:
                return  # ends after a whole record: unfinished file
            if len(hdr) < 9:
                scan.truncated_at, scan.truncated_opcode = pos, hdr[0]
                return
            op, length = struct.unpack('<BQ', hdr)
            end = pos + 9 + length
            if op not in _KNOWN or length > MAX_RECORD or end > size:
                pos = self._resync(pos, op, length)
                if pos is None:
                    return
                continue
            raw = hdr + fh.read(length)
            if op == Opcode.FOOTER:
                scan.complete = fh.read(8) == MAGIC
                return
            if op == Opcode.MESSAGE_INDEX:
                self._message_index(raw)
            else:
                self.damaged_chunk = None
                if op == Opcode.DATA_END:
                    scan.summary = True
                elif op == Opcode.CHUNK:
                    yield from self._chunk(raw, pos, end)
                elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA, Opcode.STATISTICS):
                    yield from self._record(raw, op, pos, end)
            pos = end

    def _resync(self, pos: int, op: int, length: int) -> int | None:
        """A record header that cannot be right: the position of the next plausible record (the bytes between
        are a damage), None when there is none (a record cut by the end of the file is a truncation)."""
        scan = self.scan
        nxt = _resync(self.fh, pos + 1, scan.size)
        if nxt is None and op in _KNOWN and length <= MAX_RECORD:
            scan.truncated_at, scan.truncated_opcode = pos, op
            return None
        reason = f'unknown record opcode 0x{op:02x}' if op not in _KNOWN else f'bad record length {length}'
        self.damaged_chunk = Damage(self.path, pos, nxt if nxt is not None else scan.size, None, reason)
        scan.damages.append(self.damaged_chunk)
        return nxt

    def _message_index(self, raw: bytes) -> None:
        """After a damaged chunk: its message count; without decoding: the channel's count."""
        damaged = self.damaged_chunk
        if damaged is not None:
            try:
                (index,) = list(_records(raw))
                damaged.messages = (damaged.messages or 0) + len(index.records)
            except Exception:  # noqa: BLE001 - a damaged index: the count stays unknown
                damaged.messages = None
                self.damaged_chunk = None
        elif not self.decode:
            (index,) = list(_records(raw))
            self.scan.counts[index.channel_id] = self.scan.counts.get(index.channel_id, 0) + len(index.records)

    def _chunk(self, raw: bytes, pos: int, end: int) -> Iterator[Message]:
        scan = self.scan
        try:
            (chunk,) = list(_records(raw))
            payload = _payload(chunk)
            inner = list(_records(payload)) if self.decode else []
        except Exception as exc:  # noqa: BLE001 - any failure to read untrusted bytes is damage
            text = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
            self.damaged_chunk = Damage(self.path, pos, end, 0, text)
            scan.damages.append(self.damaged_chunk)
            return
        scan.compression = scan.compression or chunk.compression
        for record in inner:
            if isinstance(record, Message):
                scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
                yield record
            else:
                _definition(record, scan)

    def _record(self, raw: bytes, op: int, pos: int, end: int) -> Iterator[Message]:
        """A record outside the chunks: a message, a definition, metadata or the statistics."""
        scan = self.scan
        try:
            (record,) = list(_records(raw))
        except Exception as exc:  # noqa: BLE001
            scan.damages.append(Damage(self.path, pos, end, 1 if op == Opcode.MESSAGE else 0,
                                       f'unreadable {Opcode(op).name.lower()} record: {exc}'[:100]))
            return
        if isinstance(record, Message):
            scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
            yield record
        elif isinstance(record, Metadata):
            scan.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Statistics):
            scan.statistics = record
        else:
            _definition(record, scan)


def _definition(record, scan: McapScan) -> None:
    if isinstance(record, Schema):
        scan.schemas.setdefault(record.id, record)
    elif isinstance(record, Channel):
        scan.channels.setdefault(record.id, record)
