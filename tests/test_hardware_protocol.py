"""The Python codec: known answers, the shared vectors, and hypothesis fuzzing."""

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pamjax.hardware import _protocol as P

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "hardware/vectors/protocol_vectors.json").read_text()
)


def test_crc_known_answer():
    assert P.crc16_ccitt(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE check value
    assert P.crc16_ccitt(b"") == 0xFFFF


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
    st.floats(width=32, allow_nan=False),
    st.floats(width=32, allow_nan=False),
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
    wire = P.encode_raw(2, int(P.Type.INFO), 0, 0, bytes([2]) + bytes(30))
    frame = P.decode_frame(wire[:-1])
    assert frame.version == 2 and frame.message is None and frame.payload[0] == 2


def test_oversized_frame_is_dropped_and_counted():
    dec = P.Decoder()
    good = P.encode_frame(P.Stop(), 1)
    assert dec.feed(b"\x01" * 1000 + b"\x00" + good) and dec.errors == 1
