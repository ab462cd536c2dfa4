"""The host-rig serial protocol (`hardware/PROTOCOL.md`): COBS framing, CRC-16, the messages.

A frame is `COBS(header | payload | crc) 0x00`: header (8 bytes, little-endian) version u8, type
u8, seq u16, t_us u32 (the sender's microsecond clock); payload per message type, at most
`MAX_PAYLOAD` bytes; crc CRC-16/CCITT-FALSE of header and payload, u16. Byte 0 is the protocol
version in every version, so a host and a rig that disagree can still say so. Pure Python, no JAX:
the emulator, the runner and the vectors generator use it, and the C codec in `hardware/firmware/`
implements the same bytes (checked against `hardware/vectors/`).
"""

from __future__ import annotations

import binascii
import dataclasses
import enum
import math
import struct
from typing import Any, ClassVar

PROTOCOL_VERSION = 1
HEADER = struct.Struct("<BBHI")
CRC = struct.Struct("<H")
#: Largest payload: keeps a decoded frame within 255 bytes, so a rig needs one small buffer.
MAX_PAYLOAD = 255 - HEADER.size - CRC.size
#: Largest COBS-encoded frame, delimiter excluded (one overhead byte per 254 data bytes, plus one).
MAX_ENCODED = 255 + 255 // 254 + 1


class ProtocolError(ValueError):
    """A frame that cannot be decoded: bad COBS, bad CRC, short header, bad payload, or a payload
    carrying a non-finite float (no message of this protocol has a use for NaN or inf)."""


class Type(enum.IntEnum):
    """Message types (header byte 1)."""

    HELLO = 0x01  # host -> rig: who are you? (answered by INFO whatever the version)
    INFO = 0x02  # rig -> host: versions, sample period, limits, capabilities
    CONFIG = 0x03  # host -> rig: controller gains, muscle model, K, target, limits, samples, mode
    ARM = 0x04  # host -> rig: enable the valve and the watchdog; clears a latched fault
    START = 0x05  # host -> rig: run one step response of CONFIG's n_samples samples
    SAMPLE = 0x06  # rig -> host: one period's measurement and command
    STOP = 0x07  # host -> rig: end the run, valve to 0 (stays armed)
    VENT = 0x08  # host -> rig: valve to 0, exhaust open, disarm (the safe state)
    FAULT = 0x09  # rig -> host: a safety trip (reason), valve to 0, latched until ARM
    HEARTBEAT = 0x0A  # both ways: host keeps the watchdog fed; rig answers with its status
    ACK = 0x0B  # rig -> host: a command was accepted (status 0) or rejected (status != 0)
    PRESSURE = 0x0C  # host -> rig (host-in-the-loop mode): the pressure for one sample


class Fault(enum.IntEnum):
    """FAULT reasons (also ACK rejection statuses)."""

    NONE = 0
    WATCHDOG = 1  # no valid frame from the host within three periods
    SENSOR = 2  # the IMU did not answer or gave a non-finite reading
    ANGLE_LIMIT = 3  # measured angle outside [angle_min, angle_max]
    VELOCITY_LIMIT = 4  # |measured velocity| > vel_max
    PRESSURE_LIMIT = 5  # a commanded pressure outside [0, u_max] or not finite
    BAD_CONFIG = 6  # CONFIG rejected (non-finite, out of the rig's limits, wrong length)
    BAD_STATE = 7  # command not allowed now (e.g. START before CONFIG/ARM)
    VERSION = 8  # frame with another protocol version


class Mode(enum.IntEnum):
    """Who computes the pressure each period."""

    RIG = 0  # the rig runs the SMC on its timer (the paper's set-up)
    HOST = 1  # host-in-the-loop: the host sends PRESSURE each period


class RigState(enum.IntEnum):
    """The rig's state machine (HEARTBEAT reports it)."""

    IDLE = 0  # vented, not configured or not armed
    ARMED = 1  # configured and armed, valve at 0, watchdog running
    RUNNING = 2  # streaming SAMPLEs
    FAULTED = 3  # latched fault, valve at 0, until ARM


# SAMPLE flag bits
FLAG_SATURATED = 0x01  # eq 14 asked for a pressure outside [0, u_max]
FLAG_SINGULAR = 0x02  # |g(x)| < g_min: the controller saturated instead of dividing
FLAG_HOST_LATE = 0x04  # host-in-the-loop: no PRESSURE for the previous sample, last one held
FLAG_LAST = 0x08  # the last sample of the run (n_samples reached)


def crc16_ccitt(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, MSB first, no xor-out (check 0x29B1).

    `binascii.crc_hqx` is this CRC with the initial value as its argument (in C)."""
    return binascii.crc_hqx(data, crc)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: `data` without any 0x00 byte (delimiter not appended).

    Each run between zeros becomes a code byte (its length + 1) and the run; runs of 254 or more
    non-zero bytes are cut into 0xFF blocks, which imply no zero."""
    out = bytearray()
    for run in bytes(data).split(b"\x00"):
        while len(run) >= 254:
            out += b"\xff" + run[:254]
            run = run[254:]
        out += bytes([len(run) + 1]) + run
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of `cobs_encode`; raises ProtocolError on a 0x00 byte or a code past the end."""
    if not data:
        raise ProtocolError("empty COBS frame")
    if 0 in data:
        raise ProtocolError("zero byte inside a COBS frame")
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if i + code > len(data):
            raise ProtocolError("COBS code runs past the end of the frame")
        out += data[i + 1 : i + code]
        i += code
        if code != 255 and i < len(data):
            out.append(0)
    return bytes(out)


@dataclasses.dataclass(frozen=True)
class Message:
    """Base of the payload classes: `FORMAT` is the struct layout, fields in the same order."""

    TYPE: ClassVar[Type]
    FORMAT: ClassVar[struct.Struct] = struct.Struct("<")

    def pack(self) -> bytes:
        return self.FORMAT.pack(*dataclasses.astuple(self))

    @classmethod
    def unpack(cls, payload: bytes) -> Message:
        if len(payload) != cls.FORMAT.size:
            raise ProtocolError(
                f"{cls.TYPE.name} payload has {len(payload)} bytes, expected {cls.FORMAT.size}"
            )
        return cls(*cls.FORMAT.unpack(payload))

    def nonfinite_field(self) -> str | None:
        """The name of the first float field that is NaN or infinite, or None."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, float) and not math.isfinite(value):
                return field.name
        return None


def message(type_: Type, layout: str | None):
    """Class decorator: a frozen dataclass message of type `type_` whose payload is the struct
    `layout` of its fields, in order."""

    def make(cls):
        cls.TYPE = type_
        if layout is not None:
            cls.FORMAT = struct.Struct(layout)
        return dataclasses.dataclass(frozen=True)(cls)

    return make


def _empty(name: str, type_: Type) -> type[Message]:
    """A message without payload (its meaning is in `Type`)."""
    namespace = {"TYPE": type_}
    return dataclasses.make_dataclass(name, [], bases=(Message,), frozen=True, namespace=namespace)


Hello = _empty("Hello", Type.HELLO)
Arm = _empty("Arm", Type.ARM)
Start = _empty("Start", Type.START)
Stop = _empty("Stop", Type.STOP)
Vent = _empty("Vent", Type.VENT)


@message(Type.INFO, "<BBBBIfffffHB")
class Info(Message):
    """Rig description. Angles in rad, velocity rad/s, pressure in the scenario's unit (kPa)."""

    protocol_version: int
    fw_major: int
    fw_minor: int
    fw_patch: int
    period_us: int
    u_max: float
    angle_min: float
    angle_max: float
    vel_max: float
    pwm_at_zero: float  # Y(0) of the pressure -> PWM polynomial (tells which map is flashed)
    pwm_max: int
    capabilities: int  # bit 0: host-in-the-loop mode


CAP_HOST_MODE = 0x01


@message(Type.CONFIG, None)  # the layout follows from the fields, below
class Config(Message):
    """Everything the rig's SMC step needs (eq 14) plus the run length and the mode.

    The float64 fields, in wire order: the controller's muscle model (eq 14 uses F0 F1 K0 K1 B0
    B1 only), the joint, the gains, the spring and the target, then the rig limits for this run.
    """

    F0: float
    F1: float
    K0: float
    K1: float
    B0: float
    B1: float
    m: float
    r: float
    FL: float
    M: float
    L: float
    g0: float
    C1: float
    C2: float
    C3: float
    k: float
    xd: float
    u_max: float
    angle_min: float
    angle_max: float
    vel_max: float
    g_min: float
    n_samples: int
    mode: int


#: CONFIG's float64 fields, in wire order (every field but the last two).
CONFIG_FLOATS = tuple(f.name for f in dataclasses.fields(Config) if f.type == "float")
Config.FORMAT = struct.Struct("<" + "d" * len(CONFIG_FLOATS) + "IB")


@message(Type.SAMPLE, "<IfffHB")
class Sample(Message):
    """One period: sample index i, measured angle (rad) and velocity (rad/s), pressure command."""

    index: int
    angle: float
    velocity: float
    pressure: float
    pwm: int
    flags: int


@message(Type.FAULT, "<Bf")
class FaultMsg(Message):
    """A safety trip: reason (`Fault`) and the offending value (angle, velocity, pressure, ...)."""

    reason: int
    value: float


@message(Type.HEARTBEAT, "<BBff")
class Heartbeat(Message):
    """Host -> rig: empty payload is allowed too; rig -> host: its state and last measurement."""

    state: int = 0
    fault: int = 0
    angle: float = 0.0
    velocity: float = 0.0


@message(Type.ACK, "<BHB")
class Ack(Message):
    """The answer to the host's command of type `acked_type`, sequence number `acked_seq`."""

    acked_type: int
    acked_seq: int
    status: int


@message(Type.PRESSURE, "<If")
class Pressure(Message):
    """Host-in-the-loop: the pressure to apply after sample `index` (scenario unit, kPa)."""

    index: int
    pressure: float


MESSAGES: dict[Type, type[Message]] = {cls.TYPE: cls for cls in Message.__subclasses__()}


@dataclasses.dataclass(frozen=True)
class Frame:
    """A decoded frame: header fields and the parsed message (None for an unknown version/type)."""

    version: int
    type: int
    seq: int
    t_us: int
    payload: bytes
    message: Message | None


def encode_frame(message: Message, seq: int, t_us: int = 0, version: int = PROTOCOL_VERSION):
    """The wire bytes of one frame, delimiter included."""
    return encode_raw(version, int(message.TYPE), seq, t_us, message.pack())


def encode_raw(version: int, type_: int, seq: int, t_us: int, payload: bytes) -> bytes:
    """Frame arbitrary header fields and payload (used for tests and the version handshake)."""
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = HEADER.pack(version, type_, seq & 0xFFFF, t_us & 0xFFFFFFFF) + payload
    return cobs_encode(body + CRC.pack(crc16_ccitt(body))) + b"\x00"


def decode_frame(encoded: bytes, finite: bool = True) -> Frame:
    """Decode one frame (COBS bytes without the delimiter); raises ProtocolError.

    A frame of another protocol version comes with `message=None` (its payload layout is unknown;
    INFO's first payload byte is the sender's version in every version). With `finite` (the
    host's default) a NaN or infinite float is a protocol error; the firmware decodes with
    `finite=False` and rejects such values in its handlers (ACK BAD_CONFIG, FAULT PRESSURE_LIMIT).
    """
    if len(encoded) > MAX_ENCODED:
        raise ProtocolError(f"frame of {len(encoded)} encoded bytes exceeds {MAX_ENCODED}")
    body = cobs_decode(encoded)
    if len(body) < HEADER.size + CRC.size:
        raise ProtocolError(f"frame of {len(body)} bytes is shorter than header + CRC")
    n_payload = len(body) - HEADER.size - CRC.size
    if n_payload > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {n_payload} bytes exceeds {MAX_PAYLOAD}")
    (crc,) = CRC.unpack(body[-CRC.size :])
    if crc16_ccitt(body[: -CRC.size]) != crc:
        raise ProtocolError("CRC mismatch")
    version, type_, seq, t_us = HEADER.unpack(body[: HEADER.size])
    payload = body[HEADER.size : -CRC.size]
    message = None
    if version == PROTOCOL_VERSION and type_ in MESSAGES.keys():
        cls = MESSAGES[Type(type_)]
        message = Heartbeat() if cls is Heartbeat and not payload else cls.unpack(payload)
        bad = message.nonfinite_field() if finite else None
        if bad is not None:
            raise ProtocolError(f"non-finite {bad} in {cls.TYPE.name}")
    return Frame(version, type_, seq, t_us, payload, message)


class Decoder:
    """Splits a byte stream into frames at 0x00 and decodes them; counts what it had to drop.

    `feed(data)` returns the frames completed by `data`; `errors` counts undecodable frames (CRC,
    COBS, length, a non-finite float unless `finite=False`: see `decode_frame`), `dropped_bytes`
    the bytes they held, `last_error` says what was wrong with the last one. Frames longer than
    `MAX_ENCODED` are discarded as noise without buffering them.
    """

    def __init__(self, finite: bool = True) -> None:
        self.finite = finite
        self._buffer = bytearray()
        self._overflow = False
        self.errors = 0
        self.dropped_bytes = 0
        self.last_error: str | None = None

    def feed(self, data: bytes) -> list[Frame]:
        *ended, tail = data.split(b"\x00")
        frames = [f for f in map(self._end, ended) if f is not None]
        self._append(tail)
        return frames

    def _append(self, piece: bytes) -> None:
        if self._overflow or len(self._buffer) + len(piece) > MAX_ENCODED:
            self.dropped_bytes += len(piece) + (0 if self._overflow else len(self._buffer))
            self._overflow = True
            self._buffer.clear()
        else:
            self._buffer += piece

    def _end(self, piece: bytes) -> Frame | None:
        """The frame that `piece` and a delimiter complete (None for nothing or a bad frame)."""
        self._append(piece)
        raw, oversized = bytes(self._buffer), self._overflow
        self._buffer.clear()
        self._overflow = False
        try:
            if oversized:
                raise ProtocolError("oversized frame")
            return decode_frame(raw, self.finite) if raw else None
        except ProtocolError as exc:
            self.errors += 1
            self.dropped_bytes += len(raw)
            self.last_error = str(exc)
            return None


def describe(message: Message) -> dict[str, Any]:
    """A message as a plain dict (for logs and the vectors file)."""
    return {"type": message.TYPE.name, **dataclasses.asdict(message)}
