"""`pamjax readings`: every reading fitted to Table V, then measured on Tables III, IV, VI and VII.

`study()` returns the JSON object of `pamjax readings --json`:

    {"readings": [{"name", "description", "family", "changes", "calibration": {...},
                   "table_v", "k_opt", "cost_opt", "table_iii", "table_iv", "table_vi_b0",
                   "table_vii", "table_vii_grid", "distances", "reproduces"}, ...],
     "closest": {"table_iii": name, "table_iv": name, "table_v": name, "table_vi_b0": name,
                 "table_vii": name},
     "together": [names that reproduce Tables III, V and VII at once],
     "thresholds": {...}, "timings_s": {...}}

`table_vii` is eq 23 with the paper's optimiser (GDM + random walk from Table III's starts) in
each mode, `table_vii_grid` the same with the dense grid; `distances` as in `_evaluate`.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor

from .._errors import InputError
from . import _evaluate, _fits
from ._registry import READINGS, Reading

#: A reading reproduces a table when its distance is at most this (docs/readings.md): Table V
#: within 2 % rms, Table III's K* within about 5 %, Table IV's times within about 20 % and Table
#: VII's six S within a factor of about 1.65 on average (the paper's own Table VI is that noisy).
THRESHOLDS = {"table_iii": 0.05, "table_iv": 0.2, "table_v": 0.02, "table_vi_b0": 0.5,
              "table_vii": 0.5}  # fmt: skip
TABLES = tuple(THRESHOLDS)
TOGETHER = ("table_iii", "table_v", "table_vii")


def evaluate_reading(reading: Reading, fit: _fits.Fit, **options) -> dict:
    """One reading's entry of the study (see the module docstring)."""
    ev = _evaluate.evaluate(_fits.fitted(reading, fit), **options)
    d = ev.distances
    return {
        "name": reading.name,
        "description": reading.description,
        "family": reading.family,
        "changes": dict(reading.changes),
        "calibration": fit.to_dict(),
        "table_v": ev.table_v,
        "k_opt": ev.k_opt,
        "cost_opt": ev.cost_opt,
        "table_iii": ev.table_iii,
        "table_iv": ev.table_iv,
        "table_vi_b0": ev.table_vi_b0,
        "table_vii": ev.table_vii,
        "table_vii_grid": ev.table_vii_grid,
        "distances": d,
        "reproduces": {t: bool(d[t] <= THRESHOLDS[t]) for t in TABLES},
    }


def _progress_line(entry: dict, seconds: float, i: int, n: int) -> str:
    d = entry["distances"]
    return (
        f"readings [{i}/{n}] {entry['name']}: Table V rms {d['table_v']:.1%}, K* "
        f"{entry['k_opt']:.0f} N/m, distances III {d['table_iii']:.2f} IV {d['table_iv']:.2f} "
        f"VII {d['table_vii']:.2f} ({d['table_vii_mode']}) [{seconds:.1f} s]"
    )


@dataclasses.dataclass(frozen=True)
class StudyResult:
    """The study: one entry per reading, the closest reading per table, and the fits used."""

    readings: list
    closest: dict
    together: list
    timings_s: dict
    fits: dict  # {name: Fit}, what `--write` saves

    def to_dict(self) -> dict:
        """The `pamjax readings --json` object (module docstring)."""
        return {
            "readings": self.readings,
            "closest": self.closest,
            "together": self.together,
            "thresholds": dict(THRESHOLDS),
            "timings_s": self.timings_s,
        }


def study(
    readings: Sequence[Reading] = READINGS,
    fits: Mapping[str, _fits.Fit] | None = None,
    *,
    refit: bool = False,
    command: str = "pamjax readings --refit",
    log: Callable[[str], None] | None = None,
    workers: int = 2,
    **options,
) -> StudyResult:
    """Fit (with `refit`) or look up (in `fits`, default the stored ones) every reading's fit,
    and evaluate it. The result's `fits` are `fits` with the re-fitted readings replaced.

    `log` receives one progress line per reading as it finishes (default: stderr); `workers`
    readings run at once. `options` go to `pamjax.readings.evaluate` (grid, refinement, GDM
    budget). The result does not depend on `workers`.
    """
    if log is None:
        log = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    if not readings:
        raise InputError("no readings to study")
    fits = dict(_fits.load_fits() if fits is None else fits)
    if not refit:
        missing = [r.name for r in readings if r.name not in fits]
        if missing:
            raise InputError(f"no stored fit for reading(s) {', '.join(missing)}; use --refit")
    lock, stopped = threading.Lock(), threading.Event()
    done = []

    def run(reading: Reading) -> tuple[dict, _fits.Fit, float]:
        start = time.perf_counter()
        fit = _fits.refit(reading, command) if refit else fits[reading.name]
        entry = evaluate_reading(reading, fit, **options)
        seconds = time.perf_counter() - start
        with lock:
            done.append(reading.name)
            if not stopped.is_set():
                log(_progress_line(entry, seconds, len(done), len(readings)))
        return entry, fit, seconds

    # Two threads: while one reading compiles, the other runs (XLA releases the GIL).
    pool = ThreadPoolExecutor(max(1, workers))
    try:
        results = list(pool.map(run, readings))
    except BaseException:  # an interrupt: start no further reading, report no more
        stopped.set()
        raise
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    entries = [entry for entry, _, _ in results]
    timings = {r.name: seconds for r, (_, _, seconds) in zip(readings, results, strict=True)}
    fits.update({r.name: fit for r, (_, fit, _) in zip(readings, results, strict=True)})
    closest = {t: min(entries, key=lambda e, t=t: e["distances"][t])["name"] for t in TABLES}
    together = [e["name"] for e in entries if all(e["reproduces"][t] for t in TOGETHER)]
    return StudyResult(entries, closest, together, timings, fits)
