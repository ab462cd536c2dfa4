"""Scenarios from text: the built-in presets, TOML files and the CLI's `--set NAME=VALUE`.

Every reader names fields by the paper's symbols (`model._scenario.NUMERIC_FIELDS`,
`STATIC_FIELDS`) and returns a validated `Scenario`; `dumps_toml` writes one back so that
`load_toml` reads an equal scenario. The presets are TOML files shipped in `pamjax/presets/`; a
preset's `[meta]` table records where its numbers came from (`pamjax.calibration_record`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from .._errors import InputError
from .._inputs import read_input, text_of
from .._output import write_whole
from ._scenario import (
    EFFECT_FIELDS,
    MUSCLE_FIELDS,
    NUMERIC_FIELDS,
    REQUIRED_FIELDS,
    STATIC_FIELDS,
    Muscle,
    Scenario,
)

PRESETS = ("paper", "si")


def from_dict(values: Mapping[str, Any], base: Scenario | None = None) -> Scenario:
    """A scenario from a flat mapping of symbols (as in TOML), on top of `base` if given."""
    values = dict(values)
    model = values.pop("model", None)
    unknown = sorted(set(values) - set(NUMERIC_FIELDS) - set(STATIC_FIELDS))
    if unknown:
        raise InputError(f"unknown scenario field(s): {', '.join(unknown)}")
    if model is not None:
        if not isinstance(model, Mapping) or set(model) != set(MUSCLE_FIELDS):
            raise InputError(f"model must give exactly {', '.join(MUSCLE_FIELDS)}")
        values["model"] = Muscle(**{k: as_number("model." + k, v) for k, v in model.items()})
    for name in NUMERIC_FIELDS:
        if name in values:
            values[name] = as_number(name, values[name])
            if name in EFFECT_FIELDS and values[name] == 0.0:
                values[name] = None  # an effect of 0 is not modelled: today's program exactly
    if base is None:
        missing = sorted(set(REQUIRED_FIELDS) - set(values))
        if missing:
            raise InputError(f"missing scenario field(s): {', '.join(missing)}")
        return Scenario(**values).validate()
    return dataclasses.replace(base, **values).validate()


def as_number(name: str, value: Any) -> float:
    """A number read from TOML as a float; `InputError` naming `name` for anything else (a bool,
    a string, an integer past float64's range)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:  # a TOML integer past float64's range
        raise InputError(f"{name} must be finite, got an integer past float64's range") from None


def load_toml(path: str | Path, base: Scenario | None = None) -> Scenario:
    """Read a scenario TOML file (flat `symbol = value` pairs, optional `[model]` table): a
    regular file within the config budget (`pamjax._inputs`), UTF-8 (a byte-order mark allowed)."""
    text = text_of(read_input(path, "config file", "config"), "config file", path)
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer of > 4300 digits
        raise InputError(f"cannot read config file {path}: {exc}") from None
    except RecursionError:  # arrays or tables nested a thousand deep
        raise InputError(f"cannot read config file {path}: nested too deeply") from None
    data.pop("meta", None)  # provenance notes, not fields
    data.pop("fit", None)  # what the fit left uncertain (`model._fit_record`), not fields
    return from_dict(data, base)


def dumps_toml(scenario: Scenario) -> str:
    """The scenario as TOML text that `load_toml` reads back to an equal scenario."""
    lines = []
    for name, value in scenario.to_dict().items():
        if name == "model":
            continue
        lines.append(f"{name} = {_toml_value(value)}")
    if scenario.model is not None:
        lines.append("\n[model]")
        for name in MUSCLE_FIELDS:
            lines.append(f"{name} = {_toml_value(float(getattr(scenario.model, name)))}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, int) and not isinstance(value, bool):  # the int static fields
        return str(value)
    if isinstance(value, float):
        return repr(value)
    raise InputError(f"cannot write {value!r} to TOML (batched scenarios are not saved)")


def save_toml(scenario: Scenario, path: str | Path) -> None:
    """Write `scenario` to `path` as TOML."""
    text = dumps_toml(scenario)
    write_whole(path, lambda tmp: tmp.write_text(text))


def preset_data(name: str) -> dict[str, Any]:
    """The parsed TOML of the built-in preset `name`, `[meta]` table included."""
    if name not in PRESETS:
        raise InputError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    return tomllib.loads(resources.files("pamjax").joinpath("presets", f"{name}.toml").read_text())


def preset(name: str) -> Scenario:
    """A built-in scenario: `paper` (Table II as printed, calibrated gains) or `si`."""
    data = preset_data(name)
    data.pop("meta", None)
    return from_dict(data)


def paper_scenario() -> Scenario:
    """The `paper` preset: Table II read as printed (m = 15, r = 5, u in kPa), calibrated gains."""
    return preset("paper")


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse one `--set NAME=VALUE` into (name, value); numbers for numeric fields."""
    name, sep, raw = text.partition("=")
    name, raw = name.strip(), raw.strip()
    if not sep or not name:
        raise InputError(f"--set expects NAME=VALUE, got {text!r}")
    if name not in NUMERIC_FIELDS and name not in STATIC_FIELDS:
        raise InputError(f"unknown scenario field: {name}")
    if STATIC_FIELDS.get(name) is int:
        try:
            if not raw.isascii():  # int() would read other scripts' digits too
                raise ValueError(raw)
            return name, int(raw)
        except ValueError:
            raise InputError(f"{name} must be an integer, got {raw!r}") from None
    if name in NUMERIC_FIELDS or STATIC_FIELDS[name] is float:
        try:
            return name, parse_number(raw)
        except ValueError:
            raise InputError(f"{name} must be a number, got {raw!r}") from None
    return name, raw


def parse_number(text: str) -> float:
    """A number from text as Python writes it (`1e-3`, `inf`, `nan` included; checking that it is
    finite is the caller's job), ASCII only: `float()` would also read other scripts' digits
    ("١٢" is 12.0) and digit separators ("1_0.5" is 10.5), which TOML does not, so a value gets
    the same answer on the command line and in a file. `ValueError` otherwise."""
    if not text.isascii():
        raise ValueError(f"not a number (ASCII digits only): {text!r}")
    if "_" in text:  # float() reads "1_0.5" as 10.5; neither TOML nor a person writes that
        raise ValueError(f"not a number (no digit separators): {text!r}")
    return float(text)
