"""Section 1: cost rollouts (eq 21) at batch 1, 1e3, 1e6 (1e7, 1e8 on an accelerator), float64/32.

pamjax's cost-only path (`jax.vmap(pamjax.total_cost)` under `jax.jit`; batch 1 calls
`pamjax.total_cost` directly, as a user would) against the plain-Python port of the paper's loop
and the vectorised NumPy version of the same equations (`benchmarks/baselines`). Batches bigger
than a block are also timed blocked: NumPy in blocks of `numpy_vec.BLOCK` (its fastest), pamjax
as `lax.map(total_cost, batch_size=4096)`, so that the working arrays stay in cache over the 143
steps. The plain-Python loop is timed only at small batches and extrapolated per rollout to the
big ones (marked `"extrapolated": true`): at ~6e-5 s a rollout, 1e6 of them would take a minute.
NumPy is extrapolated the same way above 1e6 (from its blocked time per rollout at 1e6).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import pamjax

from ._cases import BLOCK, spring_constants
from ._timing import Config, load_average, time_call
from .baselines import numpy_vec, python_loop

#: NumPy is timed up to this batch and extrapolated per rollout above it.
NUMPY_MAX = 1_000_000

DTYPES = {"float64": (jnp.float64, np.float64), "float32": (jnp.float32, np.float32)}


def cast_scenario(scenario: pamjax.Scenario, dtype) -> pamjax.Scenario:
    """The scenario with every numeric leaf as a `dtype` array (static settings untouched)."""
    return jax.tree.map(lambda x: jnp.asarray(x, dtype), scenario)


_batched_cost = jax.jit(jax.vmap(pamjax.total_cost, in_axes=(0, None)))
_blocked_cost = jax.jit(
    lambda ks, s: jax.lax.map(lambda k: pamjax.total_cost(k, s), ks, batch_size=BLOCK)
)


def batched_cost(ks, scenario):
    """Eq 21 at every K of `ks`: the jitted, vmapped cost-only path (shape = ks.shape)."""
    return _batched_cost(ks, scenario)


def _pamjax_case(n: int, jdt, scenario, cfg: Config) -> dict[str, Any]:
    s = cast_scenario(scenario, jdt)
    if n == 1:
        k = jnp.asarray(300.0, jdt)
        timing = time_call(lambda: pamjax.total_cost(k, s), cfg.repeats * 5, warmup=2)
        return timing
    ks = jnp.asarray(spring_constants(n), jdt)
    repeats = cfg.slow_repeats if n >= 100_000 else cfg.repeats
    timing = time_call(lambda: batched_cost(ks, s), repeats, warmup=1)
    out = np.asarray(batched_cost(ks, s))
    timing["dtype_out"] = str(out.dtype)
    if n > BLOCK and not cfg.accelerator:  # blocking is for CPU caches; a GPU wants the batch
        timing["blocked"] = time_call(lambda: _blocked_cost(ks, s), repeats, warmup=1)
    return timing


def _numpy_case(n: int, ndt, scenario, cfg: Config) -> dict[str, Any]:
    if n > NUMPY_MAX:
        return {"skipped": f"above {NUMPY_MAX:,}: extrapolated"}
    ks = spring_constants(n, ndt)
    # NumPy compiles nothing, so the big batches (seconds each) skip the warm-up call.
    big = n >= 100_000
    repeats = cfg.slow_repeats if big else cfg.repeats
    warmup = 0 if big else 1
    out = time_call(
        lambda: numpy_vec.total_cost(ks, scenario, dtype=ndt, block=None), repeats, warmup
    )
    if n > numpy_vec.BLOCK:
        out["blocked"] = time_call(
            lambda: numpy_vec.total_cost(ks, scenario, dtype=ndt), repeats, warmup
        )
    return out


def best(case: dict[str, Any]) -> float | None:
    """The faster of a case's whole-batch and blocked median times (None if skipped)."""
    if "skipped" in case:
        return None
    return min(case["median_s"], case.get("blocked", {}).get("median_s", float("inf")))


def _python_per_rollout(scenario, cfg: Config) -> dict[str, Any]:
    """Plain-Python seconds per rollout, measured at the largest of `cfg.python_batches`."""
    cases = {}
    for n in cfg.python_batches:
        ks = spring_constants(n).tolist()
        t = time_call(lambda ks=ks: python_loop.total_costs(ks, scenario), 3, warmup=1)
        t["per_rollout_s"] = t["median_s"] / n
        cases[str(n)] = t
    per = cases[str(max(cfg.python_batches))]["per_rollout_s"]
    return {"measured": cases, "per_rollout_s": per}


def check_agreement(scenario, n: int = 64) -> dict[str, float]:
    """Max relative difference of each baseline from pamjax over `n` K (float64)."""
    ks = spring_constants(n)
    ref = np.asarray(batched_cost(jnp.asarray(ks), scenario))
    py = np.asarray(python_loop.total_costs(ks.tolist(), scenario))
    nv = numpy_vec.total_cost(ks, scenario)
    return {
        "n": n,
        "python_max_rel_diff": float(np.max(np.abs(py - ref) / np.abs(ref))),
        "numpy_max_rel_diff": float(np.max(np.abs(nv - ref) / np.abs(ref))),
    }


def run(cfg: Config, scenario: pamjax.Scenario) -> dict[str, Any]:
    """All rollout cases; ratios are baseline time / pamjax time (> 1: pamjax is faster)."""
    out: dict[str, Any] = {"load_before": load_average(), "n_steps": scenario.n_steps}
    out["agreement"] = check_agreement(scenario)
    python = _python_per_rollout(scenario, cfg)
    out["python"] = python
    cases = []
    numpy_per_rollout = {}
    for name, (jdt, ndt) in DTYPES.items():
        for n in cfg.batches:
            pj = _pamjax_case(n, jdt, scenario, cfg)
            npy = _numpy_case(n, ndt, scenario, cfg)
            if "skipped" not in npy:
                numpy_per_rollout[name] = best(npy) / n
            npy_s = best(npy) or numpy_per_rollout[name] * n
            py_s = python["per_rollout_s"] * n
            pj_s = best(pj)
            cases.append(
                {
                    "dtype": name,
                    "batch": n,
                    "pamjax": pj,
                    "numpy": npy,
                    "numpy_s": npy_s,
                    "numpy_extrapolated": "skipped" in npy,
                    "python_s": py_s,
                    "python_extrapolated": n > max(cfg.python_batches),
                    "pamjax_rollouts_per_s": n / pj_s,
                    "numpy_rollouts_per_s": n / npy_s,
                    "speedup_vs_numpy": npy_s / pj_s,
                    "speedup_vmap_vs_numpy": npy_s / pj["median_s"],
                    "speedup_vs_python": py_s / pj_s,
                }
            )
    out["cases"] = cases
    out["load_after"] = load_average()
    return out
