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
        why = (
            f"the preset {preset_name!r} carries no calibration record"
            if preset_name
            else "a custom scenario (--config/--set) has no calibration record"
        )
        return {"available": False, "reason": why, "used": used}
    record, source = found
    return {"available": True, "source": source, "used": used, "record": record}


def section_gdm(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Table III (the paper's GDM + random walk, FDM gradients, five starts) and Fig 4.

    Also hands the runs' paths to the landscape figure (`_paths`, not written to the JSON).
    """
    gdm = _api("pamjax.optimize", "gdm_multistart")
    if gdm is None:
        return unavailable("pamjax.optimize.gdm_multistart")
    import numpy as np

    from . import _paper_values as pv
    from .optimize._grid import grid_search

    seed = 0
    result = gdm(scenario, pv.TABLE_III_STARTS, grad="fdm", seed=seed)
    grid = grid_search(scenario, n=opts.grid_n)
    rows, paths = [], []
    for i, k0 in enumerate(pv.TABLE_III_STARTS):
        ks, costs = np.asarray(result.k_history[i]), np.asarray(result.cost_history[i])
        used = ~np.isnan(ks)
        ks, costs = ks[used], costs[used]
        cost = float(result.cost[i])
        # First iteration whose cost is the run's final best: "converged within N iterations".
        reached = np.nonzero(costs <= cost)[0]
        rows.append(
            {
                "k_start": k0,
                "paper_k_opt": pv.TABLE_III_K_OPT[i],
                "k_opt": float(result.k_opt[i]),
                "diff_k_opt": float(result.k_opt[i]) - pv.TABLE_III_K_OPT[i],
                "paper_cost": pv.TABLE_III_COST,
                "cost": cost,
                "diff_cost": cost - pv.TABLE_III_COST,
                "iterations": int(result.iterations[i]),
                "iterations_to_best": int(reached[0]) + 1 if reached.size else None,
                "walks": int(result.walks[i]),
                "gap_to_grid_rel": (cost - grid.cost) / grid.cost,
            }
        )
        paths.append((f"GDM from K = {k0:g}", ks, costs))
        if k0 == pv.FIG4_START:
            _plots().plot_convergence(
                [(f"GDM + random walk from K = {k0:g} N/m (FDM, seed {seed})", ks, costs)],
                out / "fig4_convergence.png",
                paper_k=pv.K_OPT_TEXT,
                title="Fig 4: convergence from K = 10000 N/m",
            )
    return {
        "rows": rows,
        "grad": "fdm",
        "seed": seed,
        "grid_k_opt": grid.k_opt,
        "grid_cost": grid.cost,
        "paper_max_iterations": pv.TABLE_III_MAX_ITERATIONS,
        "note": (
            "pamjax's GDM (beta = 0.9, epsilon = 1, delta = 10e-5 read as 1e-4) with eq 22's FDM "
            "gradient and the random walk of Table I, one vmapped call over the five starts. "
            "`iterations` counts every gradient evaluation until the walk schedule is exhausted; "
            "`to best` is the first iteration at which the final cost was reached; `gap to grid` "
            "compares the cost with the dense-grid minimum of the landscape section."
        ),
        "figures": ["fig4_convergence.png"],
        "_paths": paths,
    }


def section_grad_check(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Autodiff vs eq 22's central FDM over a log K grid (`pamjax.grad_check`), and its plot."""
    check = _api("pamjax", "grad_check")
    if check is None:
        return unavailable("pamjax.grad_check")
    result = check(scenario, n=25 if opts.quick else 61)
    points = result["points"]
    _plots().plot_grad_check(
        [p["k"] for p in points],
        [p["autodiff"] for p in points],
        [p["fdm"] for p in points],
        [p["kink"] for p in points],
        out / "grad_check.png",
    )
    return {
        "summary": result["summary"],
        "points": points,
        "note": (
            "Autodiff differentiates the smooth piece of eq 21 that K lies on; the FDM of eq 22 "
            "takes the secant across its stencil. Where an event (the sign of Delta flipping, the "
            "valve saturating, eq 20 switching branch) falls inside the stencil the two differ: "
            "those points are flagged. On plateaus both are ~0 and their ratio means nothing."
        ),
        "figures": ["grad_check.png"],
    }


def _plots():
    from . import plots

    return plots


def section_sensitivity(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Tables VI-VII (eq 23) in both modes, `matched` and `mismatch`, by the dense grid."""
    table = _api("pamjax", "sensitivity_table")
    if table is None:
        return unavailable("pamjax.sensitivity_table")
    from . import _paper_values as pv
    from .optimize._grid import k_grid

    ks = k_grid(opts.grid_n)
    modes = {
        m: table(scenario, mode=m, method="grid", ks=ks).to_dict() for m in ("matched", "mismatch")
    }
    rows = []
    for param, paper in pv.TABLE_VII.items():
        ours = {m: _row(d, param)["sensitivity"] for m, d in modes.items()}
        rows.append(
            {
                "param": param,
                "paper": paper,
                "pamjax": ours,
                "diff": {m: v - paper for m, v in ours.items()},
            }
        )
    table_vi = {
        "deltas": list(pv.TABLE_VI_DELTAS),
        "paper": list(pv.TABLE_VI_K_SHIFTS_B0),
        "pamjax": {m: _row(d, "B0")["k_shifts"] for m, d in modes.items()},
    }
    _plots().plot_sensitivity(
        [r["param"] for r in rows],
        [r["paper"] for r in rows],
        {m: [r["pamjax"][m] for r in rows] for m in modes},
        out / "sensitivity.png",
    )
    return {
        "modes": {
            m: {"k_opt": d["k_opt"], "cost": d["cost"], "rows": d["rows"]} for m, d in modes.items()
        },
        "table_vii": rows,
        "table_vi": table_vi,
        "note": (
            "matched: the controller's model moves with the perturbed muscle (design "
            "sensitivity); mismatch: the controller keeps the nominal model (robustness). The "
            "paper does not say which it used. K* is re-found on the dense grid (refined) for each "
            "of the 24 perturbations, all in one batched call per mode."
        ),
        "figures": ["sensitivity.png"],
    }


def _row(result: dict[str, Any], param: str) -> dict[str, Any]:
    return next(r for r in result["rows"] if r["param"] == param)
