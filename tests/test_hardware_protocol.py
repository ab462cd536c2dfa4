"""The Python codec: known answers, the shared vectors, and hypothesis fuzzing."""

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pamjax.hardware import _protocol as P
from pamjax.hardware import _wire as W

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "hardware/vectors/protocol_vectors.json").read_text()
)


def test_crc_known_answer():
    assert P.crc16_ccitt(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE check value
    assert P.crc16_ccitt(b"") == 0xFFFF


def _crc_bitwise(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE written out bit by bit (the codec uses binascii.crc_hqx)."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.integers(0, 0xFFFF))
def test_crc_is_the_bitwise_crc(data, init):
    assert P.crc16_ccitt(data, init) == _crc_bitwise(data, init)


def test_cobs_known_answers():
    assert P.cobs_encode(b"") == b"\x01"
    assert P.cobs_encode(b"\x00") == b"\x01\x01"
    assert P.cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    assert P.cobs_encode(bytes(range(1, 255))) == b"\xff" + bytes(range(1, 255)) + b"\x01"


def test_python_matches_the_vectors():
    for v in VECTORS["crc"]:
        assert P.crc16_ccitt(bytes.fromhex(v["data"])) == v["crc"]
    for v in VECTORS["cobs"]:
        assert P.cobs_encode(bytes.fromhex(v["raw"])).hex() == v["encoded"]
        assert P.cobs_decode(bytes.fromhex(v["encoded"])).hex() == v["raw"]
    for v in VECTORS["frames"]:
        frame = P.decode_frame(bytes.fromhex(v["wire"])[:-1])
        assert (frame.type, frame.seq, frame.t_us, frame.payload.hex()) == (
            v["type_code"],
            v["seq"],
            v["t_us"],
            v["payload"],
        )
        assert P.encode_frame(frame.message, v["seq"], v["t_us"]).hex() == v["wire"]
    for v in VECTORS["bad_frames"]:
        with pytest.raises(P.ProtocolError):
            P.decode_frame(bytes.fromhex(v["encoded"]))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_cobs_round_trip_and_no_zeros(data):
    encoded = P.cobs_encode(data)
    assert 0 not in encoded
    assert len(encoded) <= len(data) + len(data) // 254 + 1
    assert P.cobs_decode(encoded) == data


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_decode_never_crashes_on_garbage(data):
    # Garbage either decodes to a frame (CRC by chance) or raises ProtocolError; nothing else.
    try:
        P.decode_frame(data)
    except P.ProtocolError:
        pass


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(width=32, allow_nan=False, allow_infinity=False),
    st.floats(width=32, allow_nan=False, allow_infinity=False),
    st.floats(0, 200, width=32), st.integers(0, 1000), st.integers(0, 255),
    st.integers(0, 0xFFFF), st.integers(0, 2**32 - 1),
)  # fmt: skip
def test_sample_frame_round_trip(index, angle, velocity, pressure, pwm, flags, seq, t_us):
    msg = P.Sample(index, angle, velocity, pressure, pwm, flags)
    wire = P.encode_frame(msg, seq, t_us)
    assert wire.endswith(b"\x00") and wire.count(0) == 1
    (frame,) = P.Decoder().feed(wire)
    assert frame.message == msg and frame.seq == seq and frame.t_us == t_us


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 0xFFFF), min_size=1, max_size=8),
    st.binary(max_size=200),
    st.integers(0, 7),
)
def test_decoder_recovers_after_noise_and_single_byte_damage(seqs, noise, damage):
    # Noise between frames and one damaged frame cost exactly that frame, never the others.
    frames = [P.encode_frame(P.Heartbeat(1, 0, 0.5, 0.0), s) for s in seqs]
    stream = bytearray(noise + b"\x00")
    bad = damage % len(frames)
    for i, f in enumerate(frames):
        f = bytearray(f)
        if i == bad:
            f[len(f) // 2] ^= 0x10 if f[len(f) // 2] != 0x10 else 0x20
        stream += f
    dec = P.Decoder()
    got = dec.feed(bytes(stream))
    good = [s for i, s in enumerate(seqs) if i != bad]
    assert [f.seq for f in got if f.message == P.Heartbeat(1, 0, 0.5, 0.0)] == good
    assert dec.errors >= 1


def test_other_version_is_reported_not_parsed():
    wire = P.encode_raw(9, int(P.Type.INFO), 0, 0, bytes([9]) + bytes(30))
    frame = P.decode_frame(wire[:-1])
    assert frame.version == 9 and frame.message is None and frame.payload[0] == 9


def test_oversized_frame_is_dropped_and_counted():
    dec = P.Decoder()
    good = P.encode_frame(P.Stop(), 1)
    assert dec.feed(b"\x01" * 1000 + b"\x00" + good) and dec.errors == 1


def _float_fields(cls):
    """(name, width) of each float field of a message class, from the wire table."""
    fields = W.MESSAGES[cls.TYPE.name].fields
    return [(name, int(kind[1:])) for name, kind in fields if kind in ("f32", "f64")]


WITH_FLOATS = [cls for cls in P.MESSAGES.values() if _float_fields(cls)]


@st.composite
def _messages_with_any_floats(draw):
    """A message of every type that has floats, with floats drawn from all of them: NaN, +-inf,
    subnormals, signed zeros; the integer fields within their struct ranges."""
    cls = draw(st.sampled_from(WITH_FLOATS))
    floats = dict(_float_fields(cls))
    values = {}
    for name, kind in W.MESSAGES[cls.TYPE.name].fields:
        if name in floats:
            values[name] = draw(st.floats(width=floats[name], allow_nan=True))
        else:
            values[name] = draw(st.integers(0, 2 ** int(kind[1:]) - 1))
    return cls(**values)


@settings(max_examples=400, deadline=None)
@given(_messages_with_any_floats(), st.integers(0, 0xFFFF))
def test_decoded_frames_never_carry_non_finite_floats(message, seq):
    wire = P.encode_frame(message, seq)  # the codec itself frames anything (the emulator's faults)
    dec = P.Decoder()
    frames = dec.feed(wire)
    finite = all(math.isfinite(getattr(message, n)) for n, _ in _float_fields(type(message)))
    for frame in frames:
        for name, _ in _float_fields(type(frame.message)):
            assert math.isfinite(getattr(frame.message, name))
    # A non-finite value costs the frame, counted like a CRC error, and says which field.
    assert (len(frames), dec.errors) == ((1, 0) if finite else (0, 1))
    if not finite:
        assert dec.last_error.startswith("non-finite ") and message.TYPE.name in dec.last_error
        # The firmware's view (finite=False) still decodes it: its handlers reject the value.
        assert P.Decoder(finite=False).feed(wire)[0].message.nonfinite_field() is not None


def test_decode_frame_enforces_the_payload_limit():
    # A body one byte over the 255-byte limit, with a valid CRC: rejected by decode_frame itself,
    # not only by the stream Decoder's length cut.
    body = P.HEADER.pack(1, int(P.Type.INFO), 0, 0) + bytes(P.MAX_PAYLOAD + 1)
    encoded = P.cobs_encode(body + P.CRC.pack(P.crc16_ccitt(body)))
    assert len(encoded) <= P.MAX_ENCODED
    with pytest.raises(P.ProtocolError, match="exceeds"):
        P.decode_frame(encoded)
    with pytest.raises(P.ProtocolError, match="exceeds"):
        P.decode_frame(b"\x01" * (P.MAX_ENCODED + 1))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.binary(max_size=40), st.integers(0, 0xFFFF)), min_size=1, max_size=10),
    st.lists(st.integers(1, 64), min_size=1, max_size=20),
)
def test_bytes_fuzzed_on_the_line_split_anywhere(pieces, chunks):
    # Random bytes (each ended by a delimiter, as the host's 0x00 ends a partial frame) between
    # valid frames, fed in chunks of random sizes: every valid frame comes through, in order, and
    # nothing but frames and counted errors ever comes out.
    stream = bytearray()
    expected = []
    for noise, seq in pieces:
        stream += noise + b"\x00"
        stream += P.encode_frame(P.Sample(seq, 0.25, -1.0, 12.5, 700, 0), seq)
        expected.append(seq)
    dec, got, i = P.Decoder(), [], 0
    while i < len(stream):
        size = chunks[len(got) % len(chunks)]
        got += dec.feed(bytes(stream[i : i + size]))
        i += size
    good = [f.seq for f in got if f.message == P.Sample(f.seq, 0.25, -1.0, 12.5, 700, 0)]
    assert good == expected
    assert all(math.isfinite(f.message.angle) for f in got if isinstance(f.message, P.Sample))
