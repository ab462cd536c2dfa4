"""Section 3: finding K*: the paper's 5-start GDM + random walk, and the dense-grid optimum.

- GDM: `pamjax.optimize.gdm_multistart(scenario, STARTS)` (one jitted call over the five starts
  of Table III) against the plain-Python port of the same algorithm
  (`benchmarks/baselines/python_gdm.py`) replaying pamjax's walk draws, so both make the same
  iterations; run in this process. The first pamjax call (after clearing JAX's caches) is trace
  + compile + run; the headline is the median after it. The variants: `lookahead` 2, 4, 8 (the
  speculative driver, same results) and XLA's default small-loop threshold (a fresh process with
  `PAMJAX_XLA_TUNING=0`).
- Grid: `pamjax.optimize.grid_optimum(scenario, k_grid(n))` under jit against the NumPy argmin
  over the same grid; the plain-Python loop is extrapolated from its per-rollout time.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

import pamjax
import pamjax.optimize

from ._cases import STARTS, replayed_signs, spring_constants
from ._cold import child
from ._timing import Config, load_average, time_call
from .baselines import numpy_vec

#: `lookahead` values timed beside the default (1).
LOOKAHEADS = (2, 4, 8)

_grid_optimum = jax.jit(pamjax.optimize.grid_optimum)


def _gdm(cfg: Config, scenario, grad: str, **options) -> dict[str, Any]:
    jax.clear_caches()  # so first_s is trace + compile + run
    gdm = pamjax.optimize.gdm_multistart
    res = time_call(lambda: gdm(scenario, STARTS, grad=grad, seed=0, **options), cfg.repeats, 1)
    result = gdm(scenario, STARTS, grad=grad, seed=0, **options)
    res["compile_estimate_s"] = res["first_s"] - res["median_s"]
    res["k_opt"] = [float(k) for k in result.k_opt]
    res["cost"] = [float(c) for c in result.cost]
    res["iterations"] = [int(i) for i in result.iterations]
    return res


def _python_gdm(cfg: Config, scenario) -> dict[str, Any]:
    from .baselines import python_gdm

    replay = replayed_signs(0, len(STARTS))
    repeats = 1 if cfg.quick else 3

    def run():
        return python_gdm.gdm_multistart(scenario, STARTS, seed=0, sign_source=replay)

    res = time_call(run, repeats, warmup=1)
    result = run()
    res["k_opt"] = [float(k) for k in result["k_opt"]]
    res["cost"] = [float(c) for c in result["cost"]]
    res["iterations"] = [int(i) for i in result["iterations"]]
    res["walk_signs"] = "pamjax's PRNG draws replayed (same iterations as pamjax)"
    return res


def _untuned(cfg: Config) -> dict[str, Any]:
    """The default GDM in a fresh process with XLA's default small-loop threshold."""
    runs = [child("gdm", 0, 300, PAMJAX_XLA_TUNING="0") for _ in range(cfg.cold_runs)]
    good = [r for r in runs if "skipped" not in r]
    if not good:
        return runs[0]
    return {
        "median_s": min(r["second_s"] for r in good),
        "first_s": min(r["first_s"] for r in good),
        "note": "PAMJAX_XLA_TUNING=0, fresh process; best second call of the runs",
    }


def _grid(cfg: Config, scenario, python_per_rollout_s: float) -> dict[str, Any]:
    n = cfg.grid_n
    ks = pamjax.optimize.k_grid(n)
    ks_np = spring_constants(n)
    res = time_call(lambda: _grid_optimum(scenario, ks), cfg.repeats, warmup=1)
    k_opt, cost = _grid_optimum(scenario, ks)
    res.update(n=n, k_opt=float(k_opt), cost=float(cost))
    npy = time_call(lambda: ks_np[np.argmin(numpy_vec.total_cost(ks_np, scenario))], 3, 1)
    return {
        "pamjax": res,
        "numpy": npy,
        "python_extrapolated_s": python_per_rollout_s * n,
        "speedup_vs_numpy": npy["median_s"] / res["median_s"],
        "speedup_vs_python": python_per_rollout_s * n / res["median_s"],
    }


def run(cfg: Config, scenario: pamjax.Scenario, python_per_rollout_s: float) -> dict[str, Any]:
    """GDM (FDM gradients as the paper, and autodiff) vs the Python port; the grid optimum."""
    out: dict[str, Any] = {"load_before": load_average(), "starts": list(STARTS)}
    out["gdm_fdm"] = _gdm(cfg, scenario, "fdm")
    out["gdm_autodiff"] = _gdm(cfg, scenario, "autodiff")
    out["lookahead"] = {str(n): _gdm(cfg, scenario, "fdm", lookahead=n) for n in LOOKAHEADS}
    out["gdm_untuned"] = _untuned(cfg)
    out["python_gdm"] = _python_gdm(cfg, scenario)
    port, fdm = out["python_gdm"], out["gdm_fdm"]
    out["same_result_as_port"] = (
        np.allclose(port["k_opt"], fdm["k_opt"], rtol=1e-9, atol=0)
        and np.allclose(port["cost"], fdm["cost"], rtol=1e-9, atol=0)
        and port["iterations"] == fdm["iterations"]
    )
    out["speedup_gdm_vs_python"] = port["median_s"] / fdm["median_s"]
    out["speedup_gdm_vs_python_incl_compile"] = port["median_s"] / fdm["first_s"]
    out["grid"] = _grid(cfg, scenario, python_per_rollout_s)
    out["load_after"] = load_average()
    return out
