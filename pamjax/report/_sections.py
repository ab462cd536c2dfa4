"""The report's sections: each recomputes one table or figure of the paper beside its numbers.

Each `section_*` function computes one part of the reproduction report, draws its figures into
`out` (with `pamjax.plots`) and returns a JSON-ready dict: plain floats, None for "never" (a
response that never settles) and `"figures": [file names]`. The numbers quoted from the paper come
from `pamjax._paper_values`, so every comparison reads `paper` beside `pamjax`. A section calls
the public APIs (`pamjax.optimize.gdm_multistart`, `grad_check`, `sensitivity_table`, ...)
directly: if one is broken the section fails loudly, and `reproduce` records the error.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import _paper_values as pv
from .. import plots
from .._limits import GRID_POINTS
from ..analysis._calibrate import calibration_record
from ..analysis._grad_check import grad_check
from ..analysis._sensitivity import sensitivity_table
from ..model._config import preset
from ..model._cost import costs_at
from ..model._scenario import Scenario
from ..model._simulate import simulate
from ..optimize._gdm import gdm_multistart
from ..optimize._grid import grid_search, k_grid


@dataclasses.dataclass(frozen=True)
class ReportOptions:
    """How fine the report's searches are. `quick` (for tests) coarsens every grid;
    `live_readings` evaluates every model reading instead of quoting the checked record."""

    grid_n: int = GRID_POINTS
    quick: bool = False
    live_readings: bool = False

    @classmethod
    def make(cls, quick: bool = False, live_readings: bool = False) -> ReportOptions:
        return cls(grid_n=301 if quick else GRID_POINTS, quick=quick, live_readings=live_readings)


def diff(ours: float | None, paper: float | None) -> float | None:
    """pamjax - paper, or None where either side is missing or infinite (never settles)."""
    if ours is None or paper is None or not (math.isfinite(ours) and math.isfinite(paper)):
        return None
    return ours - paper


def _costs(ks, scenario: Scenario) -> list[float]:
    """Eq 21 at each K, batched with vmap (one compiled rollout for all of them)."""
    return [float(c) for c in np.asarray(costs_at(ks, scenario))]


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else 1000.0 * seconds


def section_calibration(scenario: Scenario, preset_name: str | None) -> dict[str, Any]:
    """The gains and horizon the scenario uses, and the record of how they were fitted."""
    used = {name: float(getattr(scenario, name)) for name in ("C1", "C2", "C3")}
    used["horizon_s"] = float(scenario.horizon)
    record = calibration_record(preset_name) if preset_name else {}
    if not record:
        why = (
            f"the preset {preset_name!r} carries no calibration record"
            if preset_name
            else "a custom scenario (--config/--set) has no calibration record"
        )
        return {"available": False, "reason": why, "used": used}
    source = "pamjax.calibration_record"
    return {"available": True, "source": source, "used": used, "record": dict(record)}


def section_grid(
    scenario: Scenario, opts: ReportOptions, out: Path, paths: list | None = None
) -> dict[str, Any]:
    """The dense-grid optimum of eq 21 over the paper's range, and the landscape figure.

    `paths`: optional optimiser runs [(label, ks, costs)] drawn on the landscape (Fig 4's runs).
    """
    result = grid_search(scenario, n=opts.grid_n)
    plots.plot_landscape(
        result.ks,
        result.costs,
        out / "landscape.png",
        optimum=(result.k_opt, result.cost),
        paper_points=(pv.TABLE_KS, pv.TABLE_V_SIM),
        paper_optimum=(pv.K_OPT_TEXT, pv.TABLE_III_COST),
        paths=paths or [],
    )
    return {
        "n": opts.grid_n,
        "k_min": float(result.ks[0]),
        "k_max": float(result.ks[-1]),
        "k_opt": result.k_opt,
        "cost": result.cost,
        "paper_k_opt": pv.K_OPT_TEXT,
        "paper_cost": pv.TABLE_III_COST,
        "diff_k_opt": result.k_opt - pv.K_OPT_TEXT,
        "diff_cost": result.cost - pv.TABLE_III_COST,
        "figures": ["landscape.png"],
    }


def section_tables_iv_v(scenario: Scenario, out: Path) -> dict[str, Any]:
    """Table IV (simulation column) and Table V (simulation column) at the tables' five springs."""
    sims = [simulate(k, scenario) for k in pv.TABLE_KS]
    costs = _costs(pv.TABLE_KS, scenario)
    rows_iv = []
    for i, (k, sim) in enumerate(zip(pv.TABLE_KS, sims, strict=True)):
        m = sim.metrics
        ours = {
            "overshoot_rad": m["overshoot_rad"],
            "settling_time_ms": _ms(m["settling_time_s"]),
            "delay_time_ms": _ms(m["delay_time_s"]),
            "steady_state_error_rad": m["steady_state_error_rad"],
        }
        row: dict[str, Any] = {"k": k}
        for name, value in ours.items():
            paper = pv.TABLE_IV_SIM[name][i]
            row[name] = {
                "pamjax": value,
                "paper": None if math.isinf(paper) else paper,
                "paper_never": math.isinf(paper),
                "diff": diff(value, paper),
            }
        row["rise_time_ms"] = _ms(m["rise_time_s"])
        row["saturated_fraction"] = sim.saturated_fraction
        rows_iv.append(row)
    rows_v = [
        {
            "k": k,
            "pamjax": c,
            "paper": p,
            "diff": c - p,
            "rel_diff": (c - p) / p,
            "prototype": proto,
        }
        for k, c, p, proto in zip(
            pv.TABLE_KS, costs, pv.TABLE_V_SIM, pv.TABLE_V_PROTOTYPE, strict=True
        )
    ]
    paper_best = pv.TABLE_KS[int(np.argmin(pv.TABLE_V_SIM))]
    ours_best = pv.TABLE_KS[int(np.argmin(costs))]
    return {
        "table_iv": {"rows": rows_iv},
        "table_v": {
            "rows": rows_v,
            "best_k_paper": paper_best,
            "best_k_pamjax": ours_best,
            "same_best": paper_best == ours_best,
            "rms_rel_diff": float(np.sqrt(np.mean([r["rel_diff"] ** 2 for r in rows_v]))),
        },
    }


def section_fig5(scenario: Scenario, out: Path) -> dict[str, Any]:
    """Fig 5: step responses (angle and pressure) for K = 60, 320, 600, 2000, 8000."""
    sims = [simulate(k, scenario) for k in pv.FIG5_KS]
    plots.plot_step_responses(
        [(f"K = {s.k:g} N/m", s.trajectory) for s in sims],
        scenario,
        out / "fig5_step_responses.png",
        title="Fig 5: simulated step responses",
    )
    return {
        "ks": list(pv.FIG5_KS),
        "total_error_rad": [s.metrics["total_error_rad"] for s in sims],
        "figures": ["fig5_step_responses.png"],
    }


def _experiment(name: str, label: str, scenario: Scenario) -> tuple[dict[str, Any], list]:
    costs = _costs(pv.ADDITIONAL_KS, scenario)
    sims = [simulate(k, scenario) for k in pv.ADDITIONAL_KS]
    best = pv.ADDITIONAL_KS[int(np.argmin(costs))]
    data = {
        "name": name,
        "label": label,
        "xd": float(scenario.xd),
        "M": float(scenario.M),
        "rows": [
            {
                "k": k,
                "total_error_rad": c,
                "overshoot_rad": s.metrics["overshoot_rad"],
                "settling_time_ms": _ms(s.metrics["settling_time_s"]),
                "steady_state_error_rad": s.metrics["steady_state_error_rad"],
                "saturated_fraction": s.saturated_fraction,
            }
            for k, c, s in zip(pv.ADDITIONAL_KS, costs, sims, strict=True)
        ],
        "best_k_pamjax": best,
        "best_k_paper": pv.ADDITIONAL_BEST_K,
        "agrees": best == pv.ADDITIONAL_BEST_K,
    }
    return data, sims


def section_additional(scenario: Scenario, out: Path) -> dict[str, Any]:
    """Section V-C (Figs 7-8): xd = 0.698 and 1.047 rad, and a 250 g load at 0.877 rad.

    The paper shows these on the prototype only; here they are simulated with the same scenario,
    and the best of its springs 60, 300, 600, 2000 N/m is the one with the smallest eq 21 cost.
    """
    cases = [
        (f"xd_{xd:g}", f"xd = {xd:g} rad", scenario.replace(xd=xd)) for xd in pv.ADDITIONAL_XDS
    ]
    cases.append(
        (
            "load_250g",
            f"M = {pv.ADDITIONAL_LOAD_KG:g} kg at xd = {pv.ADDITIONAL_LOAD_XD:g} rad",
            scenario.replace(M=pv.ADDITIONAL_LOAD_KG, xd=pv.ADDITIONAL_LOAD_XD),
        )
    )
    experiments, panels = [], []
    for name, label, s in cases:
        data, sims = _experiment(name, label, s)
        experiments.append(data)
        panels.append((label, s, [(f"K = {sim.k:g} N/m", sim.trajectory) for sim in sims]))
    plots.plot_panels(panels, out / "additional_experiments.png")
    return {
        "experiments": experiments,
        "all_agree": all(e["agrees"] for e in experiments),
        "figures": ["additional_experiments.png"],
    }


#: Eq 21 sums at most a few hundred errors of a few rad; far above this the Euler rollout diverged.
DIVERGED_COST = 1e6  # rad
FLAT_TOL = 1e-6  # rad


def section_units(opts: ReportOptions, out: Path) -> dict[str, Any]:
    """The unit reading: the `paper` preset (Table II as printed) against the SI-consistent `si`.

    Over the grid's K below 9000 N/m: `diverged_fraction` is the share of K whose forward-Euler
    rollout blew up (cost > DIVERGED_COST), `flat_spread_rad` is max - min of eq 21 over the rest,
    and `flat_fraction` the share of K whose cost equals the cost at the smallest K (within
    FLAT_TOL): near 1 means the cost no longer tells springs apart (docs/model.md).
    """
    readings = {}
    curves = []
    for name in ("paper", "si"):
        s = preset(name)
        result = grid_search(s, n=opts.grid_n)
        below = result.ks < 9000.0
        stable = below & (result.costs < DIVERGED_COST)
        readings[name] = {
            "k_opt": result.k_opt,
            "cost": result.cost,
            "table_v_costs": _costs(pv.TABLE_KS, s),
            "diverged_fraction": float(1.0 - np.sum(stable) / np.sum(below)),
            "flat_spread_rad": float(np.ptp(result.costs[stable])) if stable.any() else None,
            "flat_fraction": float(
                np.mean(np.abs(result.costs[below] - result.costs[0]) <= FLAT_TOL)
            ),
            "m": float(s.m),
            "r": float(s.r),
            "u_max": float(s.u_max),
        }
        curves.append((f"{name} preset", result.ks, result.costs))
    plots.plot_landscapes(
        curves, out / "units_landscape.png", title="Unit reading: eq 21 vs K", y_max=100.0
    )
    return {
        "table_ks": list(pv.TABLE_KS),
        "paper_table_v": list(pv.TABLE_V_SIM),
        "readings": readings,
        "figures": ["units_landscape.png"],
    }


def section_gdm(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Table III (the paper's GDM + random walk, FDM gradients, five starts) and Fig 4.

    Also hands the runs' paths to the landscape figure (`_paths`, not written to the JSON).
    """
    seed = 0
    result = gdm_multistart(scenario, pv.TABLE_III_STARTS, grad="fdm", seed=seed)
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
    # Fig 4 shows the start K = 10000 N/m; every start is drawn, that one thicker.
    starts = [float(k) for k in result.k_start]
    emphasis = starts.index(pv.FIG4_START) if pv.FIG4_START in starts else None
    runs = [(f"from K = {k:g} N/m" + (" (Fig 4's)" if i == emphasis else ""), ks, cs)
            for i, (k, (_, ks, cs)) in enumerate(zip(starts, paths, strict=True))]  # fmt: skip
    plots.plot_convergence(
        runs,
        out / "fig4_convergence.png",
        paper_k=pv.K_OPT_TEXT,
        title=f"Fig 4: GDM + random walk from each of Table III's starts (FDM, seed {seed})",
        emphasis=emphasis,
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
    r = grad_check(scenario, n=25 if opts.quick else 61)
    plots.plot_grad_check(r.k, r.autodiff, r.fdm, r.kink, out / "grad_check.png")
    return {
        "summary": r.summary,
        "points": r.points,
        "note": (
            "Autodiff differentiates the smooth piece of eq 21 that K lies on; the FDM of eq 22 "
            "takes the secant across its stencil. Where an event (the sign of Delta flipping, the "
            "valve saturating, eq 20 switching branch) falls inside the stencil the two differ: "
            "those points are flagged. On plateaus both are ~0 and their ratio means nothing."
        ),
        "figures": ["grad_check.png"],
    }


def section_sensitivity(scenario: Scenario, opts, out: Path) -> dict[str, Any]:
    """Tables VI-VII (eq 23) in both modes, `matched` and `mismatch`, by the dense grid."""
    ks = k_grid(opts.grid_n)
    results = {m: sensitivity_table(scenario, m, "grid", ks=ks) for m in ("matched", "mismatch")}
    by_param = {m: {row.param: row for row in r.rows} for m, r in results.items()}
    rows = []
    for param, paper in pv.TABLE_VII.items():
        ours = {m: by_param[m][param].sensitivity for m in results}
        diff = {m: v - paper for m, v in ours.items()}
        rows.append({"param": param, "paper": paper, "pamjax": ours, "diff": diff})
    table_vi = {
        "deltas": list(pv.TABLE_VI_DELTAS),
        "paper": list(pv.TABLE_VI_K_SHIFTS_B0),
        "pamjax": {m: list(by_param[m]["B0"].k_shifts) for m in results},
    }
    plots.plot_sensitivity(
        [r["param"] for r in rows],
        [r["paper"] for r in rows],
        {m: [r["pamjax"][m] for r in rows] for m in results},
        out / "sensitivity.png",
    )
    return {
        "modes": {
            m: {"k_opt": r.k_opt, "cost": r.cost, "rows": [row.to_dict() for row in r.rows]}
            for m, r in results.items()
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
