"""Section 2: one gradient of eq 21 in K: FDM (eq 22, 2 rollouts) vs jvp vs grad, and batched.

Uses `pamjax.cost_gradient(k, scenario, method)` when pamjax exports it; otherwise the same three
methods written here directly on `pamjax.total_cost` (recorded as `"api"`). Baselines: the FDM of
eq 22 with the plain-Python loop (2 rollouts per gradient) and with NumPy (2 rollouts per K, all
K of the batch at once). Autodiff has no baseline: the ports are not differentiable.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import pamjax

from ._cases import spring_constants
from ._timing import Config, load_average, time_call
from .baselines import numpy_vec, python_loop

METHODS = ("fdm", "jvp", "grad")
REL_STEP = 1e-6  # FDM step dK = REL_STEP * max(|K|, 1), as pamjax's default


def _direct(k, scenario, method: str):
    """The three gradient methods on `pamjax.total_cost`, for when `cost_gradient` is missing."""
    if method == "grad":
        return jax.grad(pamjax.total_cost)(k, scenario)
    if method == "jvp":
        return jax.jvp(lambda v: pamjax.total_cost(v, scenario), (k,), (jnp.ones_like(k),))[1]
    h = REL_STEP * jnp.maximum(jnp.abs(k), 1.0)
    return (pamjax.total_cost(k + h / 2, scenario) - pamjax.total_cost(k - h / 2, scenario)) / h


def gradient_fn():
    """(f(k, scenario, method), api name): pamjax's public gradient if present, else `_direct`."""
    api = getattr(pamjax, "cost_gradient", None)
    if api is not None:
        return api, "pamjax.cost_gradient"
    return _direct, "jax.grad/jax.jvp/eq 22 on pamjax.total_cost (pamjax.cost_gradient missing)"


@functools.cache
def jitted(method: str, batched: bool):
    """The jitted (and for `batched`, vmapped over K) gradient for one method."""
    fn, _ = gradient_fn()
    one = functools.partial(fn, method=method)
    if batched:
        return jax.jit(jax.vmap(one, in_axes=(0, None)))
    return jax.jit(one)


def _python_fdm(k: float, scenario) -> float:
    h = REL_STEP * max(abs(k), 1.0)
    hi = python_loop.total_cost(k + h / 2, scenario)
    return (hi - python_loop.total_cost(k - h / 2, scenario)) / h


def _numpy_fdm(ks, scenario):
    h = REL_STEP * np.maximum(np.abs(ks), 1.0)
    hi = numpy_vec.total_cost(ks + h / 2, scenario)
    return (hi - numpy_vec.total_cost(ks - h / 2, scenario)) / h


def run(cfg: Config, scenario: pamjax.Scenario) -> dict[str, Any]:
    """Single and batched gradients for each method, with the FDM baselines."""
    _, api = gradient_fn()
    batch = 100 if cfg.quick else 1_000
    k = jnp.asarray(300.0)
    ks = jnp.asarray(spring_constants(batch))
    out: dict[str, Any] = {"load_before": load_average(), "api": api, "k": 300.0, "batch": batch}
    single, batched = {}, {}
    for method in METHODS:
        one = jitted(method, False)
        single[method] = time_call(lambda one=one: one(k, scenario), cfg.repeats * 5, warmup=2)
        many = jitted(method, True)
        batched[method] = time_call(lambda many=many: many(ks, scenario), cfg.repeats, warmup=1)
        batched[method]["per_gradient_s"] = batched[method]["median_s"] / batch
    py = time_call(lambda: _python_fdm(300.0, scenario), cfg.repeats, warmup=1)
    npy = time_call(lambda: _numpy_fdm(spring_constants(batch), scenario), cfg.repeats, warmup=1)
    out["single"], out["batched"] = single, batched
    out["python_fdm_single"], out["numpy_fdm_batched"] = py, npy
    out["speedup_fdm_single_vs_python"] = py["median_s"] / single["fdm"]["median_s"]
    out["speedup_fdm_batched_vs_numpy"] = npy["median_s"] / batched["fdm"]["median_s"]
    out["grad_over_rollout_pair"] = batched["grad"]["median_s"] / batched["fdm"]["median_s"]
    out["values_at_k"] = {m: float(jitted(m, False)(k, scenario)) for m in METHODS}
    out["values_at_k"]["python_fdm"] = _python_fdm(300.0, scenario)
    out["load_after"] = load_average()
    return out
