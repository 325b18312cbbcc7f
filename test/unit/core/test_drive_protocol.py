"""The drive protocol: CRC, message round trips, and the streaming parser under abuse."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softarm_core import drive_protocol as dp


def test_crc_is_ccitt_false_check_value():
    assert dp.crc16_ccitt_false(b'123456789') == 0x29B1
    assert dp.crc16_ccitt_false(b'') == 0xFFFF


def test_frame_layout_is_as_documented():
    frame = dp.encode_frame(0x04, 7, b'\x01\x02\x03\x04')
    assert frame[0] == 0xA5 and frame[1] == 4 and frame[2] == 0x04 and frame[3] == 7
    assert frame[4:8] == b'\x01\x02\x03\x04'
    crc = dp.crc16_ccitt_false(frame[1:8])
    assert frame[8] == crc & 0xFF and frame[9] == crc >> 8  # little-endian


MESSAGES = [
    dp.SetPressures(np.array([[0, 65535], [1234, 42]])),
    dp.Vent(1500), dp.ReadStatus(), dp.ReadEncoders(), dp.Heartbeat(0xDEADBEEF),
    dp.HeartbeatReply(3), dp.Encoders(123456, np.array([-5, 0, 2**31 - 1, -2**31, 17])),
    dp.Status(dp.FAULT_VENTED | dp.FAULT_HOST_TIMEOUT, 99, 2), dp.Ack(1, 200),
    dp.Nack(1, 3, dp.NACK_OUT_OF_RANGE),
]


@pytest.mark.parametrize('msg', MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(msg):
    (frame,) = dp.FrameParser().feed(dp.encode(msg, 42))
    assert frame.seq == 42 and frame.msg_type == msg.TYPE
    back = dp.decode(frame)
    assert type(back) is type(msg)
    for key, value in msg.__dict__.items():
        np.testing.assert_array_equal(getattr(back, key), value)


@pytest.mark.parametrize('msg_type, payload', [
    (dp.MsgType.SET_PRESSURES, b'\x02' + b'\x00' * 4),   # J=2 but one pair
    (dp.MsgType.SET_PRESSURES, b'\x00'),                  # J=0
    (dp.MsgType.ENCODERS, b'\x00' * 4 + b'\x01'),         # J=1, no count
    (dp.MsgType.VENT, b'\x00'),
    (dp.MsgType.STATUS, b''),
    (dp.MsgType.READ_STATUS, b'\x01'),
])
def test_bad_payload_raises_protocol_error(msg_type, payload):
    with pytest.raises(dp.ProtocolError, match=msg_type.name):
        dp.decode(dp.Frame(msg_type, 0, payload))


def test_encoding_refuses_values_the_wire_cannot_hold():
    with pytest.raises(ValueError, match='0..65535'):
        dp.encode(dp.SetPressures(np.array([[70000, 0]])), 0)
    with pytest.raises(ValueError, match='joint count'):
        dp.encode(dp.SetPressures(np.zeros((17, 2), dtype=int)), 0)
    with pytest.raises(ValueError, match='seq'):
        dp.encode_frame(1, 256, b'')


def test_parser_counts_each_kind_of_error():
    p = dp.FrameParser()
    good = dp.encode(dp.Heartbeat(1), 0)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0x01
    unknown = dp.encode_frame(0x7E, 0, b'')
    bad_len = bytes((dp.START, 200))
    frames = p.feed(b'xyz' + bytes(bad_crc) + unknown + bad_len + good)
    assert frames == [dp.Frame(dp.MsgType.HEARTBEAT, 0, b'\x01\x00\x00\x00')]
    s = p.stats
    assert (s.frames, s.crc_errors, s.unknown_type, s.bad_length) == (1, 1, 1, 1)
    # 'xyz', the bad frame after its START, and the byte 200 after the bad-length START.
    assert s.garbage_bytes == 3 + (len(good) - 1) + 1
    assert p.pending == 0


def test_split_frames_are_reassembled_byte_by_byte():
    stream = b''.join(dp.encode(m, i) for i, m in enumerate(MESSAGES))
    p = dp.FrameParser()
    got = [f for b in stream for f in p.feed(bytes((b,)))]
    assert [f.seq for f in got] == list(range(len(MESSAGES)))
    assert p.stats.garbage_bytes == p.stats.crc_errors == 0


frames_st = st.lists(st.tuples(st.sampled_from(list(dp.MsgType)), st.integers(0, 255),
                               st.binary(max_size=40)), max_size=8)


def _valid(frame: dp.Frame) -> bool:
    """A parsed frame re-encodes to bytes whose CRC checks: it passed the CRC on the wire."""
    raw = dp.encode_frame(frame.msg_type, frame.seq, frame.payload)
    return dp.crc16_ccitt_false(raw[1:-2]) == int.from_bytes(raw[-2:], 'little')


@settings(max_examples=300)
@given(data=st.binary(max_size=600), chunks=st.lists(st.integers(1, 64), max_size=20))
def test_random_bytes_never_crash_and_any_frame_checks(data, chunks):
    p = dp.FrameParser()
    out, pos = [], 0
    for n in chunks + [len(data)]:
        out += p.feed(data[pos:pos + n])
        pos += n
    assert all(_valid(f) for f in out)
    s = p.stats
    assert s.frames == len(out)
    assert p.pending <= dp.MAX_PAYLOAD + dp.OVERHEAD
    for f in out:
        try:
            dp.decode(f)
        except dp.ProtocolError:
            pass  # allowed: a CRC-valid frame of the right type but a wrong-size payload


@settings(max_examples=300)
@given(frames=frames_st, flips=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 7)),
                                        min_size=1, max_size=6),
       cut=st.integers(0, 10_000))
def test_bit_flips_and_truncation_never_yield_a_corrupted_frame(frames, flips, cut):
    originals = [dp.encode_frame(t, s, pl) for t, s, pl in frames]
    stream = bytearray(b''.join(originals))
    if not stream:
        return
    for pos, bit in flips:
        stream[pos % len(stream)] ^= 1 << bit
    stream = stream[:cut % (len(stream) + 1)]
    out = dp.FrameParser().feed(bytes(stream))
    assert all(_valid(f) for f in out)
    # Every frame that comes out is one that went in (a 16-bit CRC lets a forged frame through
    # with probability ~2^-16 per candidate; hypothesis does not find one).
    sent = {(int(t), s, bytes(pl)) for t, s, pl in frames}
    assert all((int(f.msg_type), f.seq, f.payload) in sent for f in out)


@settings(max_examples=300)
@given(frames=frames_st, garbage=st.lists(st.binary(max_size=50), min_size=9, max_size=9),
       chunk=st.integers(1, 100))
def test_valid_frames_interleaved_with_garbage_are_all_recovered(frames, garbage, chunk):
    stream = bytearray(garbage[0])
    for (t, s, pl), junk in zip(frames, garbage[1:]):
        stream += dp.encode_frame(t, s, pl) + junk
    p = dp.FrameParser()
    out = [f for i in range(0, len(stream), chunk) for f in p.feed(bytes(stream[i:i + chunk]))]
    # A trailing junk START with a long LEN may hold back the last frames until more bytes
    # arrive; a flush of zero bytes (what the line delivers next) releases them.
    out += p.feed(bytes(dp.MAX_PAYLOAD + dp.OVERHEAD))
    got = [(int(f.msg_type), f.seq, f.payload) for f in out]
    want = [(int(t), s, bytes(pl)) for t, s, pl in frames]
    it = iter(got)
    assert all(w in it for w in want), f'lost frames: sent {want}, got {got}'  # subsequence
    assert all(_valid(f) for f in out)
