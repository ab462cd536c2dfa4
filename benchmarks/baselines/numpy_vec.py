"""The paper's loop and cost (eqs 7-11, 14, 19-21) vectorised with NumPy over a batch.

What a careful NumPy user writes: the Euler loop stays a Python loop over the S steps, and each
step is a handful of whole-array operations over the batch. The batch is the spring constants `ks`
and, for sweeps, any coefficient given as an array (broadcast against `ks`), so the same function
is the baseline for batched cost rollouts and for Monte Carlo sweeps. Written as a careful NumPy
user would: loop-invariant constants hoisted out of the step loop, the work arrays allocated once
and updated by in-place ufuncs (`out=`), the load's sine skipped when there is no load (as
pamjax skips it), and a big batch rolled out in cache-sized blocks.

It reads coefficients from a pamjax `Scenario` (or `overrides`) but uses none of pamjax's model
code. Same options as `python_loop`: both damping laws, `scenario.model`, `smoothing > 0`.
"""

from __future__ import annotations

import math

import numpy as np

from .python_loop import INFEASIBLE_COST

_MUSCLE = ("F0", "F1", "K0", "K1", "B0", "B1", "B2", "B3")
#: Elements per block of a big batch (`total_cost`): 16384 float64 = 128 KiB per work array, the
#: fastest of 4096 ... 1e6 on the 2-core benchmark machine (2.5x the whole batch at 1e6).
BLOCK = 16_384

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
    C1, C2, C3, xd, u_max = (p[n] for n in ("C1", "C2", "C3", "xd", "u_max"))
    w = 1.0 + p["alpha"]
    shape = np.broadcast_shapes(
        k.shape, *(v.shape for v in p.values()), *(v.shape for v in c.values())
    )
    # Hoisted loop invariants of eqs 8-9 (controller model c_*, plant p_*), grouped as pamjax's
    # plant groups them (reciprocals of m and m r), so the two agree to round-off.
    two_m = 2.0 / p["m"]
    two_mr = two_m / p["r"]
    gravity = p["M"] * p["g0"] * p["L"] * (two_mr / p["r"])
    has_load = bool(np.any(gravity != 0))  # pamjax skips the sine without a load; so do we
    c_f0, c_kx, c_bx = (c["F0"] - p["FL"]) * two_mr, (c["K0"] + k) * two_m, c["B0"] * two_m
    c_g0, c_gx, c_gv = c["F1"] * two_mr, c["K1"] * two_m, c["B1"] * two_m
    p_f0, p_kx = (p["F0"] - p["FL"]) * two_mr, (p["K0"] + k) * two_m
    p_g0, p_gx = p["F1"] * two_mr, p["K1"] * two_m
    p_bx, p_bv = p["B0"] * two_m, p["B1"] * two_m
    p_bx_down, p_bv_down = -p["B2"] * two_m, -p["B3"] * two_m
    x1 = np.broadcast_to(np.asarray(scenario.x1_0, dtype), shape).copy()
    x2 = np.broadcast_to(np.asarray(scenario.x2_0, dtype), shape).copy()
    u_prev, cost = np.zeros(shape, dtype), np.zeros(shape, dtype)
    # Work arrays, reused every step (in-place ufuncs: no temporaries of the batch's size).
    e, f, g, t, delta, num, u, load = (np.empty(shape, dtype) for _ in range(8))
    singular = np.empty(shape, bool)
    for _ in range(scenario.n_steps):
        np.subtract(xd, x1, out=e)
        cost += _step_error(x1, xd, p["alpha"], eps) if eps else _exact_error(e, w, t)
        if has_load:
            np.sin(x1, out=load)
            load *= gravity
        _drift(c_f0, c_kx, c_bx, x1, x2, load if has_load else None, f, t)
        _drift(c_g0, c_gx, c_gv, x1, x2, None, g, t)
        # eq 14: (e + C1 e' - f + C2 sgn(delta) + C3 delta) / g, e' = -x2, delta = C1 e - x2
        np.multiply(C1, e, out=delta)
        delta -= x2
        np.multiply(C1, x2, out=num)
        np.subtract(e, num, out=num)
        num -= f
        num += _sign(delta, eps) * C2 if eps else np.multiply(np.sign(delta, out=t), C2, out=t)
        num += np.multiply(C3, delta, out=t)
        np.less(np.abs(g, out=t), g_min, out=singular)
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(num, g, out=u)
        if singular.any():  # saturate toward the side that reduces delta
            u[singular] = np.where(num * g >= 0, u_max, 0.0)[singular]
        u = _clip(u, u_max, eps) if eps else np.clip(u, 0.0, u_max, out=u)
        if switching:
            deflating = u < u_prev
            b_x, b_v = np.where(deflating, p_bx_down, p_bx), np.where(deflating, p_bv_down, p_bv)
        else:
            b_x, b_v = p_bx, p_bv
        _drift(p_f0, p_kx, b_x, x1, x2, load if has_load else None, f, t)
        _drift(p_g0, p_gx, b_v, x1, x2, None, g, t)
        # eq 19: x1 += T x2, x2 += T (f + g u)
        np.multiply(g, u, out=g)
        g += f
        g *= T
        x1 += np.multiply(x2, T, out=t)
        x2 += g
        u_prev, u = u, u_prev
    return cost + _step_error(x1, xd, p["alpha"], eps)


def _exact_error(e, w, out):
    """Eq 20 from e = xd - x: e + (1 + alpha) max(-e, 0), into `out`."""
    np.negative(e, out=out)
    np.maximum(out, 0.0, out=out)
    out *= w
    out += e
    return out


def _drift(a, b, c, x1, x2, load, out, tmp):
    """a - b x1 - c x2 (- load), the affine forms of eqs 8-9, into `out` (`tmp` is scratch)."""
    np.multiply(b, x1, out=out)
    np.subtract(a, out, out=out)
    out -= np.multiply(c, x2, out=tmp)
    if load is not None:
        out -= load
    return out


def total_cost(ks, scenario, overrides=None, dtype=np.float64, block=BLOCK):
    """Eq 21 for every K in `ks`: the rollout's error where K > 0, else 10e10 + |K|.

    The batch (`ks` broadcast with `overrides`) is rolled out `block` elements at a time (None:
    all at once): each block's work arrays stay in cache for all S steps instead of streaming
    the whole batch through memory at every step.
    """
    k = np.asarray(ks, dtype)
    overrides = {n: np.asarray(v, dtype) for n, v in (overrides or {}).items()}
    shape = np.broadcast_shapes(k.shape, *(v.shape for v in overrides.values()))
    if block is None or math.prod(shape) <= block:
        return _total_cost(k, scenario, overrides, dtype)
    k = np.broadcast_to(k, shape).ravel()
    flat = {n: np.broadcast_to(v, shape).ravel() for n, v in overrides.items()}
    out = np.empty(k.size, dtype)
    for start in range(0, k.size, block):
        part = slice(start, start + block)
        out[part] = _total_cost(k[part], scenario, {n: v[part] for n, v in flat.items()}, dtype)
    return out.reshape(shape)


def _total_cost(k, scenario, overrides, dtype):
    feasible = k > 0
    costs = cost_rollout(np.where(feasible, k, 1.0), scenario, overrides, dtype)
    return np.where(feasible, costs, dtype(INFEASIBLE_COST) + np.abs(k)).astype(dtype)
