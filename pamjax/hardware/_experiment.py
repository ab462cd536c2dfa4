"""The experiment runner: handshake, CONFIG, ARM, START, stream SAMPLEs to CSV, STOP, VENT.

`Experiment(link)` drives one rig through the protocol (`hardware/PROTOCOL.md`):

1. `handshake()`: drop stale input, send HELLO until INFO comes back (no boot banner is relied on;
   garbage on the line is skipped and counted). Another protocol version -> `InputError`.
2. `run_step(...)` for each target and repeat: CONFIG (scenario, K, target, limits, n_samples,
   mode) -> ACK, ARM -> ACK, wait until the joint rests (rig HEARTBEATs), START -> ACK, then each
   SAMPLE is written to the CSV and flushed before the next is read. The host answers each rig
   SAMPLE/HEARTBEAT with a HEARTBEAT (rig mode) or the PRESSURE for that sample (host-in-the-loop:
   the jitted `pamjax.smc` step), which keeps the rig's three-period watchdog fed on the rig's own
   clock. STOP after the last sample.
3. `vent()`: VENT -> ACK. The runner's caller vents on every exit path: a FAULT, a lost sample,
   a timeout, a lost link or Ctrl-C (`RunFailed`/`KeyboardInterrupt` propagate after the CSV has
   every sample that arrived).
"""

from __future__ import annotations

import csv
import dataclasses
import time
from collections.abc import Callable
from typing import IO

import jax
import numpy as np

from .._controller import smc
from .._errors import InputError, RunFailed
from .._plant import State
from .._scenario import Scenario
from . import _protocol as P
from ._link import Link

CSV_COLUMNS = (
    "step",
    "xd_rad",
    "repeat",
    "index",
    "t_s",
    "rig_t_us",
    "angle_rad",
    "velocity_rad_s",
    "pressure_kpa",
    "pwm",
    "flags",
    "host_t_s",
)

_host_smc = jax.jit(lambda x1, x2, k, s: smc(State(x1, x2), k, s).u)


@dataclasses.dataclass
class Timeouts:
    """Wall-clock limits (s); `sample` is the longest gap between SAMPLEs before an abort."""

    handshake: float = 3.0
    ack: float = 1.0
    sample: float = 1.0
    rest: float = 20.0


@dataclasses.dataclass
class RunLog:
    """One step response as the rig reported it (numpy arrays, sample order)."""

    step: int
    xd: float
    repeat: int
    t: np.ndarray
    angle: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    flags: np.ndarray
    rig_dt_ms: np.ndarray  # intervals between the rig's sample timestamps
    host_dt_ms: np.ndarray  # intervals between arrivals on the host
    host_late: int  # host-in-the-loop samples whose PRESSURE arrived too late


def _fault_name(reason: int) -> str:
    try:
        return P.Fault(reason).name
    except ValueError:
        return f"reason {reason}"


def fault_text(reason: int, value: float) -> str:
    return f"rig FAULT {_fault_name(reason)} (value {value:g})"


def config_message(
    scenario: Scenario, k: float, n_samples: int, mode: P.Mode, info: P.Info
) -> P.Config:
    """CONFIG for `scenario` (controller model, joint, gains, target) within the rig's limits."""
    muscle = scenario.controller_muscle()
    values = {n: float(getattr(muscle, n)) for n in ("F0", "F1", "K0", "K1", "B0", "B1")}
    for n in ("m", "r", "FL", "M", "L", "g0", "C1", "C2", "C3", "xd", "u_max"):
        values[n] = float(getattr(scenario, n))
    values.update(
        k=float(k),
        angle_min=float(info.angle_min),
        angle_max=float(info.angle_max),
        vel_max=float(info.vel_max),
        g_min=float(scenario.g_min),
    )
    if values["u_max"] > info.u_max * (1 + 1e-6):
        raise InputError(
            f"u_max = {values['u_max']:g} exceeds the rig's valve limit {info.u_max:g}"
        )
    if not info.angle_min < values["xd"] < info.angle_max:
        raise InputError(
            f"target xd = {values['xd']:g} rad is outside the rig's range "
            f"[{info.angle_min:g}, {info.angle_max:g}] rad"
        )
    return P.Config(**values, n_samples=int(n_samples), mode=int(mode))


class Experiment:
    """Protocol driver for one rig on `link` (see the module docstring)."""

    def __init__(self, link: Link, timeouts: Timeouts | None = None, max_lost: int = 0):
        self.link = link
        self.timeouts = timeouts or Timeouts()
        self.max_lost = max_lost
        self.info: P.Info | None = None
        self.rig_version: int | None = None
        self.lost_samples = 0
        self.vent_attempted = False
        self.vent_sent = False
        self.vent_acked = False
        self._pending: list[P.Frame] = []
        self._fault: str | None = None
        self._mode = P.Mode.RIG
        self._control: tuple | None = None

    # -- frames -----------------------------------------------------------------------------

    def _frames(self, timeout: float) -> list[P.Frame]:
        """Frames up to (not including) a FAULT; the FAULT is raised on the next call, after the
        caller has logged the SAMPLEs that came before it."""
        if self._fault is not None:
            raise RunFailed(self._fault)
        frames = self._pending + self.link.poll(timeout)
        self._pending = []
        for i, f in enumerate(frames):
            if f.type == P.Type.FAULT and isinstance(f.message, P.FaultMsg):
                self._fault = fault_text(f.message.reason, f.message.value)
                return frames[:i]
            if f.type == P.Type.HEARTBEAT and f.message is not None:
                self.link.send(P.Heartbeat())
        return frames

    def handshake(self) -> P.Info:
        """HELLO until INFO; InputError for a version mismatch, silence or a line of garbage."""
        self.link.reset()
        deadline = time.monotonic() + self.timeouts.handshake
        next_hello = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() >= next_hello:
                # A leading delimiter ends whatever partial frame the rig's decoder holds.
                self.link.write(b"\x00")
                self.link.send(P.Hello())
                next_hello = time.monotonic() + 0.25
            for f in self.link.poll(0.05):
                if f.type != P.Type.INFO:
                    continue
                version = f.payload[0] if f.payload else f.version
                if f.version != P.PROTOCOL_VERSION or version != P.PROTOCOL_VERSION:
                    raise InputError(
                        f"protocol version mismatch: the rig on {self.link.url} speaks v{version}, "
                        f"this pamjax speaks v{P.PROTOCOL_VERSION} (update the firmware or pamjax)"
                    )
                self.info = f.message
                self.rig_version = version
                return f.message
        if self.link.bytes_in:
            raise InputError(
                f"no pamjax rig answered on {self.link.url}: {self.link.bytes_in} bytes arrived, "
                "none "
                "a valid frame (wrong port, wrong baud rate, or other firmware?)"
            )
        raise InputError(
            f"no answer from {self.link.url} within {self.timeouts.handshake:g} s "
            "(is the rig powered and flashed with the pamjax firmware?)"
        )

    def command(self, message: P.Message) -> None:
        """Send a command, wait for its ACK; a rejection is bad input for CONFIG, else a failure."""
        seq = self.link.send(message)
        deadline = time.monotonic() + self.timeouts.ack
        while time.monotonic() < deadline:
            for f in self._frames(0.02):
                if (
                    f.type == P.Type.ACK
                    and isinstance(f.message, P.Ack)
                    and f.message.acked_seq == seq
                ):
                    if f.message.status == 0:
                        return
                    text = f"the rig rejected {message.TYPE.name}: {_fault_name(f.message.status)}"
                    if message.TYPE == P.Type.CONFIG:
                        raise InputError(text)
                    raise RunFailed(text)
                if f.type == P.Type.SAMPLE:
                    self._pending.append(f)
        raise RunFailed(
            f"no ACK for {message.TYPE.name} within {self.timeouts.ack:g} s (rig unresponsive)"
        )

    # -- runs -------------------------------------------------------------------------------

    def wait_rest(self, x0: float, tol_angle: float = 0.01, tol_velocity: float = 0.05) -> None:
        """Until three rig HEARTBEATs in a row report the joint at rest near `x0`."""
        calm = 0
        deadline = time.monotonic() + self.timeouts.rest
        while time.monotonic() < deadline:
            for f in self._frames(0.05):
                if f.type == P.Type.HEARTBEAT and isinstance(f.message, P.Heartbeat):
                    hb = f.message
                    at_rest = abs(hb.angle - x0) < tol_angle and abs(hb.velocity) < tol_velocity
                    calm = calm + 1 if at_rest else 0
                    if calm >= 3:
                        return
        raise RunFailed(f"the joint did not come to rest within {self.timeouts.rest:g} s")

    def run_step(
        self,
        scenario: Scenario,
        k: float,
        writer: csv.writer,
        fh: IO[str],
        step: int,
        repeat: int,
        mode: P.Mode = P.Mode.RIG,
        on_sample: Callable[[P.Sample], None] | None = None,
    ) -> RunLog:
        """One step response of `scenario.n_steps + 1` samples, each logged and flushed."""
        n_samples = scenario.n_steps + 1
        if mode == P.Mode.HOST:
            if not self.info.capabilities & P.CAP_HOST_MODE:
                raise InputError("this rig's firmware has no host-in-the-loop mode")
            _host_smc(0.0, 0.0, float(k), scenario).block_until_ready()  # compile before START
        self.command(config_message(scenario, k, n_samples, mode, self.info))
        self.command(P.Arm())
        self.wait_rest(float(scenario.x1_0))
        self.command(P.Start())
        rows: list[tuple] = []
        arrivals: list[float] = []
        late = 0
        expected = 0
        last_frame = time.monotonic()
        while expected < n_samples:
            frames = self._frames(0.02)
            now = time.monotonic()
            samples = [
                f for f in frames if f.type == P.Type.SAMPLE and isinstance(f.message, P.Sample)
            ]
            if not samples and now - last_frame > self.timeouts.sample:
                raise RunFailed(
                    f"the rig stopped sending samples: none for {self.timeouts.sample:g} s "
                    f"after sample {expected - 1} (rig stalled or link down)"
                )
            for f in samples:
                s = f.message
                if s.index != expected:
                    missing = s.index - expected
                    self.lost_samples += max(missing, 0)
                    if missing < 0 or self.lost_samples > self.max_lost:
                        raise RunFailed(
                            f"lost sample(s) {expected}..{s.index - 1} of step {step} "
                            f"({self.link.crc_errors} CRC errors on the link)"
                        )
                if mode == P.Mode.HOST:
                    u = float(_host_smc(s.angle, s.velocity, float(k), scenario))
                    self.link.send(P.Pressure(s.index, u))
                else:
                    self.link.send(P.Heartbeat())
                late += bool(s.flags & P.FLAG_HOST_LATE)
                row = (
                    step,
                    float(scenario.xd),
                    repeat,
                    s.index,
                    s.index * scenario.T,
                    f.t_us,
                    s.angle,
                    s.velocity,
                    s.pressure,
                    s.pwm,
                    s.flags,
                    now,
                )
                writer.writerow(row)
                fh.flush()
                rows.append(row)
                arrivals.append(now)
                last_frame = now
                if on_sample is not None:
                    on_sample(s)
                expected = s.index + 1
                if s.flags & P.FLAG_LAST:
                    expected = max(expected, n_samples)
        self.command(P.Stop())
        data = np.array([r[4:11] for r in rows], dtype=float).reshape(-1, 7)
        rig_t = np.unwrap(data[:, 1], period=2**32) if len(data) else data[:, 1]
        return RunLog(
            step=step,
            xd=float(scenario.xd),
            repeat=repeat,
            t=data[:, 0],
            angle=data[:, 2],
            velocity=data[:, 3],
            pressure=data[:, 4],
            flags=data[:, 6].astype(int),
            rig_dt_ms=np.diff(rig_t) / 1e3,
            host_dt_ms=np.diff(np.asarray(arrivals)) * 1e3,
            host_late=late,
        )

    def vent(self) -> None:
        """VENT and wait briefly for its ACK; never raises (it runs on the way out of failures)."""
        self.vent_attempted = True
        try:
            seq = self.link.send(P.Vent())
            self.vent_sent = True
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline:
                for f in self.link.poll(0.02):
                    if (
                        f.type == P.Type.ACK
                        and isinstance(f.message, P.Ack)
                        and f.message.acked_seq == seq
                    ):
                        self.vent_acked = True
                        return
        except RunFailed:
            pass


def open_csv(path) -> tuple[IO[str], csv.writer]:
    fh = open(path, "w", newline="")
    writer = csv.writer(fh)
    writer.writerow(CSV_COLUMNS)
    fh.flush()
    return fh, writer


def read_csv(path) -> dict[str, np.ndarray]:
    """A validate CSV as columns (numpy arrays)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(rows[0][: len(CSV_COLUMNS)]) != CSV_COLUMNS:
        raise InputError(
            f"{path} is not a pamjax validate log (expected columns {', '.join(CSV_COLUMNS)})"
        )
    body = np.array(rows[1:], dtype=float).reshape(-1, len(CSV_COLUMNS))
    return {name: body[:, i] for i, name in enumerate(CSV_COLUMNS)}


def timing_stats(values: list[np.ndarray]) -> dict[str, float | None]:
    v = np.concatenate([np.asarray(x, float) for x in values]) if values else np.zeros(0)
    if v.size == 0:
        return {"mean_ms": None, "std_ms": None, "min_ms": None, "max_ms": None}
    return {
        "mean_ms": float(v.mean()),
        "std_ms": float(v.std()),
        "min_ms": float(v.min()),
        "max_ms": float(v.max()),
    }
