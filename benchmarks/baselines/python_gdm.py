"""The paper's GDM + random walk in plain Python (`math` + `random` only), for the benchmarks.

A line-by-line port of `pamjax.optimize._gdm` and `_random_walk` (same algorithm, same reading of
the random walk, same defaults; see docs/optimisers.md), one start after another, with the cost
of `python_loop.cost_function` (eq 21 in plain Python, the scenario's constants hoisted once per
run, not once per rollout) and the options read into locals once per start. Its walk signs come
from `random.Random` seeded per start, or from `sign_source(start_index, iteration)` to replay
pamjax's own PRNG draws (`pamjax.optimize.walk_signs_at`): with those the two give the same K*,
cost, iterations and walks (tests/test_optimize_port.py).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence

from pamjax._paper_values import TABLE_I as _PAPER_TABLE_I

from .python_loop import cost_function

# Table I as (lower bound of the K interval, v1, v2), highest interval first; the last interval
# (0 < K <= 10) is also used for K <= 0. The numbers are the paper's (pamjax._paper_values), the
# lookup is this port's own.
TABLE_I = tuple((low, v1, v2) for (low, _high), v1, v2 in _PAPER_TABLE_I[:-1])
TABLE_I_LAST = _PAPER_TABLE_I[-1][1:]

DEFAULTS = {
    "beta": 0.9,
    "epsilon": 1.0,
    "delta": 1e-4,
    "max_iter": 3000,
    "tries": 3,
    "max_sideways": 1000,
    "max_walk_length": 64,
    "refine": True,
    "rel_step": 1e-6,
    "rtol": 1e-9,
}


def table_steps(k: float) -> tuple[float, float]:
    for bound, v1, v2 in TABLE_I:
        if k > bound:
            return v1, v2
    return TABLE_I_LAST


def _n_long(max_walk_length: int) -> int:
    n = 1
    while 2 ** (n - 1) < max_walk_length:
        n += 1
    return n


def _stage_walk(stage: int, max_walk_length: int) -> tuple[int, float]:
    n_long = _n_long(max_walk_length)
    if stage < n_long:
        return min(2**stage, max_walk_length), 1.0
    return 1, 0.5 ** (stage - n_long + 1)


def _exhausted(stage: int, anchor_k: float, epsilon: float, max_walk_length: int, refine: bool):
    if not refine:
        return stage >= _n_long(max_walk_length)
    _pairs, scale = _stage_walk(stage, max_walk_length)
    return stage >= _n_long(max_walk_length) and table_steps(anchor_k)[0] * scale < epsilon


def _walk(k: float, signs: Sequence[Sequence[float]], pairs: int, scale: float) -> float:
    for j in range(pairs):
        v1, v2 = table_steps(k)
        k = k + scale * (signs[j][0] * v1 + signs[j][1] * v2)
    return k


def _value_and_gradient(fun, k: float, rel_step: float) -> tuple[float, float]:
    h = rel_step * max(abs(k), 1.0)
    f0, f_hi, f_lo = fun(k), fun(k + h / 2), fun(k - h / 2)
    return f0, (f_hi - f_lo) / h  # eq 22


def gdm_minimize(
    fun: Callable[[float], float],
    k_start: float,
    signs: Callable[[int], Sequence[Sequence[float]]],
    random_walk: bool = True,
    **options,
) -> dict:
    """One start: GDM (FDM gradient) + random walk on `fun`; `signs(iteration)` gives a walk's
    (max_walk_length, 2) signs. Returns k_opt, cost, iterations, walks and the K/cost history."""
    o = {**DEFAULTS, **options}
    beta, eps, L = o["beta"], o["epsilon"], o["max_walk_length"]
    rel_step, max_iter, rtol, tries = o["rel_step"], o["max_iter"], o["rtol"], o["tries"]
    max_sideways, refine, delta = o["max_sideways"], o["refine"], o["delta"]
    k, v = float(k_start), 0.0
    anchor_k, anchor_cost = k, math.inf
    best_k, best_cost = k, math.inf
    stage = failures = sideways = walks = it = 0
    k_hist, c_hist = [], []
    while True:
        f, g = _value_and_gradient(fun, k, rel_step)
        finite = math.isfinite(f) and math.isfinite(g)
        f = f if math.isfinite(f) else math.inf
        if f < best_cost:
            best_k, best_cost = k, f
        k_hist.append(k)
        c_hist.append(f)
        g_max = table_steps(k)[0] / eps
        g = min(max(g if finite else 0.0, -g_max), g_max)
        v = beta * v + (1.0 - beta) * g
        k_gd = k - eps * v
        moved = abs(k_gd - k)
        it += 1
        out_of_budget = it >= max_iter
        if not random_walk:
            if finite:
                k = k_gd
            if moved <= delta or not finite or out_of_budget:
                break
            continue
        stuck = moved < eps or not finite
        if not stuck:
            k = k_gd
            if out_of_budget:
                break
            continue
        tol = rtol * abs(anchor_cost) if math.isfinite(anchor_cost) else 0.0
        improved = f < anchor_cost - tol
        tie = not improved and f <= anchor_cost + tol
        if improved or tie:
            anchor_k, anchor_cost = k, f
        free = tie and sideways < max_sideways
        if improved:
            sideways = 0
        elif free:
            sideways += 1
        if improved or free:
            failures, stage = 0, 0
        else:
            failures += 1
            if failures >= tries:
                stage, failures = stage + 1, 0
        if _exhausted(stage, anchor_k, eps, L, refine):
            k = anchor_k
            break
        pairs, scale = _stage_walk(stage, L)
        k = _walk(anchor_k, signs(it - 1), pairs, scale)
        v = 0.0
        walks += 1
        if out_of_budget:
            break
    return {
        "k_start": float(k_start),
        "k_opt": best_k,
        "cost": best_cost,
        "iterations": it,
        "walks": walks,
        "k_history": k_hist,
        "cost_history": c_hist,
    }


def gdm_multistart(
    scenario,
    starts: Sequence[float],
    seed: int = 0,
    sign_source: Callable[[int, int], Sequence[Sequence[float]]] | None = None,
    **options,
) -> dict:
    """GDM + random walk on eq 21 from each start, one after another (the plain-Python baseline).

    Returns a dict of lists: k_start, k_opt, cost, iterations, walks (one entry per start).
    """
    length = options.get("max_walk_length", DEFAULTS["max_walk_length"])
    runs = []
    fun = cost_function(scenario)
    for i, k0 in enumerate(starts):
        if sign_source is None:
            rng = random.Random(seed * 1_000_003 + i)

            def signs(_it, rng=rng):
                return [[rng.choice((-1.0, 1.0)) for _ in range(2)] for _ in range(length)]
        else:

            def signs(it, i=i):
                return sign_source(i, it)

        runs.append(gdm_minimize(fun, k0, signs, **options))
    keys = ("k_start", "k_opt", "cost", "iterations", "walks")
    return {key: [run[key] for run in runs] for key in keys}
