"""`python -m pamjax.hardware.qemu`: the rig firmware itself, on QEMU's STM32F405, as a serial port.

    python -m pamjax.hardware.qemu [--elf PATH] [--rig ideal|paper-rig] [--time real|fast]
        [--seed N] [--watchdog-periods N] [--qemu PATH] [--preset P] [--config F.toml]
        [--set NAME=VALUE]

Starts `qemu-system-arm -M netduinoplus2` (an STM32F405) with the `BOARD=qemu` firmware build of
`hardware/firmware` (the default `--elf`; build it with `make -C hardware/firmware BOARD=qemu`),
USART1 on a pseudo-terminal, prints `PORT <path>` as its first line (flushed, like the emulator)
and serves until stopped. The joint is simulated on the MCU in double precision (the same
equations as pamjax); `--rig` loads the emulator's non-idealities into it (`ideal`: the simulation
itself). `--preset/--config/--set` give the simulated joint, as they give the emulator's: its
muscle (F0 F1 K0 K1 B0 B1, inflation damping) and build (m r FL L g0, u_max), which may differ from
the controller's model the host sends; the spring and the load are each CONFIG's. QEMU stops when
this launcher gets SIGTERM or SIGINT, when it exits or dies (the kernel sends QEMU SIGKILL when
its parent goes), and the launcher exits when QEMU does.

`--time real` (default): 35 ms periods in real time (QEMU's SysTick follows the host clock).
`--time fast`: FAST_SCALE periods per 35 ms of wall time. The rig's timestamps and INFO still
count 35 ms periods, so the host's analysis is unchanged, and its watchdog still trips after
105 ms of silence in wall time (3 x FAST_SCALE periods): a host answers in wall time, whatever
the rig's clock. A host-in-the-loop PRESSURE must then arrive within 35 / FAST_SCALE ms.

`--watchdog-periods N` (default 3, the firmware's): silent 35 ms periods of wall time before the
firmware's watchdog trips. Tests on a loaded machine give the host more; 3 is what a rig does.

Exit codes: 0 stopped by a signal; 1 QEMU failed or exited by itself; 2 bad input (a bad option
value, QEMU not installed, the firmware not built), one line on stderr.
"""

from __future__ import annotations

import argparse
import ctypes
import queue
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from .._errors import InputError
from .._inputs import read_input
from ..cli._common import (
    Parser,
    add_scenario_options,
    check_rig_reading,
    int_in,
    scenario_from_args,
    seed,
)
from ..model._scenario import Scenario
from .emulator._physics import RIG_PRESETS, RigParams

QEMU = "qemu-system-arm"
MACHINE = "netduinoplus2"
#: Where the firmware's QEMU board reads its launch parameters (port/qemu/board.c).
PARAMS_ADDR = 0x20020000
PARAMS_MAGIC = b"PJQM"
PARAMS_VERSION = 2
#: The simulated joint's fields in the parameter block (`plant_joint` in port/qemu/plant.h).
JOINT_FIELDS = ("F0", "F1", "K0", "K1", "B0", "B1", "m", "r", "FL", "L", "g0", "u_max")
FAST_SCALE = 5
PERIOD_S = 0.035  # PJ_PERIOD_US in the firmware
MAX_WATCHDOG = 1000  # QEMU_MAX_WATCHDOG in port/qemu/board.c
watchdog_periods = int_in(1, MAX_WATCHDOG, f"watchdog period count (1 to {MAX_WATCHDOG})")
TIME_SCALES = {"real": 1, "fast": FAST_SCALE}
PTY_LINE = re.compile(r"char device redirected to (\S+) \(label serial0\)")
START_TIMEOUT_S = 10.0
REPO = Path(__file__).resolve().parents[2]
DEFAULT_ELF = REPO / "hardware" / "firmware" / "build" / "qemu" / "firmware.elf"
INSTALL_HINT = "apt-get install -y --no-install-recommends qemu-system-arm"
BUILD_HINT = (
    "apt-get install -y --no-install-recommends gcc-arm-none-eabi libnewlib-arm-none-eabi, "
    "then make -C hardware/firmware BOARD=qemu"
)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m pamjax.hardware.qemu", description=__doc__.split("\n")[0])
    add_scenario_options(p)  # the simulated joint's scenario
    p.add_argument("--elf", metavar="PATH", help=f"firmware image (default: {DEFAULT_ELF})")
    p.add_argument(
        "--rig", default="ideal", choices=sorted(RIG_PRESETS), help="non-ideality preset"
    )
    p.add_argument("--time", default="real", choices=sorted(TIME_SCALES), help="time mode")
    p.add_argument("--seed", type=seed, default=0, metavar="N", help="sensor-noise seed")
    p.add_argument(
        "--watchdog-periods",
        type=watchdog_periods,
        default=3,
        metavar="N",
        help="silent 35 ms periods before the watchdog trips (3; more for a loaded host)",
    )
    p.add_argument("--qemu", default=QEMU, metavar="PATH", help=f"QEMU binary (default: {QEMU})")
    return p


def params_block(
    rig: RigParams, joint: Scenario, time_scale: int, watchdog: int, noise_seed: int
) -> bytes:
    """The QEMU board's launch parameters (`qemu_params` in port/qemu/board.c), little-endian."""
    fields = [float(getattr(rig, name)) for name in RigParams._fields]
    fields += [float(getattr(joint, name)) for name in JOINT_FIELDS]
    head = (PARAMS_VERSION, time_scale, watchdog, noise_seed, 0)
    return struct.pack(f"<4s5I{len(fields)}d", PARAMS_MAGIC, *head, *fields)


def joint_from_args(args) -> Scenario:
    """The simulated joint's scenario, checked against what the QEMU board simulates."""
    joint = check_rig_reading(scenario_from_args(args), "the QEMU board")
    if abs(joint.T - PERIOD_S) > 1e-12:
        raise InputError(
            f"the firmware's period is {PERIOD_S * 1e3:g} ms; the scenario has T = {joint.T:g} s"
        )
    if joint.damping != "inflation":
        raise InputError(
            f"the QEMU board simulates the inflation damping law only, not {joint.damping!r}"
        )
    return joint


def qemu_command(qemu: str, elf: Path, params: Path) -> list[str]:
    return [
        qemu,
        "-M",
        MACHINE,
        "-nodefaults",
        "-display",
        "none",
        "-kernel",
        str(elf),
        "-serial",
        "pty",
        "-device",
        f"loader,file={params},addr={PARAMS_ADDR:#x},force-raw=on",
    ]


def _resolve(args) -> tuple[str, Path]:
    qemu = shutil.which(args.qemu)
    if qemu is None:
        raise InputError(f"{args.qemu} not found: install QEMU ({INSTALL_HINT})")
    elf = Path(args.elf) if args.elf else DEFAULT_ELF
    if not elf.exists():
        how = "pass --elf or build it" if args.elf else "build it"
        raise InputError(f"firmware image {elf} not found: {how} ({BUILD_HINT})")
    image = read_input(elf, "firmware image", "record")
    # ELF magic, then e_machine (bytes 18-19, little-endian) 40 = ARM
    if image[:4] != b"\x7fELF" or image[18:20] != b"\x28\x00":
        raise InputError(f"{elf} is not an ARM ELF image (pass the firmware.elf of BOARD=qemu)")
    if not _whole_elf32(image):
        raise InputError(f"{elf} is a truncated ELF image (rebuild it: {BUILD_HINT})")
    return qemu, elf


def _whole_elf32(image: bytes) -> bool:
    """Whether a little-endian ELF32 image holds its header tables (program and section: the
    latter ends the file) and every loaded segment."""
    if len(image) < 52:
        return False
    fields = ((28, 4), (32, 4), (42, 2), (44, 2), (46, 2), (48, 2))
    phoff, shoff, phentsize, phnum, shentsize, shnum = (
        int.from_bytes(image[a : a + n], "little") for a, n in fields
    )
    if phentsize < 32 or max(phoff + phentsize * phnum, shoff + shentsize * shnum) > len(image):
        return False
    for i in range(phnum):
        h = image[phoff + i * phentsize : phoff + i * phentsize + 32]
        kind, offset, filesz = (int.from_bytes(h[a : a + 4], "little") for a in (0, 4, 16))
        if kind == 1 and offset + filesz > len(image):  # PT_LOAD
            return False
    return True


def _death_signal():
    """A preexec_fn that makes the kernel SIGKILL QEMU when the launcher dies, however it dies
    (Linux's PR_SET_PDEATHSIG); None elsewhere, where SIGTERM/SIGINT/exit still stop QEMU. The
    libc lookup happens here, in the parent: the child only makes the call."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    return lambda: prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG


def _pump(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


class _Stop(Exception):
    """SIGTERM or SIGINT arrived."""


def _on_signal(signum, frame):
    raise _Stop


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def serve(qemu: str, elf: Path, block: bytes) -> int:
    """Start QEMU, print PORT, relay QEMU's output to stderr until QEMU exits (1) or SIGTERM or
    SIGINT arrives (0); QEMU is stopped on every way out."""
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return _serve(qemu, elf, block)
    except _Stop:  # arrived before QEMU started
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _serve(qemu: str, elf: Path, block: bytes) -> int:
    with tempfile.TemporaryDirectory(prefix="pamjax-qemu-") as tmp:
        params = Path(tmp) / "params.bin"
        params.write_bytes(block)
        proc = pump = None
        try:
            proc = subprocess.Popen(
                qemu_command(qemu, elf, params),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                preexec_fn=_death_signal(),
            )
            lines: queue.Queue = queue.Queue()
            pump = threading.Thread(target=_pump, args=(proc.stdout, lines), daemon=True)
            pump.start()
            port = _wait_for_port(proc, lines)
            if port is None:
                return 1
            print(f"PORT {port}", flush=True)
            print(f"qemu: firmware {elf} on {MACHINE}", file=sys.stderr, flush=True)
            while (line := lines.get()) is not None:
                print(f"qemu: {line.rstrip()}", file=sys.stderr, flush=True)
            code = proc.wait()
            print(f"qemu: error: QEMU exited (status {code})", file=sys.stderr, flush=True)
            return 1
        except _Stop:
            return 0
        finally:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            if proc is not None:
                _stop(proc)
                if pump is not None:
                    pump.join(timeout=2)  # EOF once QEMU is gone
                proc.stdout.close()


def _wait_for_port(proc: subprocess.Popen, lines: queue.Queue) -> str | None:
    output = []
    while True:
        try:
            line = lines.get(timeout=START_TIMEOUT_S)
        except queue.Empty:
            print(
                f"qemu: error: no serial port from QEMU within {START_TIMEOUT_S:g} s",
                file=sys.stderr,
            )
            return None
        if line is None:
            text = " / ".join(s.strip() for s in output if s.strip()) or "no output"
            print(
                f"qemu: error: QEMU exited (status {proc.wait()}): {text}",
                file=sys.stderr,
            )
            return None
        match = PTY_LINE.search(line)
        if match:
            return match.group(1)
        output.append(line)


def main(argv=None) -> int:
    """Entry point; returns the exit code (module docstring)."""
    try:
        args = build_parser().parse_args(argv)
        joint = joint_from_args(args)
        qemu, elf = _resolve(args)
    except InputError as exc:
        print(f"qemu: error: {exc}", file=sys.stderr)
        return 2
    rig, scale = RIG_PRESETS[args.rig], TIME_SCALES[args.time]
    return serve(qemu, elf, params_block(rig, joint, scale, args.watchdog_periods, args.seed))


if __name__ == "__main__":
    sys.exit(main())
