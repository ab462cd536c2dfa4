"""Report sections built on the APIs of the other layers: calibration, GDM, gradients, sensitivity.

Each API is looked up when the report runs (`_api`), so a build without it still writes the rest
of the report and marks the section `"available": false` with the reason: never a stand-in value.
"""

from __future__ import annotations

import importlib
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ._scenario import Scenario


def _api(module: str, name: str):
    """`module.name` if that module imports and defines it, else None."""
    try:
        return getattr(importlib.import_module(module), name, None)
    except ImportError:
        return None


def unavailable(what: str) -> dict[str, Any]:
    return {"available": False, "reason": f"{what} is not available in this build of pamjax"}


def calibration_source(preset_name: str) -> tuple[dict[str, Any], str] | None:
    """The calibration record the preset relies on, and where it was read from.

    `pamjax.calibration_record(preset_name)` when it exists, else the `[meta]` table of the preset
    TOML; None when neither says anything. The one place to switch if the record moves.
    """
    record = _api("pamjax", "calibration_record") or _api("pamjax._calibrate", "calibration_record")
    if record is not None:
        data = record(preset_name)
        if data:
            return dict(data), "pamjax.calibration_record"
    try:
        text = resources.files("pamjax").joinpath("presets", f"{preset_name}.toml").read_text()
    except FileNotFoundError:
        return None
    meta = tomllib.loads(text).get("meta")
    return (dict(meta), f"presets/{preset_name}.toml [meta]") if meta else None


def section_calibration(scenario: Scenario, preset_name: str | None) -> dict[str, Any]:
    """The gains and horizon the scenario uses, and the record of how they were fitted."""
    used = {name: float(getattr(scenario, name)) for name in ("C1", "C2", "C3")}
    used["horizon_s"] = float(scenario.horizon)
    found = calibration_source(preset_name) if preset_name else None
    if found is None:
        out = unavailable("a calibration record for this scenario")
        out["used"] = used
        return out
    record, source = found
    return {"available": True, "source": source, "used": used, "record": record}


def section_gdm(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Table III (five starts) and Fig 4 (convergence from K = 10000): filled in when GDM lands."""
    gdm = _api("pamjax.optimize", "gdm_multistart")
    if gdm is None:
        return unavailable("pamjax.optimize.gdm_multistart")
    raise NotImplementedError("GDM section")


def section_grad_check(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Autodiff against the FDM of eq 22 over K: filled in when `pamjax.grad_check` lands."""
    check = _api("pamjax", "grad_check")
    if check is None:
        return unavailable("pamjax.grad_check")
    raise NotImplementedError("grad-check section")


def section_sensitivity(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Tables VI-VII in both modes: filled in when `pamjax.sensitivity_table` lands."""
    table = _api("pamjax", "sensitivity_table")
    if table is None:
        return unavailable("pamjax.sensitivity_table")
    raise NotImplementedError("sensitivity section")
