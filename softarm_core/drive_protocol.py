"""The servo-drive wire protocol: framing, messages, a resynchronising parser (pure, no I/O).

The real SoftArm drive protocol is not public, so the bridge and the emulated drive speak
this one; it lives in this module alone so that another protocol can replace it.

Frame (all multi-byte fields little-endian)
-------------------------------------------

    offset  size  field
    0       1     START   0xA5
    1       1     LEN     payload length in bytes, 0..MAX_PAYLOAD (128)
    2       1     TYPE    message type (table below)
    3       1     SEQ     sequence number, 0..255, wraps; the sender counts per frame
    4       LEN   PAYLOAD
    4+LEN   2     CRC     CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection,
                          xorout 0; check("123456789") = 0x29B1) over LEN, TYPE, SEQ and
                          PAYLOAD (the start byte is not covered), sent low byte first

A frame is 6 + LEN bytes. A receiver that sees a bad CRC, an impossible LEN or an unknown
TYPE drops one byte and hunts for the next START, so it resynchronises after garbage, lost
bytes and split frames without any inter-frame gap or escaping.

Messages (J = number of joints, 1..MAX_JOINTS (16); pressures in *drive units* (u16), the
calibration file maps them to kPa; encoder counts are i32)
----------------------------------------------------------------------------------------

    host -> drive
    0x01 SET_PRESSURES  u8 J, then J x (u16 agonist, u16 antagonist)    answered by ACK/NACK
    0x02 VENT           u16 level: every chamber to `level` (0 = open to air)   ACK/NACK
    0x03 READ_STATUS    (empty)                                          answered by STATUS
    0x04 HEARTBEAT      u32 token                                        answered by HEARTBEAT_REPLY
    0x05 READ_ENCODERS  (empty)                                          answered by ENCODERS

    drive -> host
    0x81 ENCODERS         u32 drive time (us, wraps), u8 J, J x i32 counts; also sent
                          unsolicited at the drive's report rate (100 Hz for the emulator)
    0x82 STATUS           u16 fault flags (FAULT_* bits), u32 frames received,
                          u32 frames rejected (bad CRC/length/type/payload)
    0x83 HEARTBEAT_REPLY  u32 token (echoed)
    0x84 ACK              u8 acked TYPE, u8 acked SEQ
    0x85 NACK             u8 refused TYPE, u8 refused SEQ, u8 reason (NACK_* codes)

Fault flags: bit 0 overpressure, 1 supply low, 2 encoder fault, 3 host timeout (the drive
vented on its own because the host went silent), 4 vented (chambers at the vent level),
5 bad frame seen since the last STATUS.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar, Union

import numpy as np

START = 0xA5
HEADER_SIZE = 4          # START, LEN, TYPE, SEQ
CRC_SIZE = 2
OVERHEAD = HEADER_SIZE + CRC_SIZE
MAX_PAYLOAD = 128
MAX_JOINTS = 16

FAULT_OVERPRESSURE = 1 << 0
FAULT_SUPPLY_LOW = 1 << 1
FAULT_ENCODER = 1 << 2
FAULT_HOST_TIMEOUT = 1 << 3
FAULT_VENTED = 1 << 4
FAULT_BAD_FRAME = 1 << 5
FAULT_NAMES = {FAULT_OVERPRESSURE: 'overpressure', FAULT_SUPPLY_LOW: 'supply_low',
               FAULT_ENCODER: 'encoder', FAULT_HOST_TIMEOUT: 'host_timeout',
               FAULT_VENTED: 'vented', FAULT_BAD_FRAME: 'bad_frame'}

NACK_BAD_PAYLOAD = 1     # the payload does not decode (wrong J, wrong size)
NACK_OUT_OF_RANGE = 2    # a pressure beyond what the drive accepts
NACK_BUSY = 3


class MsgType(IntEnum):
    SET_PRESSURES = 0x01
    VENT = 0x02
    READ_STATUS = 0x03
    HEARTBEAT = 0x04
    READ_ENCODERS = 0x05
    ENCODERS = 0x81
    STATUS = 0x82
    HEARTBEAT_REPLY = 0x83
    ACK = 0x84
    NACK = 0x85


_KNOWN_TYPES = frozenset(int(t) for t in MsgType)


class ProtocolError(ValueError):
    """A frame's payload does not match its message type (the text says how)."""


def fault_names(flags: int) -> list[str]:
    return [name for bit, name in FAULT_NAMES.items() if flags & bit]


# --- CRC-16/CCITT-FALSE -----------------------------------------------------------------------

def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16_ccitt_false(data: bytes | bytearray | memoryview) -> int:
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]
    return crc


# --- frames -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Frame:
    """One frame that passed the CRC. msg_type is an int (a MsgType for known types)."""

    msg_type: int
    seq: int
    payload: bytes


def encode_frame(msg_type: int, seq: int, payload: bytes = b'') -> bytes:
    if not 0 <= seq <= 255:
        raise ValueError(f'seq {seq} must be in 0..255')
    if not 0 <= msg_type <= 255:
        raise ValueError(f'message type {msg_type} must be in 0..255')
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f'payload of {len(payload)} bytes exceeds MAX_PAYLOAD={MAX_PAYLOAD}')
    body = bytes((len(payload), msg_type, seq)) + bytes(payload)
    return bytes((START,)) + body + struct.pack('<H', crc16_ccitt_false(body))


@dataclass
class ParserStats:
    """What the parser has seen; every byte is accounted for in exactly one counter chain."""

    frames: int = 0          # frames with a good CRC and a known type
    garbage_bytes: int = 0   # bytes skipped while hunting for START
    crc_errors: int = 0      # candidate frames whose CRC did not match
    bad_length: int = 0      # LEN > MAX_PAYLOAD
    unknown_type: int = 0    # good CRC, unknown TYPE

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class FrameParser:
    """Streaming parser: bytes in any chunking -> complete frames with a valid CRC.

    Keeps at most one partial frame (MAX_PAYLOAD + OVERHEAD bytes) between calls.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = ParserStats()

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a partial frame (after the port was reopened)."""
        self._buf.clear()

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        buf = self._buf
        buf += data
        frames: list[Frame] = []
        stats = self.stats
        while buf:
            start = buf.find(START)
            if start < 0:
                stats.garbage_bytes += len(buf)
                buf.clear()
                break
            if start:
                stats.garbage_bytes += start
                del buf[:start]
            if len(buf) < HEADER_SIZE:
                break
            length = buf[1]
            if length > MAX_PAYLOAD:
                stats.bad_length += 1
                del buf[:1]
                continue
            total = OVERHEAD + length
            if len(buf) < total:
                break
            body = bytes(buf[1:HEADER_SIZE + length])
            (crc,) = struct.unpack_from('<H', buf, HEADER_SIZE + length)
            if crc != crc16_ccitt_false(body):
                # Drop only the START byte: the real frame may begin inside this candidate.
                stats.crc_errors += 1
                del buf[:1]
                continue
            msg_type = body[1]
            del buf[:total]
            if msg_type not in _KNOWN_TYPES:
                stats.unknown_type += 1
                continue
            stats.frames += 1
            frames.append(Frame(MsgType(msg_type), body[2], body[3:]))
        return frames


# --- messages -----------------------------------------------------------------------------------

def _joint_count(n: int) -> int:
    if not 1 <= n <= MAX_JOINTS:
        raise ValueError(f'joint count {n} must be in 1..{MAX_JOINTS}')
    return n


@dataclass(frozen=True)
class SetPressures:
    """units: (J, 2) drive units (u16), columns (agonist, antagonist)."""

    TYPE: ClassVar[MsgType] = MsgType.SET_PRESSURES
    units: np.ndarray

    def payload(self) -> bytes:
        u = np.asarray(self.units)
        if u.ndim != 2 or u.shape[1] != 2:
            raise ValueError(f'SetPressures.units: expected shape (J, 2), got {u.shape}')
        if (u < 0).any() or (u > 0xFFFF).any() or not np.issubdtype(u.dtype, np.integer):
            raise ValueError('SetPressures.units: must be integers in 0..65535')
        return bytes((_joint_count(u.shape[0]),)) + u.astype('<u2').tobytes()

    @classmethod
    def from_payload(cls, p: bytes) -> SetPressures:
        if not p or p[0] < 1 or p[0] > MAX_JOINTS or len(p) != 1 + 4 * p[0]:
            raise ProtocolError(f'SET_PRESSURES: {len(p)} bytes do not hold u8 J + J x 2 x u16')
        return cls(np.frombuffer(p, dtype='<u2', offset=1).reshape(p[0], 2).astype(np.int64))


@dataclass(frozen=True)
class Vent:
    TYPE: ClassVar[MsgType] = MsgType.VENT
    level: int = 0

    def payload(self) -> bytes:
        return struct.pack('<H', self.level)

    @classmethod
    def from_payload(cls, p: bytes) -> Vent:
        if len(p) != 2:
            raise ProtocolError(f'VENT: payload of {len(p)} bytes, expected 2')
        return cls(struct.unpack('<H', p)[0])


class _NoPayload:
    """A request that carries nothing but its type."""

    TYPE: ClassVar[MsgType]

    def payload(self) -> bytes:
        return b''

    @classmethod
    def from_payload(cls, p: bytes):
        if p:
            raise ProtocolError(f'{cls.TYPE.name}: payload of {len(p)} bytes, expected 0')
        return cls()


@dataclass(frozen=True)
class ReadStatus(_NoPayload):
    TYPE: ClassVar[MsgType] = MsgType.READ_STATUS


@dataclass(frozen=True)
class ReadEncoders(_NoPayload):
    TYPE: ClassVar[MsgType] = MsgType.READ_ENCODERS


@dataclass(frozen=True)
class Heartbeat:
    TYPE: ClassVar[MsgType] = MsgType.HEARTBEAT
    token: int = 0

    def payload(self) -> bytes:
        return struct.pack('<I', self.token & 0xFFFFFFFF)

    @classmethod
    def from_payload(cls, p: bytes) -> Heartbeat:
        if len(p) != 4:
            raise ProtocolError(f'{cls.TYPE.name}: payload of {len(p)} bytes, expected 4')
        return cls(struct.unpack('<I', p)[0])


@dataclass(frozen=True)
class HeartbeatReply(Heartbeat):
    TYPE: ClassVar[MsgType] = MsgType.HEARTBEAT_REPLY


@dataclass(frozen=True)
class Encoders:
    """counts: (J,) int encoder counts; time_us: the drive's clock (u32, wraps)."""

    TYPE: ClassVar[MsgType] = MsgType.ENCODERS
    time_us: int
    counts: np.ndarray

    def payload(self) -> bytes:
        c = np.asarray(self.counts)
        if c.ndim != 1 or not np.issubdtype(c.dtype, np.integer):
            raise ValueError(f'Encoders.counts: expected (J,) integers, got {c.shape} {c.dtype}')
        if (c < -2**31).any() or (c >= 2**31).any():
            raise ValueError('Encoders.counts: beyond i32')
        return struct.pack('<IB', self.time_us & 0xFFFFFFFF, _joint_count(c.size)) \
            + c.astype('<i4').tobytes()

    @classmethod
    def from_payload(cls, p: bytes) -> Encoders:
        if len(p) < 5 or p[4] < 1 or p[4] > MAX_JOINTS or len(p) != 5 + 4 * p[4]:
            raise ProtocolError(f'ENCODERS: {len(p)} bytes do not hold u32 time, u8 J, J x i32')
        return cls(struct.unpack_from('<I', p)[0],
                   np.frombuffer(p, dtype='<i4', offset=5).astype(np.int64))


@dataclass(frozen=True)
class Status:
    TYPE: ClassVar[MsgType] = MsgType.STATUS
    faults: int = 0
    frames_received: int = 0
    frames_rejected: int = 0

    def payload(self) -> bytes:
        return struct.pack('<HII', self.faults & 0xFFFF, self.frames_received & 0xFFFFFFFF,
                           self.frames_rejected & 0xFFFFFFFF)

    @classmethod
    def from_payload(cls, p: bytes) -> Status:
        if len(p) != 10:
            raise ProtocolError(f'STATUS: payload of {len(p)} bytes, expected 10')
        return cls(*struct.unpack('<HII', p))


@dataclass(frozen=True)
class Ack:
    TYPE: ClassVar[MsgType] = MsgType.ACK
    acked_type: int
    acked_seq: int

    def payload(self) -> bytes:
        return bytes((self.acked_type, self.acked_seq))

    @classmethod
    def from_payload(cls, p: bytes) -> Ack:
        if len(p) != 2:
            raise ProtocolError(f'ACK: payload of {len(p)} bytes, expected 2')
        return cls(p[0], p[1])


@dataclass(frozen=True)
class Nack:
    TYPE: ClassVar[MsgType] = MsgType.NACK
    refused_type: int
    refused_seq: int
    reason: int

    def payload(self) -> bytes:
        return bytes((self.refused_type, self.refused_seq, self.reason))

    @classmethod
    def from_payload(cls, p: bytes) -> Nack:
        if len(p) != 3:
            raise ProtocolError(f'NACK: payload of {len(p)} bytes, expected 3')
        return cls(p[0], p[1], p[2])


Message = Union[SetPressures, Vent, ReadStatus, ReadEncoders, Heartbeat, HeartbeatReply,
                Encoders, Status, Ack, Nack]
_DECODERS = {cls.TYPE: cls for cls in (SetPressures, Vent, ReadStatus, ReadEncoders, Heartbeat,
                                       HeartbeatReply, Encoders, Status, Ack, Nack)}


def decode(frame: Frame) -> Message:
    """The message a frame carries; ProtocolError if the payload does not fit its type."""
    try:
        cls = _DECODERS[MsgType(frame.msg_type)]
    except (ValueError, KeyError):
        raise ProtocolError(f'unknown message type 0x{frame.msg_type:02x}') from None
    return cls.from_payload(frame.payload)


def encode(msg: Message, seq: int) -> bytes:
    return encode_frame(int(msg.TYPE), seq, msg.payload())


@dataclass
class Sequencer:
    """Per-link sequence numbers, 0..255 wrapping."""

    next_seq: int = field(default=0)

    def encode(self, msg: Message) -> bytes:
        seq = self.next_seq
        self.next_seq = (seq + 1) & 0xFF
        return encode(msg, seq)
