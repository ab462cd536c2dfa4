"""Section 4: Table VII (eq 23): 24 re-optimisations (6 coefficients x 4 deltas) + the nominal.

Times `pamjax.sensitivity_table(scenario, mode, method="grid")` for both modes (one batched call
each), and `method="gdm"` where pamjax supports it. The baseline is the same dense-grid
re-optimisation in NumPy: 25 scenarios, each a vectorised call over the same K grid (the
plain-Python loop is extrapolated from its per-rollout time).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np

import pamjax

from ._cases import spring_constants
from ._timing import Config, load_average, skipped, time_call
from .baselines import numpy_vec

PARAMS = ("K0", "K1", "B0", "B1", "F0", "F1")
DELTAS = (20.0, 10.0, -10.0, -20.0)


def _numpy_table(scenario, mode: str, ks: np.ndarray) -> np.ndarray:
    """K* on `ks` for the nominal and the 24 perturbed scenarios, one NumPy call per scenario."""
    base = scenario.with_mismatched_model() if mode == "mismatch" else scenario
    k_opts = [ks[np.argmin(numpy_vec.total_cost(ks, base))]]
    for name in PARAMS:
        for d in DELTAS:
            # matched: the controller's model moves with the plant (model None follows the plant)
            s = dataclasses.replace(base, **{name: getattr(base, name) + d})
            k_opts.append(ks[np.argmin(numpy_vec.total_cost(ks, s))])
    return np.asarray(k_opts)


def run(cfg: Config, scenario: pamjax.Scenario, python_per_rollout_s: float) -> dict[str, Any]:
    """Both modes with pamjax (grid, and gdm if available) against the NumPy grid baseline."""
    table = getattr(pamjax, "sensitivity_table", None)
    if table is None:
        return skipped("pamjax.sensitivity_table is not exported yet")
    n = cfg.grid_n
    ks_np = spring_constants(n)
    ks = pamjax.optimize.k_grid(n)
    out: dict[str, Any] = {"load_before": load_average(), "grid_points": n, "modes": {}}
    repeats = max(1, cfg.slow_repeats)
    for mode in ("matched", "mismatch"):
        jax.clear_caches()  # so first_s includes the compile of this call
        res: dict[str, Any] = {}
        res["grid"] = time_call(
            lambda mode=mode: table(scenario, mode=mode, method="grid", ks=ks), repeats, 1
        )
        result = table(scenario, mode=mode, method="grid", ks=ks)
        res["grid"]["rows"] = {r.param: r.sensitivity for r in result.rows}
        res["grid"]["k_opt"] = result.k_opt
        if cfg.quick:
            res["gdm"] = skipped("method='gdm' is not run with --quick")
        else:
            try:
                res["gdm"] = time_call(
                    lambda mode=mode: table(scenario, mode=mode, method="gdm"), 1, 1
                )
            except pamjax.InputError as exc:
                res["gdm"] = skipped(f"method='gdm': {exc}")
        res["numpy_grid"] = time_call(lambda mode=mode: _numpy_table(scenario, mode, ks_np), 1, 0)
        res["numpy_k_opt_nominal"] = float(_numpy_table(scenario, mode, ks_np)[0])
        res["python_grid_extrapolated_s"] = python_per_rollout_s * n * 25
        res["speedup_vs_numpy"] = res["numpy_grid"]["median_s"] / res["grid"]["median_s"]
        res["speedup_vs_python"] = res["python_grid_extrapolated_s"] / res["grid"]["median_s"]
        out["modes"][mode] = res
    out["note"] = (
        "pamjax refines each K* by a fine grid (n_fine points) around the coarse optimum, "
        "the NumPy baseline does the coarse grid only, so pamjax does slightly more work"
    )
    out["load_after"] = load_average()
    return out
