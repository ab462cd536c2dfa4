"""A validate run's record as it is written: the log (`rig.csv`) and its writer, the runs as the
rig reported them, claiming the run directory (`claim_log`).

One row per SAMPLE, written and flushed as it arrives, so that a run that fails keeps every sample
that made it across. Columns (`CSV_COLUMNS`): step, xd_rad, repeat (which run), index, t_s (index
* T), rig_t_us (the rig's clock), angle_rad, velocity_rad_s, pressure_kpa, pwm, flags (SAMPLE
flags, `hardware/PROTOCOL.md`), host_t_s (arrival on the host, monotonic clock). pressure_kpa is
SAMPLE's field as sent: in rig mode the command applied from this sample on, in host mode the one
held up to it (the wire format fills it so; see docs/hardware.md).

Reading a log back (`read_csv`, `runs_from_log` into `Runs`) is `identification._runs`'s: the
layer that identifies from logs reads them.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
from pathlib import Path

import numpy as np

from .._errors import InputError, RunFailed
from .._output import RunDir
from . import _protocol as P

#: The files of one run; a directory holds one run's, never a mix of two.
RUN_FILES = ("rig.csv", "validate.json", "report.md", "rig_vs_sim.png")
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


def _csv_line(row) -> str:
    text = io.StringIO()
    csv.writer(text).writerow(row)
    return text.getvalue()


class LogWriter:
    """Streams rows to a new CSV file; `rows` counts what was written.

    The file is created exclusively: a path that exists (another run's log, or a run writing to
    the same place right now) is `FileExistsError`, never overwritten. Each row is formatted
    whole and written with its line end in one call, then flushed: a row cut by a full disk or
    a kill has no line end, which `identification._runs.read_csv` detects. `on_first_row(self)`
    is called once, before the first row: the run has started (`RunDir.start`).
    """

    def __init__(self, path: str | os.PathLike, on_first_row=None):
        self.path = Path(path)
        self._fh = open(self.path, "x", newline="")
        self.rows = 0
        self._on_first_row = on_first_row
        self._fh.write(_csv_line(CSV_COLUMNS))
        self._fh.flush()

    def write(self, row: tuple) -> None:
        """Write and flush one row; a failing disk (full, removed) ends the run, data kept."""
        if self.rows == 0 and self._on_first_row is not None:
            self._on_first_row(self)
        try:
            self._fh.write(_csv_line(row))
            self._fh.flush()
        except OSError as exc:
            raise RunFailed(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.rows += 1

    def move(self, path: str | os.PathLike) -> None:
        """Rename the file (still open, still written) to `path`."""
        os.replace(self.path, path)
        self.path = Path(path)

    def close(self) -> None:
        try:
            self._fh.close()
        except OSError:  # what a full disk did not take is already reported by `write`
            pass


@dataclasses.dataclass
class RunLog:
    """One step response as the rig reported it (numpy arrays, sample order).

    `complete` is False for the step a failure or a signal cut short: its samples are real, but
    metrics over them would not be comparable with the simulation's. A complete run may still
    miss up to `--max-lost` samples (`n_expected - len(t)`).
    """

    step: int
    xd: float
    repeat: int
    n_expected: int
    t: np.ndarray
    angle: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    flags: np.ndarray
    rig_dt_ms: np.ndarray  # intervals between the rig's sample timestamps
    host_dt_ms: np.ndarray  # intervals between arrivals on the host
    host_late: int  # host-in-the-loop samples whose PRESSURE arrived too late
    complete: bool
    rest_angle: float  # where the joint rested before START (mean of the rest window)
    index: np.ndarray  # sample indices (0 ... n_expected - 1, fewer where samples were lost)

    @property
    def start(self) -> tuple[float, float] | None:
        """The run's start state (angle rad, velocity rad/s), as the simulation it is compared
        with starts: SAMPLE 0's reading (the CSV row of index 0), or, were it lost, the rest
        angle at zero velocity; None for a run without samples."""
        if len(self.t) and self.index[0] == 0:
            return float(self.angle[0]), float(self.velocity[0])
        return (self.rest_angle, 0.0) if len(self.t) else None


class Recording:
    """The samples of one step as they arrive (the CSV rows, and arrival times)."""

    def __init__(self, step: int, xd: float, repeat: int, n_expected: int, T: float, rest: float):
        self.step, self.xd, self.repeat, self.n_expected, self.T = step, xd, repeat, n_expected, T
        self.rest_angle = rest
        self.rows: list[tuple] = []
        self.arrivals: list[float] = []
        self.late = 0
        self.complete = False

    def add(self, frame: P.Frame, s: P.Sample, now: float) -> tuple:
        row = (
            self.step,
            self.xd,
            self.repeat,
            s.index,
            s.index * self.T,
            frame.t_us,
            s.angle,
            s.velocity,
            s.pressure,
            s.pwm,
            s.flags,
            now,
        )
        self.rows.append(row)
        self.arrivals.append(now)
        self.late += bool(s.flags & P.FLAG_HOST_LATE)
        return row

    def log(self) -> RunLog:
        data = np.array([r[4:11] for r in self.rows], dtype=float).reshape(-1, 7)
        rig_t = np.unwrap(data[:, 1], period=2**32) if len(data) else data[:, 1]
        return RunLog(
            step=self.step,
            xd=self.xd,
            repeat=self.repeat,
            n_expected=self.n_expected,
            t=data[:, 0],
            angle=data[:, 2],
            velocity=data[:, 3],
            pressure=data[:, 4],
            flags=data[:, 6].astype(int),
            rig_dt_ms=np.diff(rig_t) / 1e3,
            host_dt_ms=np.diff(np.asarray(self.arrivals)) * 1e3,
            host_late=self.late,
            complete=self.complete,
            rest_angle=self.rest_angle,
            index=np.array([r[3] for r in self.rows], dtype=int),
        )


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


#: The new log's name until its run has started (`start_log`).
PARTIAL_LOG = ".rig.csv.partial"


def claim_log(out: RunDir) -> LogWriter:
    """Just before the rig is driven: open the new log in `out` (a `RunDir` of `RUN_FILES`,
    whose lock `check()` took) under a hidden name (`PARTIAL_LOG`); its first row (the rig
    accepted the CONFIG and runs) calls `start_log`. So a CONFIG the rig rejects leaves the old
    run in `out` as it was."""
    partial = out.path / PARTIAL_LOG
    partial.unlink(missing_ok=True)  # a killed run's (this run holds the directory's lock)
    try:
        return LogWriter(partial, on_first_row=lambda log: start_log(out, log))
    except OSError as exc:
        raise InputError(f"cannot write to --out {out.path}: {exc.strerror or exc}") from None


def start_log(out: RunDir, log: LogWriter) -> None:
    """The new run has started (its first sample, or its results about to be written): the old
    run's files in `out` go (with its `overwrite`) and the log becomes `rig.csv`. Once."""
    if log.path.name != "rig.csv":
        out.clear()
        log.move(out.path / "rig.csv")
