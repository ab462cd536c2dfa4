"""Section 3: finding K*: the paper's 5-start GDM + random walk, and the dense-grid optimum.

- GDM: `pamjax.optimize.gdm_multistart(scenario, STARTS)` (one jitted call, vmapped over the
  five starts of Table III) against the plain-Python port of the same algorithm
  (`benchmarks/baselines/python_gdm.py`, written with the optimiser), run in this process. The
  first pamjax call (after clearing JAX's caches) is trace + compile + run; the headline is the
  median after it.
- Grid: `pamjax.optimize.grid_optimum(scenario, k_grid(n))` under jit against the NumPy argmin
  over the same grid; the plain-Python loop is extrapolated from its per-rollout time.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

import pamjax
import pamjax.optimize

from ._rollouts import spring_constants
from ._timing import Config, load_average, skipped, time_call
from .baselines import numpy_vec

#: Table III's initial spring constants (N/m).
STARTS = (10.0, 100.0, 2000.0, 5000.0, 10000.0)

_grid_optimum = jax.jit(pamjax.optimize.grid_optimum)


def _gdm(cfg: Config, scenario, grad: str) -> dict[str, Any]:
    gdm = getattr(pamjax.optimize, "gdm_multistart", None)
    if gdm is None:
        return skipped("pamjax.optimize.gdm_multistart is not exported yet")
    jax.clear_caches()  # so first_s is trace + compile + run
    res = time_call(lambda: gdm(scenario, STARTS, grad=grad, seed=0), cfg.repeats, warmup=1)
    result = gdm(scenario, STARTS, grad=grad, seed=0)
    res["compile_estimate_s"] = res["first_s"] - res["median_s"]
    res["k_opt"] = [float(k) for k in result.k_opt]
    res["cost"] = [float(c) for c in result.cost]
    res["iterations"] = [int(i) for i in result.iterations]
    return res


def _replayed_signs(seed: int, n_starts: int):
    """A `sign_source` for the Python port that replays pamjax's PRNG walk draws, memoised.

    The first (untimed) run fills the memo through JAX; the timed runs then read plain lists,
    so the port does the same iterations as pamjax without paying for JAX calls.
    """
    keys = pamjax.optimize.start_keys(seed, n_starts)
    signs_at = jax.jit(pamjax.optimize.walk_signs_at, static_argnums=2)
    length = pamjax.optimize.GdmConfig().max_walk_length
    memo: dict[tuple[int, int], list] = {}

    def replay(i: int, it: int):
        if (i, it) not in memo:
            memo[(i, it)] = np.asarray(signs_at(keys[i], it, length)).tolist()
        return memo[(i, it)]

    return replay


def _python_gdm(cfg: Config, scenario) -> dict[str, Any]:
    try:
        from .baselines import python_gdm
    except ImportError as exc:
        return skipped(f"benchmarks/baselines/python_gdm.py is not there yet ({exc})")
    replay = _replayed_signs(0, len(STARTS))
    repeats = 1 if cfg.quick else 2

    def run():
        return python_gdm.gdm_multistart(scenario, STARTS, seed=0, sign_source=replay)

    res = time_call(run, repeats, warmup=1)
    result = run()
    res["k_opt"] = [float(k) for k in _field(result, "k_opt")]
    res["iterations"] = [int(i) for i in _field(result, "iterations")]
    res["walk_signs"] = "pamjax's PRNG draws replayed (same iterations as pamjax)"
    return res


def _field(result, name: str):
    return result[name] if isinstance(result, dict) else getattr(result, name)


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
    out["python_gdm"] = _python_gdm(cfg, scenario)
    if "skipped" not in out["gdm_fdm"] and "skipped" not in out["python_gdm"]:
        out["speedup_gdm_vs_python"] = out["python_gdm"]["median_s"] / out["gdm_fdm"]["median_s"]
        out["speedup_gdm_vs_python_incl_compile"] = (
            out["python_gdm"]["median_s"] / out["gdm_fdm"]["first_s"]
        )
    out["grid"] = _grid(cfg, scenario, python_per_rollout_s)
    out["load_after"] = load_average()
    return out
