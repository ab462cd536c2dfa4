"""Why the cost path runs at the speed it does: variants of the batched rollout, timed side by side.

Each variant computes eq 21 for the same batch of K (float64 unless stated). They isolate one
suspect each: precision (float32), cache residency (the batch cut into chunks with
`lax.map(batch_size=...)`), the vector divides (`lean`: the same equations written with the
per-scenario constants folded into reciprocals outside the scan, leaving one divide per step),
the gravity sine (zero load in the paper preset, still computed), batched coefficients (a sweep's
rollouts: six PAM coefficients per sample, controller model frozen) and in-kernel sampling (the
sweep's per-sample function without its chunking and host loop). `lean` is written here for the
diagnosis only, for the exact cost with inflation damping and a matched controller.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import pamjax

from ._cases import spring_constants
from ._rollouts import batched_cost, cast_scenario
from ._timing import Config, load_average

SPEC = ("K0", "K1", "B0", "B1", "F0", "F1")


def _poly_sin(x):
    """sin(x), Taylor series to x^17 in Horner form: error < 1e-12 for |x| <= 1.6 rad."""
    x2 = x * x
    acc = jnp.zeros_like(x)
    for n in (17, 15, 13, 11, 9, 7, 5, 3):
        acc = (1.0 - acc) * x2 / (n * (n - 1))
    return x * (1.0 - acc)


def lean_cost(k, s: pamjax.Scenario, gravity: str = "sin"):
    """Eq 21 for K > 0 with loop invariants hoisted and one vector divide per step (eq 14's /g).

    Same equations as pamjax (eqs 8-9, 14 with saturation and the g guard, 19, 20), exact cost,
    inflation damping, matched controller. `gravity="poly"` uses `_poly_sin` (the angles here
    stay well inside its range), `"none"` drops the M g L sin(x1) term, exact only when M = 0
    (the paper preset).
    """
    inv_m, inv_mr = 2.0 / s.m, 2.0 / (s.m * s.r)
    a0, ak, ab = (s.F0 - s.FL) * inv_mr, (s.K0 + k) * inv_m, s.B0 * inv_m
    grav = 2.0 * s.M * s.g0 * s.L / (s.m * s.r**2)
    g0, gx, gv = s.F1 * inv_mr, s.K1 * s.r * inv_mr, s.B1 * s.r * inv_mr
    w = 1.0 + s.alpha

    def body(carry, _):
        x1, x2, cost = carry
        e = s.xd - x1
        cost = cost + e + w * jnp.maximum(-e, 0.0)
        f = a0 - ak * x1 - ab * x2
        if gravity != "none":
            f = f - grav * (jnp.sin(x1) if gravity == "sin" else _poly_sin(x1))
        g = g0 - gx * x1 - gv * x2
        delta = s.C1 * e - x2
        num = e - s.C1 * x2 - f + s.C2 * jnp.sign(delta) + s.C3 * delta
        singular = jnp.abs(g) < s.g_min
        limit = jnp.where(num * g >= 0, s.u_max, 0.0)
        u = jnp.clip(jnp.where(singular, limit, num / jnp.where(singular, 1.0, g)), 0.0, s.u_max)
        return (x1 + s.T * x2, x2 + s.T * (f + g * u), cost), None

    zero = jnp.zeros_like(k)
    (x1, _, cost), _ = jax.lax.scan(body, (zero + s.x1_0, zero + s.x2_0, zero), length=s.n_steps)
    e = s.xd - x1
    return cost + e + w * jnp.maximum(-e, 0.0)


def _sampled_fields(scenario, n: int, seed: int = 0) -> dict[str, jnp.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        name: jnp.asarray(float(getattr(scenario, name)) * (1 + 0.1 * rng.uniform(-1, 1, n)))
        for name in SPEC
    }


def run(cfg: Config, scenario: pamjax.Scenario, sections: dict[str, Any]) -> dict[str, Any]:
    """Time each variant at the largest rollout batch; ratios are pamjax time / variant time."""
    n = max(b for b in cfg.batches if b <= 10_000_000)  # host arrays of 6 sampled fields
    ks = jnp.asarray(spring_constants(n))
    s32 = cast_scenario(scenario, jnp.float32)
    lean = jax.jit(jax.vmap(lean_cost, in_axes=(0, None, None)), static_argnums=2)
    chunked = jax.jit(
        lambda ks, s, size: jax.lax.map(lambda k: pamjax.total_cost(k, s), ks, batch_size=size),
        static_argnums=2,
    )
    fields = _sampled_fields(scenario, n)
    mismatch = scenario.with_mismatched_model()
    per_sample = jax.jit(
        jax.vmap(lambda f, s: pamjax.total_cost(320.0, dataclasses.replace(s, **f)), (0, None))
    )
    reps = 3
    variants = [
        ("pamjax", "vmap(total_cost), as shipped", lambda: batched_cost(ks, scenario)),
        (
            "pamjax float32",
            "every input float32",
            lambda: batched_cost(ks.astype(jnp.float32), s32),
        ),
    ]
    for size in (16_384, 131_072):
        if size < n:
            variants.append(
                (
                    f"chunks of {size:,}",
                    "lax.map(batch_size) over the batch: cache-resident",
                    lambda size=size: chunked(ks, scenario, size),
                )
            )
    variants += [
        (
            "lean",
            "constants folded outside the scan, 1 divide/step",
            lambda: lean(ks, scenario, "sin"),
        ),
        (
            "lean, polynomial sine",
            "as lean, sin(x1) by a degree-17 Taylor polynomial (|x1| < 1.6 rad)",
            lambda: lean(ks, scenario, "poly"),
        ),
        (
            "lean, no sine",
            "as lean, gravity term dropped (M = 0 only)",
            lambda: lean(ks, scenario, "none"),
        ),
        (
            "batched coefficients",
            "sweep rollouts: 6 coefficients per sample, model frozen",
            lambda: per_sample(fields, mismatch),
        ),
    ]
    sampler = _sweep_kernel(mismatch)
    if sampler is not None:
        idx = jnp.arange(n)
        variants.append(
            (
                "sweep kernel",
                "pamjax's per-sample sampling + rollout, one jit, no chunk loop",
                lambda: sampler(idx),
            )
        )
    cases = _interleaved(variants, reps)
    for c in cases:
        c["rollouts_per_s"] = n / c["median_s"]
    base, base_min = cases[0]["median_s"], cases[0]["min_s"]
    for c in cases:
        c["vs_pamjax"] = base / c["median_s"]
        c["vs_pamjax_min"] = base_min / c["min_s"]
    ref = np.asarray(batched_cost(ks, scenario))
    check = np.asarray(lean(ks, scenario, "sin"))
    sweep = sections.get("sweep", {}).get("pamjax", {})
    if "steady_rollouts_per_s" in sweep:
        rate = sweep["steady_rollouts_per_s"]
        cases.append(
            {
                "name": "pamjax.sweep (section 5)",
                "note": "steady rate of the public sweep, chunked",
                "median_s": n / rate,
                "rollouts_per_s": rate,
                "vs_pamjax": base / (n / rate),
            }
        )
    agree = np.abs(check - ref) / np.abs(ref)
    return {
        "about": (
            f"Batch {n:,}, {scenario.n_steps} steps, float64 unless stated; variants timed "
            f"round-robin, median of {reps} (ratios of the minima in the json). `lean` agrees "
            f"with pamjax to {np.median(agree):.1e} relative (median; max {agree.max():.1e}: "
            "the discrete sign of eq 14 amplifies round-off where the sliding mode chatters)."
        ),
        "load_before": load_average(),
        "cases": cases,
    }


def _interleaved(variants, repeats: int) -> list[dict[str, Any]]:
    """Time the variants round-robin (after one warm-up each), so that a change in the load of a
    shared machine hits every variant alike; median and min per variant."""
    for _, _, fn in variants:
        jax.block_until_ready(fn())
    times: list[list[float]] = [[] for _ in variants]
    for _ in range(repeats):
        for i, (_, _, fn) in enumerate(variants):
            t0 = time.perf_counter()
            jax.block_until_ready(fn())
            times[i].append(time.perf_counter() - t0)
    return [
        {"name": name, "note": note, "median_s": statistics.median(ts), "min_s": min(ts)}
        for (name, note, _), ts in zip(variants, times, strict=True)
    ]


def _sweep_kernel(mismatch):
    """pamjax's sweep per-sample function (sampling + rollout) jitted over an index vector."""
    try:
        from pamjax.analysis._distributions import DEFAULT_SPEC, sample_scenario
    except ImportError:
        return None
    key = jax.random.key(0)
    return jax.jit(
        jax.vmap(
            lambda i: pamjax.total_cost(320.0, sample_scenario(mismatch, DEFAULT_SPEC, key, i))
        )
    )
