"""Section 6: compile time of each jitted entry point.

Entry points that are `jax.jit` functions are compiled ahead of time (`.lower(...).compile()`),
which never hits a cache, so each number is a fresh trace + lower + XLA compile. Public
functions that jit internally (the multi-start GDM, the sensitivity table, the sweep) are timed
as their first call after `jax.clear_caches()` minus a steady-state call (from sections 3-5).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

import pamjax
import pamjax.optimize

from . import _gradients, _optimise, _rollouts
from ._cases import spring_constants
from ._timing import Config, time_compile


def _jitted(fn):
    """`fn` itself if it is a `jax.jit` function, else `jax.jit(fn)` (same program, AOT-able)."""
    return fn if hasattr(fn, "lower") else jax.jit(fn)


def run(cfg: Config, scenario: pamjax.Scenario, sections: dict[str, Any]) -> dict[str, Any]:
    """AOT compile times, plus the first-call overheads measured by the other sections."""
    k = jnp.asarray(300.0)
    ks = jnp.asarray(spring_constants(1000))
    grid = pamjax.optimize.k_grid(cfg.grid_n)
    aot = {
        "total_cost (scalar)": time_compile(_jitted(pamjax.total_cost), k, scenario),
        "vmap(total_cost) batch 1e3": time_compile(_rollouts._batched_cost, ks, scenario),
        "vmap(total_cost) batch 1e6": time_compile(
            _rollouts._batched_cost, jax.ShapeDtypeStruct((1_000_000,), jnp.float64), scenario
        ),
        f"grid_optimum ({cfg.grid_n} K)": time_compile(_optimise._grid_optimum, scenario, grid),
    }
    for method in _gradients.METHODS:
        aot[f"gradient {method} (scalar)"] = time_compile(
            _gradients.jitted(method, False), k, scenario
        )
        aot[f"gradient {method} batch 1e3"] = time_compile(
            _gradients.jitted(method, True), ks, scenario
        )
    derived: dict[str, Any] = {}
    opt = sections.get("optimise", {})
    for name in ("gdm_fdm", "gdm_autodiff"):
        case = opt.get(name, {})
        if "compile_estimate_s" in case:
            derived[f"gdm_multistart grad={name[4:]} (5 starts)"] = case["compile_estimate_s"]
    for mode, res in sections.get("sensitivity", {}).get("modes", {}).items():
        grid_case = res.get("grid", {})
        if "first_s" in grid_case:
            derived[f"sensitivity_table {mode} grid"] = grid_case["first_s"] - grid_case["median_s"]
    sweep = sections.get("sweep", {}).get("pamjax", {})
    if "first_warmup_s" in sweep:
        # One-chunk sweeps in a fresh process: the first call compiles, the second is cached.
        name = f"sweep, first call minus second ({sweep['warmup_samples']} samples)"
        derived[name] = sweep["first_warmup_s"] - sweep["warmup_s"]
    return {
        "aot": aot,
        "first_call_minus_steady_s": derived,
        "note": "AOT: fresh trace+lower+compile; derived: first call minus a steady-state call",
    }
