"""The serial link to a rig: pyserial's `serial_for_url`, framing, counters, clear errors.

`open_link(url)` opens a local port (`/dev/ttyUSB0`, a pty), or any pyserial URL (`spy://...` to
log the traffic, `loop://`, `socket://`), exclusively, and turns the usual failures into one-line
`InputError`s (exit code 2): a missing port, permission denied (the user is not in the `dialout`
group), a port another program holds. Once open, a failing read or write is a lost link
(`LinkLost`, a `RunFailed`: exit code 1).
"""

from __future__ import annotations

import errno

import serial

from .._errors import InputError, RunFailed
from . import _protocol as P


class LinkLost(RunFailed):
    """The port went away mid-run (unplugged, the rig reset, the emulator exited)."""


def _open_error(url: str, exc: Exception, baudrate: int) -> InputError:
    code = getattr(exc, "errno", None)
    text = str(exc)
    if isinstance(exc, OverflowError) or "baud" in text.lower():
        return InputError(f"cannot open serial port {url} at {baudrate} baud: {text}")
    if code == errno.ENOENT or "No such file" in text:
        return InputError(
            f"serial port not found: {url} (is the rig plugged in? try `ls /dev/tty*`)"
        )
    if code in (errno.EACCES, errno.EPERM) or "Permission denied" in text:
        return InputError(
            f"permission denied on {url}: add yourself to the dialout group "
            "(`sudo usermod -aG dialout $USER`, then log in again)"
        )
    if code in (errno.EBUSY, errno.EAGAIN) or "exclusively lock" in text or "busy" in text.lower():
        return InputError(
            f"serial port busy: {url} is held by another program (close it and retry)"
        )
    if code == errno.EISDIR:
        return InputError(f"not a serial port: {url} is a directory")
    return InputError(f"cannot open serial port {url}: {text.splitlines()[0] if text else exc!r}")


class Link:
    """A framed, counted connection to a rig.

    `send(message)` frames it with the host's sequence number; `poll(timeout)` returns the frames
    that arrived (waiting up to `timeout` s for the first byte). Counters: `crc_errors`
    (undecodable frames), `garbage_bytes` (bytes they held), `seq_gaps` (rig frames missing by
    sequence number), `frames_in`, `frames_out`.
    """

    def __init__(self, port: serial.SerialBase, url: str):
        self.port = port
        self.url = url
        self.decoder = P.Decoder()
        self.seq = 0
        self.rig_seq: int | None = None
        self.seq_gaps = 0
        self.frames_in = 0
        self.frames_out = 0
        self.bytes_in = 0
        self._lost: LinkLost | None = None

    @property
    def crc_errors(self) -> int:
        return self.decoder.errors

    @property
    def garbage_bytes(self) -> int:
        return self.decoder.dropped_bytes

    @property
    def last_error(self) -> str | None:
        """What was wrong with the last undecodable frame (None if there was none)."""
        return self.decoder.last_error

    def errors_text(self) -> str:
        """The link's damage in words: "3 bad frame(s) on the link, last: CRC mismatch"."""
        n = self.crc_errors
        return f"{n} bad frame(s) on the link" + (f", last: {self.last_error}" if n else "")

    def send(self, message: P.Message, t_us: int = 0) -> int:
        """Frame and write `message`; returns the sequence number it went out with.

        A message with a non-finite float is never sent (the rig would reject it, or worse): that
        is a `RunFailed` naming the field.
        """
        bad = message.nonfinite_field()
        if bad is not None:
            raise RunFailed(
                f"refusing to send {message.TYPE.name} with a non-finite {bad} "
                f"({getattr(message, bad)})"
            )
        seq = self.seq
        self.write(P.encode_frame(message, seq, t_us))
        self.seq = (self.seq + 1) & 0xFFFF
        self.frames_out += 1
        return seq

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkLost(f"link to {self.url} lost while writing: {exc}") from None

    def poll(self, timeout: float) -> list[P.Frame]:
        """Frames received within `timeout` s (returns as soon as some bytes arrived).

        A link that fails after some bytes arrived returns their frames first and raises
        `LinkLost` on the next call, so that no sample that made it across is dropped.
        """
        if self._lost is not None:
            raise self._lost
        data = b""
        try:
            if self.port.timeout != timeout:  # pyserial reconfigures the tty on every change
                self.port.timeout = timeout
            data = self.port.read(1)
            waiting = self.port.in_waiting if data else 0
            if waiting:
                data += self.port.read(waiting)  # already buffered: returns at once
        except (serial.SerialException, OSError, TypeError) as exc:
            # (TypeError: pyserial on a pty whose other side closed mid-read.)
            self._lost = LinkLost(f"link to {self.url} lost: {exc}")
            if not data:
                raise self._lost from None
        self.bytes_in += len(data)
        frames = self.decoder.feed(data) if data else []
        for frame in frames:
            self.frames_in += 1
            if self.rig_seq is not None and frame.version == P.PROTOCOL_VERSION:
                self.seq_gaps += (frame.seq - self.rig_seq - 1) & 0xFFFF
            self.rig_seq = frame.seq
        return frames

    def reset(self) -> None:
        """Forget stale input (a real line holds whatever the rig said before we opened it)."""
        try:
            self.port.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise LinkLost(f"link to {self.url} lost: {exc}") from None
        self.decoder = P.Decoder()
        self.rig_seq = None

    def close(self) -> None:
        try:
            self.port.close()
        except (serial.SerialException, OSError):
            pass

    def stats(self) -> dict:
        """The counters, under their names (validate.json's `link`)."""
        names = ("frames_in", "frames_out", "bytes_in", "crc_errors", "garbage_bytes", "seq_gaps")
        return {name: getattr(self, name) for name in names}


def open_link(url: str, baudrate: int = 115200) -> Link:
    """Open `url` exclusively with pyserial's `serial_for_url`; InputError on the usual failures."""
    if not url:
        raise InputError("--port is empty: give a serial port (/dev/ttyUSB0) or a pyserial URL")
    try:
        port = serial.serial_for_url(url, baudrate=baudrate, timeout=0.05, exclusive=True)
    except TypeError:  # a URL handler without the `exclusive` option
        port = _open_plain(url, baudrate)
    except _OPEN_ERRORS as exc:
        raise _open_error(url, exc, baudrate) from None
    return Link(port, url)


#: What pyserial raises for a port it cannot open (OverflowError: a baud rate past a C int).
_OPEN_ERRORS = (serial.SerialException, OSError, ValueError, OverflowError)


def _open_plain(url: str, baudrate: int):
    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=0.05)
    except _OPEN_ERRORS as exc:
        raise _open_error(url, exc, baudrate) from None
