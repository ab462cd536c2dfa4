"""Each reading's fit of C1, C2, C3 and the horizon to Table V, stored with its provenance.

The fits live in `pamjax/presets/readings.toml`, one table per reading: the four fitted values
and a `meta` table in the same form as the `paper` preset's `[meta]` (the command, Table V's K
and targets, the fitted totals, the residuals, the loss per candidate horizon) plus the
calibration's settings, so the fit can be recomputed from its record. The `paper` reading is the
`paper` preset itself: its record is the preset's own `[meta]` (`pamjax calibrate`), and the
readings study never rewrites it.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from .._errors import InputError
from .._inputs import read_input, text_of
from ..analysis._calibrate import CalibrationResult, calibrate, calibration_record
from ..model._config import as_number, preset
from ..model._scenario import Scenario
from ._registry import Reading

FITS_FILE = "readings.toml"
#: The calibration's settings (`pamjax.calibrate`'s defaults, as for the `paper` preset).
SETTINGS: dict[str, Any] = {"samples": 20000, "refine": 64, "steps": 200, "seed": 0}
FITTED = ("C1", "C2", "C3", "horizon")


@dataclasses.dataclass(frozen=True)
class Fit:
    """A reading's fitted gains and horizon, and the record they came with."""

    C1: float
    C2: float
    C3: float
    horizon: float
    meta: Mapping[str, Any]

    @property
    def rms_rel(self) -> float:
        return float(self.meta["loss"]) ** 0.5

    def apply(self, scenario: Scenario) -> Scenario:
        return scenario.replace(C1=self.C1, C2=self.C2, C3=self.C3, horizon=self.horizon)

    def to_dict(self) -> dict:
        """The `calibration` object of `pamjax readings --json`."""
        m = self.meta
        return {
            "targets": list(m["targets"]),
            "C1": self.C1,
            "C2": self.C2,
            "C3": self.C3,
            "horizon_s": self.horizon,
            "rms_rel": self.rms_rel,
            "ks": list(m["ks"]),
            "fitted": list(m["fitted"]),
            "command": m.get("command"),
            "horizon_losses": dict(zip(map(str, m["horizons"]), m["horizon_losses"], strict=True)),
        }


def unfitted(reading: Reading) -> Scenario:
    """The reading's scenario before its fit: the `paper` preset plus the reading's changes."""
    return preset("paper").replace(**reading.changes)


def fitted(reading: Reading, fit: Fit) -> Scenario:
    """The reading's scenario with `fit` applied, once the fit is known to be this reading's."""
    recorded = fit.meta.get("changes", {}) if reading.name != "paper" else {}
    if dict(recorded) != dict(reading.changes):
        raise InputError(
            f"the fit of reading {reading.name!r} was made with changes {dict(recorded)}, "
            f"the reading is {dict(reading.changes)}; re-fit it (--refit --only {reading.name})"
        )
    return fit.apply(unfitted(reading))


def scenario(reading: Reading, fits: Mapping[str, Fit]) -> Scenario:
    """The reading's fitted scenario."""
    if reading.name not in fits:
        raise InputError(f"no stored fit for reading {reading.name!r}; run with --refit")
    return fitted(reading, fits[reading.name])


def _from_result(result: CalibrationResult, command: str, changes: Mapping) -> Fit:
    meta = {
        "command": command,
        "changes": dict(changes),
        **SETTINGS,
        "ks": list(result.ks),
        "targets": list(result.targets),
        "fitted": list(result.fitted),
        "relative_residuals": list(result.relative_residuals),
        "loss": result.loss,
        "horizons": list(result.per_horizon),
        "horizon_losses": list(result.per_horizon.values()),
    }
    return Fit(result.C1, result.C2, result.C3, result.horizon, meta)


def refit(reading: Reading, command: str, show_progress: bool = False) -> Fit:
    """Fit the reading's gains and horizon to Table V's simulation column (and nothing else)."""
    if reading.name == "paper":  # the preset's own fit, by `pamjax calibrate`
        return paper_fit()
    result = calibrate(unfitted(reading), show_progress=show_progress, **SETTINGS)
    return _from_result(result, command, reading.changes)


def paper_fit() -> Fit:
    s = preset("paper")
    return Fit(s.C1, s.C2, s.C3, s.horizon, calibration_record("paper"))


def recompute(reading: Reading, fit: Fit) -> Fit:
    """The fit again from its record (settings and targets), for checking a stored one."""
    m = fit.meta
    result = calibrate(
        unfitted(reading),
        horizons=m["horizons"],
        ks=m["ks"],
        targets=m["targets"],
        show_progress=False,
        **{k: m[k] for k in SETTINGS},
    )
    return _from_result(result, m["command"], reading.changes)


def load_fits(path: str | Path | None = None) -> dict[str, Fit]:
    """The stored fits: {reading name: Fit}, the `paper` reading's from its preset."""
    try:
        if path is None:
            text = resources.files("pamjax").joinpath("presets", FITS_FILE).read_text()
        else:
            text = text_of(read_input(path, "fits file", "config"), "fits file", path)
        data = tomllib.loads(text)
    except FileNotFoundError:
        raise InputError(f"fits file not found: {path}") from None
    except RecursionError:
        raise InputError(f"cannot read fits file {path}: nested too deeply") from None
    except (OSError, ValueError) as exc:  # not UTF-8, TOMLDecodeError, an integer of > 4300 digits
        raise InputError(f"cannot read fits file {path}: {exc}") from None
    fits = {"paper": paper_fit()}
    for name, table in data.items():
        fits[name] = _checked(name, table)
    return fits


#: The longest horizon a stored fit may have (s): the calibration's candidates are 2-6 s, and a
#: horizon is what bounds the work of evaluating a reading.
MAX_HORIZON = 60.0


def _checked(name: str, table: Any) -> Fit:
    """One reading's table of a fits file, checked field by field (`InputError` naming it)."""

    def bad(what: str) -> InputError:
        return InputError(f"fits file: reading {name!r}: {what}")

    def number(key: str, value: Any) -> float:
        try:
            return as_number(key, value)  # a TOML integer past float64's range is refused
        except InputError as exc:
            raise bad(str(exc)) from None

    if not isinstance(table, Mapping):
        raise bad("is not a table")
    missing = [k for k in (*FITTED, "meta") if k not in table]
    if missing:
        raise bad(f"is incomplete (no {', '.join(missing)})")
    values = {}
    for key in FITTED:
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v < float("inf"):
            raise bad(f"{key} must be a finite number > 0, got {v!r}")
        values[key] = number(key, v)
    if values["horizon"] > MAX_HORIZON:
        raise bad(f"horizon must be at most {MAX_HORIZON:g} s, got {values['horizon']!r}")
    meta = table["meta"]
    if not isinstance(meta, Mapping):
        raise bad("meta is not a table")
    lists = ("ks", "targets", "fitted", "horizons", "horizon_losses")
    for key in (*lists, "loss"):
        if key not in meta:
            raise bad(f"meta is incomplete (no {key})")
        items = meta[key] if key in lists else [meta[key]]
        if not isinstance(items, list) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in items
        ):
            raise bad(f"meta.{key} must be numbers, got {meta[key]!r}")
        for x in items:
            number(f"meta.{key}", x)
    if not len(meta["ks"]) == len(meta["targets"]) == len(meta["fitted"]) > 0:
        raise bad("meta.ks, targets and fitted must have the same, non-zero length")
    if len(meta["horizons"]) != len(meta["horizon_losses"]):
        raise bad("meta.horizons and horizon_losses must have the same length")
    return Fit(**values, meta={**meta, "loss": number("meta.loss", meta["loss"])})


_HEADER = """\
# Each model reading's fit of C1, C2, C3 and the horizon to Table V's simulation column (and
# nothing else), written by the command in its meta table; docs/readings.md explains the readings.
# The `paper` reading is the `paper` preset (pamjax/presets/paper.toml) and is not repeated here.
"""


def dumps(fits: Mapping[str, Fit]) -> str:
    """The fits as TOML text that `load` reads back (the `paper` reading left out)."""
    lines = [_HEADER]
    for name, fit in fits.items():
        if name == "paper":
            continue
        lines.append(f"[{name}]")
        lines += [f"{k} = {getattr(fit, k)!r}" for k in FITTED]
        lines.append(f"\n[{name}.meta]")
        for key, value in fit.meta.items():
            lines.append(f"{key} = {_toml(value)}")
        lines.append("")
    return "\n".join(lines)


def _toml(value: Any) -> str:
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"cannot write {value!r} to a fits file")
    return repr(value)
