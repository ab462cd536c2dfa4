"""A validate run's record: the log (`rig.csv`), its writer and reader, the runs in it, the run
directory.

One row per SAMPLE, written and flushed as it arrives, so that a run that fails keeps every sample
that made it across. Columns (`CSV_COLUMNS`): step, xd_rad, repeat (which run), index, t_s (index
* T), rig_t_us (the rig's clock), angle_rad, velocity_rad_s, pressure_kpa, pwm, flags (SAMPLE
flags, `hardware/PROTOCOL.md`), host_t_s (arrival on the host, monotonic clock). pressure_kpa is
SAMPLE's field as sent: in rig mode the command applied from this sample on, in host mode the one
held up to it (the wire format fills it so; see docs/hardware.md).

`read_csv` finds the columns by name (a later layout, or another tool's log with `RUN_COLUMNS`,
reads too) and refuses anything that is not a whole table of finite numbers; `runs_from_log`
splits it into whole runs (`Runs`). What identification needs of the runs beyond that (enough
samples, a moving joint, the spring they were recorded with) is `identification._log`'s.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
from pathlib import Path

import numpy as np

from .. import _output
from .._errors import InputError, RunFailed
from .._inputs import read_input
from ..model._config import parse_number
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


class LogWriter:
    """Streams rows to a new CSV file; `rows` counts what was written.

    The file is created exclusively: a path that exists (another run's log, or a run writing to
    the same place right now) is `FileExistsError`, never overwritten.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._fh = open(self.path, "x", newline="")
        self._writer = csv.writer(self._fh)
        self.rows = 0
        self._writer.writerow(CSV_COLUMNS)
        self._fh.flush()

    def write(self, row: tuple) -> None:
        """Write and flush one row; a failing disk (full, removed) ends the run, data kept."""
        try:
            self._writer.writerow(row)
            self._fh.flush()
        except OSError as exc:
            raise RunFailed(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.rows += 1

    def close(self) -> None:
        try:
            self._fh.close()
        except OSError:  # what a full disk did not take is already reported by `write`
            pass


#: The columns a log must have to be split into runs (found by name; order and others free).
RUN_COLUMNS = ("step", "repeat", "index", "xd_rad", "angle_rad", "velocity_rad_s", "pressure_kpa")


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A validate CSV as columns (numpy arrays, header order); InputError saying what is wrong.

    Columns are found by name: `RUN_COLUMNS` must be there, others (a later layout, another
    tool's) are read too. Every value must be a finite number; a bad row is named by its line.
    The file must be a regular file within the log budget (`pamjax._inputs`: checked before it
    is read), UTF-8 (a byte-order mark allowed), and end with a line end: `LogWriter` writes
    whole rows, so a last row without one was cut while it was written.
    """
    data = read_input(path, "log", "log")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{path} is not a text CSV (byte {exc.start} is not UTF-8): not a pamjax validate log"
        ) from None
    if text and not text.endswith("\n"):
        line = text.count("\n") + 1
        raise InputError(
            f"{path}, line {line}: the last row has no line end: it was cut while it was written"
            " (the run was cut short); delete that line to read the rest"
        )
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise InputError(f"cannot read log {path}: {exc}") from None
    if not rows:
        raise InputError(f"{path} is empty: no header and no samples")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in RUN_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path} is not a pamjax validate log: no column(s) {', '.join(missing)}")
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise InputError(f"{path}: column(s) {', '.join(twice)} appear more than once")
    body = rows[1:]
    while body and not any(cell.strip() for cell in body[-1]):
        body.pop()  # a trailing blank line is not a sample
    if not body:
        raise InputError(f"{path} has a header but no samples")
    values = np.zeros((len(body), len(header)))
    for line, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise InputError(
                f"{path}, line {line}: {len(row)} fields, expected {len(header)}: the log is "
                "truncated or corrupted (validate flushes whole rows; was the file cut?)"
            )
        for j, cell in enumerate(row):
            try:
                values[line - 2, j] = v = parse_number(cell.strip())
            except ValueError:
                raise InputError(
                    f"{path}, line {line}: {header[j]} = {cell!r} is not a number"
                ) from None
            if not np.isfinite(v):
                raise InputError(f"{path}, line {line}: {header[j]} is not finite")
    return {name: values[:, j] for j, name in enumerate(header)}


def runs_from_log(columns: dict[str, np.ndarray]) -> Runs:
    """Split a validate CSV (as columns) into its runs, by (step, repeat), in sample order.

    Each run must be whole (samples 0 ... n-1, none twice: a replay needs every period, so a run
    with samples lost under `--max-lost` is refused) and keep one target.
    """
    keys = np.stack([columns["step"], columns["repeat"]], axis=1)
    angles, velocities, pressures, targets, labels = [], [], [], [], []
    for key in np.unique(keys, axis=0):
        sel = np.all(keys == key, axis=1)
        order = np.argsort(columns["index"][sel], kind="stable")
        run = {name: columns[name][sel][order] for name in RUN_COLUMNS}
        label = f"run (step {key[0]:g}, repeat {key[1]:g}) of the log"
        _check_whole(run["index"], label)
        if np.ptp(run["xd_rad"]) != 0:
            raise InputError(f"{label} changes its target xd within the run: not a validate log")
        angles.append(run["angle_rad"])
        velocities.append(run["velocity_rad_s"])
        pressures.append(run["pressure_kpa"])
        targets.append(float(run["xd_rad"][0]))
        labels.append(label)
    return Runs.from_lists(angles, velocities, pressures, targets, labels)


def _check_whole(index: np.ndarray, label: str) -> None:
    n = len(index)
    if np.array_equal(index, np.arange(n)):
        return
    dup = np.flatnonzero(np.diff(index) == 0)
    if dup.size:
        raise InputError(f"{label} has sample {index[dup[0]]:g} twice: two logs mixed?")
    gap = int(np.flatnonzero(index != np.arange(n))[0])
    raise InputError(
        f"{label} misses samples from {gap} on (index jumps to {index[gap]:g}): a replay needs "
        "every sample from index 0 (lost on the link? record it again)"
    )


@dataclasses.dataclass(frozen=True)
class Runs:
    """Logged step responses, padded to one length: arrays of shape (n_runs, n_max); `mask` marks
    real samples (1) and padding (0); `xd` is each run's target (NaN where unknown), `labels`
    name the runs in messages."""

    angle: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    mask: np.ndarray
    xd: np.ndarray
    labels: tuple[str, ...]

    @classmethod
    def from_lists(cls, angles, velocities, pressures, xd=None, labels=None) -> Runs:
        if not angles:
            raise InputError("the log holds no samples")
        labels = tuple(labels or (f"run {i}" for i in range(len(angles))))
        short = [lab for lab, a in zip(labels, angles, strict=True) if len(a) < 3]
        if short:
            raise InputError(f"{short[0]} has fewer than 3 samples: too few to identify from")
        n = max(len(a) for a in angles)

        def pad(rows):
            out = np.zeros((len(rows), n))
            for i, r in enumerate(rows):
                out[i, : len(r)] = r
            return out

        mask = pad([np.ones(len(a)) for a in angles])
        xd = np.full(len(angles), np.nan) if xd is None else np.asarray(xd, float)
        return cls(pad(angles), pad(velocities), pad(pressures), mask, xd, labels)

    @property
    def n_samples(self) -> int:
        return int(self.mask.sum())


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


class RunDir(_output.RunDir):
    """`--out` of a validate run (`pamjax._output.RunDir` for `RUN_FILES`); `claim()`, just
    before the rig is driven, deletes the old run's files with `overwrite` and creates `rig.csv`
    exclusively, so that a second validate writing to the same directory right now is refused
    too."""

    def __init__(self, path: str, overwrite: bool):
        super().__init__(path, RUN_FILES, overwrite)

    def claim(self) -> LogWriter:
        self.clear()
        try:
            return LogWriter(self.path / "rig.csv")
        except FileExistsError:
            raise InputError(
                f"--out {self.path}: another run is writing rig.csv there right now"
            ) from None
        except OSError as exc:
            raise InputError(f"cannot write to --out {self.path}: {exc.strerror or exc}") from None
