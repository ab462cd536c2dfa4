"""`python -m pamjax.hardware.emulator`: a stand-in rig on a pseudo-terminal.

Opens a pty, prints `PORT <path>` as its first line (flushed), and serves the rig protocol
(`hardware/PROTOCOL.md`) on it until stopped (SIGINT/SIGTERM) or until `--disconnect-at`: the
firmware state machine of `_firmware.py`, the plant of the emulator's own scenario (`--preset`,
`--config`, `--set`: the *true* muscle, which may differ from the host's model) and the
non-idealities of `_physics.py` (`--rig ideal|paper-rig`, or each one by flag).

`--time-scale X` runs X times faster than real time (the rig's clock and timestamps still count
35 ms periods), so tests run whole experiments in a fraction of a second. Fault injection:
`--drop-at N`, `--corrupt-at N` (one byte of SAMPLE N), `--stall-at N` (falls silent after N
SAMPLEs), `--disconnect-at N` (closes the pty after N SAMPLEs), `--sensor-fail-at N` (IMU failure at
SAMPLE N), `--nan-at N` (SAMPLE N carries a NaN angle); `--garbage N` writes N random bytes before
it answers; `--not-a-rig` only ever writes garbage; `--protocol-version V` emulates firmware that
speaks another version. `--log FILE` appends every frame it receives as a JSON line (tests check
that VENT arrived). Every option is checked before the port opens: a bad value is exit 2 with
one line on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import fcntl
import os
import select
import signal
import struct
import sys
import termios
import time
import tty

import numpy as np

from ..._errors import InputError
from ...cli._common import (
    Parser,
    add_scenario_options,
    check_rig_reading,
    int_in,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    scenario_from_args,
    seed,
)
from .. import _protocol as P
from .._realtime import freeze_heap
from ._firmware import EmulatedRig, Faults
from ._physics import DELAY_SLOTS, RIG_FITS, RIG_PRESETS, RigParams

#: Time scales the emulator can keep: one period costs it about 0.2 ms of CPU, so above 100x
#: (0.35 ms periods) it falls behind; below 0.01x a period is minutes long.
TIME_SCALE_RANGE = (0.01, 100.0)
FAULT_FLAGS = ("drop-at", "corrupt-at", "stall-at", "disconnect-at", "sensor-fail-at", "nan-at")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m pamjax.hardware.emulator", description=__doc__.split("\n")[0])
    add_scenario_options(p)  # the emulated plant's scenario
    p.add_argument(
        "--rig", default="ideal", choices=sorted(RIG_PRESETS), help="non-ideality preset"
    )
    for name in RigParams._fields:
        p.add_argument(
            "--" + name.replace("_", "-"),
            type=non_negative_float,
            metavar="X",
            help=f"override {name} (>= 0)",
        )
    low, high = TIME_SCALE_RANGE
    p.add_argument(
        "--time-scale",
        type=positive_float,
        default=1.0,
        help=f"run X times faster than real time ({low:g} to {high:g})",
    )
    p.add_argument(
        "--seed",
        type=seed,
        default=0,
        help="sensor-noise and garbage PRNG seed",
    )
    p.add_argument(
        "--protocol-version",
        type=int_in(0, 255, "protocol version (0 to 255)"),
        default=P.PROTOCOL_VERSION,
    )
    p.add_argument(
        "--spring-k", type=positive_float, help="the installed spring (N/m); default: CONFIG's k"
    )
    p.add_argument(
        "--load-kg", type=non_negative_float, help="the installed load (kg); default: CONFIG's M"
    )
    for name in FAULT_FLAGS:
        p.add_argument("--" + name, type=non_negative_int, metavar="N")
    p.add_argument(
        "--garbage",
        type=int_in(0, 10**6, "byte count (0 to 1e6)"),
        default=0,
        metavar="N",
        help="random bytes before answering",
    )
    p.add_argument(
        "--watchdog-periods",
        type=positive_int,
        metavar="N",
        help="silent 35 ms periods of wall time that trip the watchdog, in place of each "
        "CONFIG's watchdog_s (for a loaded test host)",
    )
    p.add_argument("--not-a-rig", action="store_true", help="only ever write random bytes")
    p.add_argument("--log", metavar="FILE", help="append received frames as JSON lines")
    return p


def rig_from_args(args, plant) -> RigParams:
    """The preset with the flags' overrides, within what the rig model can represent."""
    rig = RIG_PRESETS[args.rig]
    changes = {n: getattr(args, n) for n in RigParams._fields if getattr(args, n) is not None}
    rig = rig._replace(**changes)
    limits = {
        "dead_time": (
            (DELAY_SLOTS - 1) * plant.T,
            f"the delay line's {DELAY_SLOTS - 1} periods",
            "s",
        ),
        "dead_zone": (0.99 * float(plant.u_max), "0.99 u_max", "kPa"),
        "supply_deficit": (float(plant.u_max), "u_max", "kPa"),
    }
    for name, (limit, what, unit) in limits.items():
        if getattr(rig, name) > limit:
            flag = "--" + name.replace("_", "-")
            raise InputError(f"{flag} {getattr(rig, name):g} exceeds {what} ({limit:g} {unit})")
    return rig


def _open_pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)  # no echo, no line editing, no ^C -> SIGINT: the line carries binary frames
    # Non-blocking writes: with no host listening, bytes are dropped, as a UART would.
    fcntl.fcntl(master, fcntl.F_SETFL, fcntl.fcntl(master, fcntl.F_GETFL) | os.O_NONBLOCK)
    return master, slave, os.ttyname(slave)


def _write(master: int, data: bytearray) -> None:
    try:
        n = os.write(master, bytes(data))
    except BlockingIOError:
        n = len(data)  # nobody is reading: the bytes are lost
    except OSError as exc:
        if exc.errno not in (errno.EIO, errno.EAGAIN):
            raise
        n = len(data)
    del data[:n]


def _drain(slave: int, limit_s: float = 3.0) -> None:
    """Wait (up to `limit_s`) until the host has read every byte we wrote: what the rig sent before
    the "cable" is pulled must reach the host, as it would have on a real line."""
    deadline = time.monotonic() + limit_s
    empty = 0
    # The kernel moves pty bytes to the reader's queue asynchronously, so an empty queue only
    # counts after it has stayed empty a while.
    while time.monotonic() < deadline and empty < 5:
        time.sleep(0.01)
        pending = struct.unpack("i", fcntl.ioctl(slave, termios.FIONREAD, b"\0\0\0\0"))[0]
        empty = empty + 1 if pending == 0 else 0


def serve(
    rig: EmulatedRig, master: int, period_s: float, rng, garbage: int, not_a_rig: bool
) -> None:
    """The I/O loop: bytes in -> rig.feed, a tick every `period_s` of wall time, bytes out."""
    pending_garbage = garbage
    next_tick = time.monotonic() + period_s
    while not rig.disconnected:
        timeout = max(0.0, next_tick - time.monotonic())
        readable, _, _ = select.select([master], [], [], timeout)
        if readable:
            try:
                data = os.read(master, 4096)
            except OSError as exc:
                if exc.errno != errno.EIO:  # EIO: no host has the port open right now
                    raise
                data = b""
                time.sleep(min(period_s, 0.01))
            if data and not not_a_rig:
                if pending_garbage:
                    rig.outbox[:0] = rng.integers(0, 256, pending_garbage, dtype=np.uint8).tobytes()
                    pending_garbage = 0
                rig.feed(data)
        now = time.monotonic()
        if now >= next_tick:
            if not_a_rig:
                rig.outbox += rng.integers(0, 256, 24, dtype=np.uint8).tobytes()
            else:
                rig.tick()
            # Late (descheduled)? Restart the schedule instead of bursting ticks: a burst would
            # give the host no chance to answer and trip the watchdog spuriously.
            next_tick = now + period_s if now - next_tick > period_s else next_tick + period_s
        if rig.outbox:
            _write(master, rig.outbox)


def _paper_rig_current(plant) -> bool:
    fit = RIG_FITS["paper-rig"]
    gains = fit.get("scenario_gains", {})
    same = all(
        abs(float(getattr(plant, n)) - v) <= 1e-9 * max(1.0, abs(v)) for n, v in gains.items()
    )
    return bool(gains) and same and plant.horizon == fit.get("horizon_s")


def _setup(argv):
    """Parse and check every option (InputError: exit 2 before the port opens)."""
    args = build_parser().parse_args(argv)
    low, high = TIME_SCALE_RANGE
    if not low <= args.time_scale <= high:
        raise InputError(
            f"--time-scale must be within [{low:g}, {high:g}], got {args.time_scale:g}"
        )
    plant = check_rig_reading(scenario_from_args(args), "the emulator")
    rig = rig_from_args(args, plant)
    faults = Faults(*(getattr(args, n.replace("-", "_")) for n in FAULT_FLAGS))
    try:
        log = open(args.log, "a") if args.log else None
    except OSError as exc:
        raise InputError(f"cannot open --log {args.log}: {exc.strerror or exc}") from None
    return args, plant, rig, faults, log


def main(argv=None) -> int:
    try:
        args, plant, rig_params, faults, log = _setup(argv)
    except InputError as exc:
        print(f"emulator: error: {exc}", file=sys.stderr)
        return 2
    rig = EmulatedRig(
        plant,
        rig_params,
        faults,
        seed=args.seed,
        protocol_version=args.protocol_version,
        spring_k=args.spring_k,
        load_kg=args.load_kg,
        log=log,
        watchdog_periods=args.watchdog_periods,
        time_scale=args.time_scale,
    )
    rig.warm_up()  # compile before announcing the port, so the first periods keep time
    freeze_heap()  # and no full collection of JAX's objects stalls a period later
    master, slave, path = _open_pty()
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, lambda *_: sys.exit(0))
    print(f"PORT {path}", flush=True)
    print(f"emulating rig {args.rig}: {dataclasses.asdict(faults)}", file=sys.stderr, flush=True)
    if args.rig == "paper-rig" and not _paper_rig_current(plant):
        print(
            "emulator: warning: paper-rig was fitted with other controller gains than this "
            "scenario's; re-run `python -m pamjax.hardware.fit_rig --write`",
            file=sys.stderr,
            flush=True,
        )
    try:
        serve(
            rig,
            master,
            plant.T / args.time_scale,
            np.random.default_rng(args.seed),
            args.garbage,
            args.not_a_rig,
        )
    except KeyboardInterrupt:
        pass
    finally:
        if rig.disconnected:
            _drain(slave)
        os.close(master)
        os.close(slave)
        if log:
            log.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
