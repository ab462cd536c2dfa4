"""The paper's loop and cost (eqs 7-11, 14, 19-21) vectorised with NumPy over a batch.

What a careful NumPy user writes: the Euler loop stays a Python loop over the S steps, and each
step is a handful of whole-array operations over the batch. The batch is the spring constants `ks`
and, for sweeps, any coefficient given as an array (broadcast against `ks`), so the same function
is the baseline for batched cost rollouts and for Monte Carlo sweeps. Loop-invariant constants are
hoisted out of the step loop, as a NumPy user would.

It reads coefficients from a pamjax `Scenario` (or `overrides`) but uses none of pamjax's model
code. Same options as `python_loop`: both damping laws, `scenario.model`, `smoothing > 0`.
"""

from __future__ import annotations

import numpy as np

from .python_loop import INFEASIBLE_COST

_MUSCLE = ("F0", "F1", "K0", "K1", "B0", "B1", "B2", "B3")
_NUMERIC = (*_MUSCLE, "m", "r", "FL", "M", "L", "g0", "C1", "C2", "C3", "xd", "alpha", "u_max")


def _relu(x, eps):
    return np.maximum(x, 0.0) if eps == 0 else eps * np.logaddexp(0.0, x / eps)


def _sign(x, eps):
    return np.sign(x) if eps == 0 else np.tanh(x / eps)


def _clip(u, upper, eps):
    if eps == 0:
        return np.clip(u, 0.0, upper)
    width = eps * upper
    return upper - _relu(upper - _relu(u, width), width)


def _step_error(x, xd, alpha, eps):
    d = xd - x
    return d + (1.0 + alpha) * _relu(-d, eps)


def cost_rollout(ks, scenario, overrides=None, dtype=np.float64):
    """Sum of eq 20 over x(0) ... x(S) for every K in `ks` (> 0), shape = broadcast of the inputs.

    `overrides` maps coefficient names to arrays (e.g. sampled K0 for a sweep); they change the
    plant and, when `scenario.model` is None, the controller's model too (matched). `dtype` is the
    working precision (float64 or float32).
    """
    overrides = dict(overrides or {})
    p = {n: np.asarray(overrides.get(n, getattr(scenario, n)), dtype) for n in _NUMERIC}
    model = scenario.model
    c = {n: (p[n] if model is None else np.asarray(getattr(model, n), dtype)) for n in _MUSCLE}
    k = np.asarray(ks, dtype)
    eps, T, g_min = scenario.smoothing, dtype(scenario.T), scenario.g_min
    switching = scenario.damping == "switching"
    m, r, C1, C2, C3, xd, alpha = (p[n] for n in ("m", "r", "C1", "C2", "C3", "xd", "alpha"))
    shape = np.broadcast_shapes(
        k.shape, *(v.shape for v in p.values()), *(v.shape for v in c.values())
    )
    # Hoisted loop invariants of eqs 8-9 (controller model c_*, plant p_*).
    two_m, two_mr = 2.0 / m, 2.0 / (m * r)
    gravity = 2.0 * p["M"] * p["g0"] * p["L"] / (m * r * r)
    c_f0, c_kx = (c["F0"] - p["FL"]) * two_mr, (c["K0"] + k) * two_m
    c_bx, c_g0, c_gx, c_gv = (
        c["B0"] * two_m,
        c["F1"] * two_mr,
        c["K1"] * r * two_mr,
        c["B1"] * r * two_mr,
    )
    p_f0, p_kx = (p["F0"] - p["FL"]) * two_mr, (p["K0"] + k) * two_m
    p_g0, p_gx = p["F1"] * two_mr, p["K1"] * r * two_mr
    x1 = np.broadcast_to(np.asarray(scenario.x1_0, dtype), shape).copy()
    x2 = np.broadcast_to(np.asarray(scenario.x2_0, dtype), shape).copy()
    u_prev = np.zeros(shape, dtype)
    cost = np.zeros(shape, dtype)
    for _ in range(scenario.n_steps):
        cost += _step_error(x1, xd, alpha, eps)
        sin_x1 = np.sin(x1) * gravity
        f = c_f0 - c_kx * x1 - c_bx * x2 - sin_x1
        g = c_g0 - c_gx * x1 - c_gv * x2
        e = xd - x1
        delta = C1 * e - x2
        numerator = e - C1 * x2 - f + C2 * _sign(delta, eps) + C3 * delta
        singular = np.abs(g) < g_min
        with np.errstate(divide="ignore", invalid="ignore"):
            u_raw = np.where(singular, np.where(numerator * g >= 0, p["u_max"], 0.0), numerator / g)
        u = _clip(u_raw, p["u_max"], eps)
        if switching:
            deflating = u < u_prev
            b_a = np.where(deflating, -p["B2"], p["B0"])
            b_b = np.where(deflating, -p["B3"], p["B1"])
        else:
            b_a, b_b = p["B0"], p["B1"]
        f = p_f0 - p_kx * x1 - b_a * two_m * x2 - sin_x1
        g = p_g0 - p_gx * x1 - b_b * r * two_mr * x2
        x1, x2 = x1 + T * x2, x2 + T * (f + g * u)  # eq 19
        u_prev = u
    return cost + _step_error(x1, xd, alpha, eps)


def total_cost(ks, scenario, overrides=None, dtype=np.float64):
    """Eq 21 for every K in `ks`: the rollout's error where K > 0, else 10e10 + |K|."""
    k = np.asarray(ks, dtype)
    feasible = k > 0
    costs = cost_rollout(np.where(feasible, k, 1.0), scenario, overrides, dtype)
    return np.where(feasible, costs, dtype(INFEASIBLE_COST) + np.abs(k)).astype(dtype)
