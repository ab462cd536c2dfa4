"""The run loop: the board against the wall clock and the host's pseudo-terminal.

Emulated time runs `scale` times faster than wall time at most (1: real time); when the
firmware sleeps (WFI) time jumps to the next event instead of executing, and the loop waits on
the pty until the wall clock catches up. The frames crossing the line are decoded on the side,
for two things a rig has physically: the spring and load the host's CONFIG names are the ones
installed (unless fixed by option), and the `stall` fault (the core stops, as in a hung loop
with interrupts off) counts the SAMPLEs sent.
"""

from __future__ import annotations

import select
import time

from .. import _protocol as P
from ._bus import ModelError

SLICE = 2000  # instructions per emu_start: the interrupt latency bound (12 us at 168 MHz)
STALL_AFTER_SAMPLES = 20


class Runner:
    def __init__(self, board, pty, scale: float):
        self.board, self.pty, self.scale = board, pty, scale
        self.rx = P.Decoder(finite=False)
        self.tx = P.Decoder(finite=False)
        self.samples = 0
        self.instructions = 0
        self.stopped = False

    def stop(self) -> None:
        """End `run` at the next slice (safe from a signal handler)."""
        self.stopped = True

    def _host_in(self, data: bytes) -> None:
        self.board.usart.receive(data)
        for f in self.rx.feed(data):
            if isinstance(f.message, P.Config):
                self.board.plant.configured(f.message.k, f.message.M)

    def _host_out(self) -> None:
        out = self.board.usart.out
        if not out:
            return
        for f in self.tx.feed(bytes(out)):
            if f.type == P.Type.SAMPLE:
                self.samples += 1
                if self.board.fault == "stall" and self.samples == STALL_AFTER_SAMPLES:
                    self.board.stalled = True
        self.pty.write(out)

    def run(self, until_s: float | None = None) -> None:
        """Until `until_s` of emulated time (None: forever) or a `ModelError`."""
        board, tb = self.board, self.board.tb
        wall0 = time.monotonic()
        while (until_s is None or tb.now < until_s) and not self.stopped:
            wall = (time.monotonic() - wall0) * self.scale
            if board.idle():
                t_next = board.next_event()
                if until_s is not None:
                    t_next = min(t_next, until_s)
                self._wait((t_next - wall) / self.scale)
                wall = (time.monotonic() - wall0) * self.scale
                board.idle_to(min(t_next, max(wall, tb.now)))
                self._receive()
            else:
                if tb.now > wall:
                    self._wait((tb.now - wall) / self.scale)
                self._receive()
                before = tb.cycles
                board.run_slice(SLICE)
                self.instructions += tb.cycles - before
            self._host_out()
            if board.error:
                raise board.error

    def report(self, out) -> None:
        """One stderr line: emulated time, instructions, resets, what the models saw misused."""
        b = self.board
        resets = ", ".join(f"{cause} at {t:.3f} s" for t, cause in b.resets)
        misuses = b.i2c.misuses[:1] + b.usart.misuses[:1]
        print(
            f"rehost: {b.tb.now:.3f} s emulated, {self.instructions} instructions, resets: "
            f"{resets}" + (f"; misuse: {misuses}" if misuses else ""),
            file=out,
            flush=True,
        )

    def _wait(self, seconds: float) -> None:
        if seconds > 0:
            select.select([self.pty.master], [], [], seconds)

    def _receive(self) -> None:
        data = self.pty.read()
        if data:
            self._host_in(data)


__all__ = ["ModelError", "Runner"]
