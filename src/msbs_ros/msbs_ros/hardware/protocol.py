"""The wire protocol between the rig node and a device process: UDP datagrams on 127.0.0.1, fixed binary layout.

Every datagram is one packet, little-endian, no padding::

    offset size field
    0      4    magic      b'MSBS'
    4      1    version    1
    5      1    type       1 COMMAND (node -> device), 2 STATE (device -> node), 3 WRENCH (node -> emulator only)
    6      2    length     payload bytes (COMMAND 16 + 8 n, STATE 176 + 8 n for n coils; WRENCH 56)
    8      4    seq        sender's sequence number, +1 per packet of this type (wraps at 2^32)
    12     8    t_send     sender's CLOCK_MONOTONIC at sending, int64 ns
    20     ...  payload
    20+len 4    crc32      zlib.crc32 of bytes [0, 20 + length)

    COMMAND payload (16 + 8 n B; 80 for the paper's 8 coils): t_cmd int64 ns (ROS stamp of the command: the measured
        pose it was computed from), echo u32 (seq of the last STATE the node had read), flags u32 (bit 0:
        activate/hold-at-state request, bit 1: deactivate), currents n x float64 A (the rig file's coil order).
    STATE payload (176 + 8 n B; 240 for 8 coils): t_sample int64 ns (device CLOCK_MONOTONIC when the pose was
        sampled), echo u32 (seq of the last COMMAND applied), status u32 (bit 0 measured valid, 1 truth valid, 2
        watchdog tripped, 3 touchdown since the last STATE), measured 7 x float64 (position m, quaternion x y z w),
        currents n x float64 A (actual), truth 13 x float64 (position 3 m, quaternion 4, velocity 3 m/s, angular
        velocity 3 rad/s rig frame; NaN when bit 1 is clear).
    WRENCH payload (56 B): t_eff int64 ns, wrench 6 x float64 (N, N m, rig frame): an external load for an
        emulated model (a real device ignores the type).

The coil count n travels in every COMMAND and STATE (it is what their length says), so the node's hello and the
device's first STATE agree it at the handshake: an end whose rig has another count refuses the packet with
:class:`CoilCountError` naming both counts (the rig node then exits 2).  For 8 coils the bytes are those of the
original fixed layout.

A receiver drops, and counts, a datagram whose size, magic, version, type, length or CRC is wrong, whose seq is
not newer than the last accepted one (duplicate, reordered, replayed; "newer" modulo 2^32), or whose floats are
non-finite (truth excepted when invalid) or whose quaternion is not unit: :class:`ProtocolError` says which.
Units SI, frames REP 103 (rig frame), exactly as on the ROS topics.
"""
from __future__ import annotations

import functools
import math
import struct
import zlib
from dataclasses import dataclass

MAGIC = b'MSBS'
VERSION = 1
COMMAND, STATE, WRENCH = 1, 2, 3
HEADER = struct.Struct('<4sBBHIq')  # 20 bytes
CRC = struct.Struct('<I')
#: the paper rig's coil count (the default of the packers' sizes)
N_COILS = 8
#: most coils a packet may carry (a datagram stays well under the 1500 B Ethernet MTU)
MAX_COILS = 128
_FIXED = {COMMAND: struct.Struct('<qII'), STATE: struct.Struct('<qII7d')}  # then n currents (and truth 13 d)
_TRUTH = 13
WRENCH_PAYLOAD = struct.Struct('<q6d')  # 56
TYPE_NAMES = {COMMAND: 'COMMAND', STATE: 'STATE', WRENCH: 'WRENCH'}
#: COMMAND flags
ACTIVATE, DEACTIVATE = 1, 2
#: STATE status bits
MEASURED_VALID, TRUTH_VALID, WATCHDOG_TRIPPED, TOUCHDOWN = 1, 2, 4, 8
QUATERNION_TOLERANCE = 1e-6


class ProtocolError(ValueError):
    """A datagram that is not a valid packet (the message says what is wrong)."""


class CoilCountError(ProtocolError):
    """A valid COMMAND or STATE carrying another number of coil currents than this end's rig has."""

    def __init__(self, kind: int, got: int, expected: int) -> None:
        self.got, self.expected = got, expected
        super().__init__(f'{TYPE_NAMES[kind]} carries {got} coil currents; this end\'s rig has {expected} coils')


def payload(kind: int, n_coils: int = N_COILS) -> struct.Struct:
    """The payload layout of a packet type for ``n_coils`` coils (WRENCH: fixed)."""
    return _payload(kind, n_coils if kind != WRENCH else 0)


@functools.lru_cache(maxsize=64)
def _payload(kind: int, n: int) -> struct.Struct:
    if kind == COMMAND:
        return struct.Struct(f'<qII{n}d')
    if kind == STATE:
        return struct.Struct(f'<qII7d{n}d{_TRUTH}d')
    return WRENCH_PAYLOAD


def coil_count(kind: int, length: int) -> int | None:
    """The coil count a payload ``length`` (B) of a COMMAND or STATE means; None if no count gives that length."""
    rest = length - (_FIXED[kind].size + (8 * _TRUTH if kind == STATE else 0))
    n, odd = divmod(rest, 8)
    return n if not odd and 1 <= n <= MAX_COILS else None


@dataclass(frozen=True)
class Command:
    seq: int
    t_send: int
    t_cmd: int
    echo: int
    flags: int
    currents: tuple[float, ...]  #: (n,) A


@dataclass(frozen=True)
class StatePacket:
    seq: int
    t_send: int
    t_sample: int
    echo: int
    status: int
    measured: tuple[float, ...]
    currents: tuple[float, ...]
    truth: tuple[float, ...]


@dataclass(frozen=True)
class Wrench:
    seq: int
    t_send: int
    t_eff: int
    wrench: tuple[float, ...]


def size(kind: int, n_coils: int = N_COILS) -> int:
    """Datagram bytes of a packet type for ``n_coils`` coils."""
    return HEADER.size + payload(kind, n_coils).size + CRC.size


def _pack(kind: int, seq: int, t_send: int, n_coils: int, *fields) -> bytes:
    if kind != WRENCH and not 1 <= n_coils <= MAX_COILS:
        raise ProtocolError(f'{TYPE_NAMES[kind]}: {n_coils} coil currents; expected 1..{MAX_COILS}')
    body = payload(kind, n_coils).pack(*fields)
    head = HEADER.pack(MAGIC, VERSION, kind, len(body), seq & 0xFFFFFFFF, int(t_send))
    data = head + body
    return data + CRC.pack(zlib.crc32(data) & 0xFFFFFFFF)


def pack_command(seq: int, t_send: int, t_cmd: int, echo: int, currents, flags: int = 0) -> bytes:
    """A COMMAND carrying ``currents`` (n,) A: n is the rig's coil count."""
    c = [float(v) for v in currents]
    return _pack(COMMAND, seq, t_send, len(c), int(t_cmd), echo & 0xFFFFFFFF, flags, *c)


def pack_state(seq: int, t_send: int, t_sample: int, echo: int, status: int, measured, currents, truth) -> bytes:
    """A STATE: ``measured`` (7,), ``currents`` (n,) A, ``truth`` (13,)."""
    c = [float(v) for v in currents]
    return _pack(STATE, seq, t_send, len(c), int(t_sample), echo & 0xFFFFFFFF, status,
                 *(float(v) for v in measured), *c, *(float(v) for v in truth))


def pack_wrench(seq: int, t_send: int, t_eff: int, wrench) -> bytes:
    return _pack(WRENCH, seq, t_send, 0, int(t_eff), *(float(v) for v in wrench))


def unpack(data: bytes, n_coils: int | None = None) -> Command | StatePacket | Wrench:
    """Bytes of one datagram -> the packet; ProtocolError naming the problem.

    ``n_coils``: this end's coil count; a COMMAND or STATE with another count raises :class:`CoilCountError`
    (None: any count, read from the length)."""
    if len(data) < HEADER.size + CRC.size:
        raise ProtocolError(f'datagram of {len(data)} bytes; shorter than header + CRC ({HEADER.size + CRC.size})')
    magic, version, kind, length, seq, t_send = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f'magic {magic!r}; expected {MAGIC!r}')
    if version != VERSION:
        raise ProtocolError(f'protocol version {version}; expected {VERSION}')
    if kind not in TYPE_NAMES:
        raise ProtocolError(f'packet type {kind}; expected one of {TYPE_NAMES}')
    n = 0 if kind == WRENCH else coil_count(kind, length)
    expect_n = n_coils or N_COILS
    if n is None or length + HEADER.size + CRC.size != len(data) or (kind == WRENCH and length != WRENCH_PAYLOAD.size):
        raise ProtocolError(f'{TYPE_NAMES[kind]}: length field {length}, datagram {len(data)} bytes; expected '
                            f'{payload(kind, expect_n).size} and {size(kind, expect_n)}'
                            + ('' if kind == WRENCH else f' ({expect_n} coils)'))
    (crc,) = CRC.unpack_from(data, HEADER.size + length)
    if crc != zlib.crc32(data[:HEADER.size + length]) & 0xFFFFFFFF:
        raise ProtocolError(f'{TYPE_NAMES[kind]} seq {seq}: CRC mismatch')
    if kind != WRENCH and n_coils is not None and n != n_coils:
        raise CoilCountError(kind, n, n_coils)
    f = payload(kind, n).unpack_from(data, HEADER.size)
    if kind == COMMAND:
        currents = f[3:3 + n]
        _finite(currents, 'COMMAND currents')
        return Command(seq, t_send, f[0], f[1], f[2], currents)
    if kind == WRENCH:
        _finite(f[1:7], 'WRENCH wrench')
        return Wrench(seq, t_send, f[0], f[1:7])
    measured, currents, truth = f[3:10], f[10:10 + n], f[10 + n:10 + n + _TRUTH]
    status = f[2]
    if status & MEASURED_VALID:
        _finite(measured, 'STATE measured pose')
        _unit(measured[3:], 'STATE measured quaternion')
    _finite(currents, 'STATE currents')
    if status & TRUTH_VALID:
        _finite(truth, 'STATE truth')
    return StatePacket(seq, t_send, f[0], f[1], status, measured, currents, truth)


def _finite(values, what: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ProtocolError(f'{what}: non-finite value in {list(values)}')


def _unit(q, what: str) -> None:
    n = math.sqrt(sum(v * v for v in q))
    if abs(n - 1.0) > QUATERNION_TOLERANCE:
        raise ProtocolError(f'{what}: norm {n:.9f}; expected a unit quaternion')


def newer(seq: int, last: int | None) -> bool:
    """Is ``seq`` after ``last`` (modulo 2^32, a window of half the range)?"""
    return last is None or 0 < ((seq - last) & 0xFFFFFFFF) < 0x80000000
