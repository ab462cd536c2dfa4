"""The paper's step-response loop and cost (eqs 7-11, 14, 19-21) in plain Python, `math` only.

What a careful MATLAB-style port looks like: one spring constant at a time, one Euler step per loop
iteration, floats throughout, and, as a careful Python user writes it, every loop invariant (the
per-scenario constants of eqs 8-9, the per-K spring terms) computed once, outside the loop, into
local variables; the exact cost (the paper's) inlined, without function calls inside the loop.
`cost_function(scenario)` does that hoisting once per scenario, so an optimiser calling it pays
only for the rollout. It reads every coefficient from a pamjax `Scenario` (any object with the
same attribute names works) but does not use pamjax's model code, so agreement with
`pamjax.total_cost` is an independent check of both. The constants are grouped as pamjax's plant
groups them (reciprocals of m and m r), so the two agree to round-off.

Supported: both damping laws ("inflation", "switching"), a controller model that differs from the
plant (`scenario.model`), a load (the sine is skipped when M g0 L = 0, as pamjax skips it), and
the smoothed variant (`smoothing > 0`, a second loop calling the smoothed functions).
"""

from __future__ import annotations

import math
from collections.abc import Callable

#: Eq 21's penalty for K <= 0 ("10e10" as printed).
INFEASIBLE_COST = 10e10

_MUSCLE = ("F0", "F1", "K0", "K1", "B0", "B1", "B2", "B3")
_NUMERIC = (*_MUSCLE, "m", "r", "FL", "M", "L", "g0", "C1", "C2", "C3", "xd", "alpha", "u_max")


def _softplus(x: float) -> float:
    # log(1 + e^x) without overflow for large x
    return max(x, 0.0) + math.log1p(math.exp(-abs(x)))


def _relu(x: float, eps: float) -> float:
    return max(x, 0.0) if eps == 0 else eps * _softplus(x / eps)


def _sign(x: float, eps: float) -> float:
    if eps == 0:
        return float((x > 0) - (x < 0))
    return math.tanh(x / eps)


def _clip(u: float, upper: float, eps: float) -> float:
    if eps == 0:
        return min(max(u, 0.0), upper)
    width = eps * upper
    return upper - _relu(upper - _relu(u, width), width)


def _step_error(x: float, xd: float, alpha: float, eps: float) -> float:
    """Eq 20: xd - x below the target, alpha (x - xd) above it."""
    d = xd - x
    return d + (1.0 + alpha) * _relu(-d, eps)


def _constants(scenario) -> dict[str, float]:
    """The loop invariants of eqs 8-9 and 14 for controller (c_*) and plant (p_*), as floats."""
    p = {name: float(getattr(scenario, name)) for name in (*_NUMERIC, "x1_0", "x2_0")}
    model = scenario.model if scenario.model is not None else scenario
    c = {name: float(getattr(model, name)) for name in _MUSCLE}
    two_m = 2.0 / p["m"]
    two_mr = two_m / p["r"]
    return {
        **{n: p[n] for n in ("C1", "C2", "C3", "xd", "alpha", "u_max", "x1_0", "x2_0")},
        "two_m": two_m,
        "c_K0": c["K0"],
        "p_K0": p["K0"],
        "gravity": p["M"] * p["g0"] * p["L"] * (two_mr / p["r"]),
        "c_f0": (c["F0"] - p["FL"]) * two_mr,
        "c_bx": c["B0"] * two_m,
        "c_g0": c["F1"] * two_mr,
        "c_gx": c["K1"] * two_m,
        "c_gv": c["B1"] * two_m,
        "p_f0": (p["F0"] - p["FL"]) * two_mr,
        "p_g0": p["F1"] * two_mr,
        "p_gx": p["K1"] * two_m,
        # plant damping while inflating (eq 2) and, for "switching", while deflating (eq 3)
        "p_bx": p["B0"] * two_m,
        "p_bv": p["B1"] * two_m,
        "p_bx_down": -p["B2"] * two_m,
        "p_bv_down": -p["B3"] * two_m,
        "T": float(scenario.T),
        "g_min": float(scenario.g_min),
        "eps": float(scenario.smoothing),
    }


def _exact_rollout(k: float, c: dict[str, float], n_steps: int, switching: bool) -> float:
    """Sum of eq 20 over x(0) ... x(n_steps), the exact (unsmoothed) cost, invariants in locals."""
    C1, C2, C3, xd, u_max, T, g_min = (
        c[n] for n in ("C1", "C2", "C3", "xd", "u_max", "T", "g_min")
    )
    w = 1.0 + c["alpha"]
    gravity = c["gravity"]
    c_f0, c_bx, c_g0, c_gx, c_gv = c["c_f0"], c["c_bx"], c["c_g0"], c["c_gx"], c["c_gv"]
    p_f0, p_g0, p_gx, p_bx, p_bv = (c[n] for n in ("p_f0", "p_g0", "p_gx", "p_bx", "p_bv"))
    p_bx_down, p_bv_down = c["p_bx_down"], c["p_bv_down"]
    c_kx, p_kx = (c["c_K0"] + k) * c["two_m"], (c["p_K0"] + k) * c["two_m"]
    x1, x2, u_prev, cost = c["x1_0"], c["x2_0"], 0.0, 0.0
    for _ in range(n_steps):
        e = xd - x1
        cost += e + w * (-e if e < 0.0 else 0.0)  # eq 20
        load = gravity * math.sin(x1) if gravity else 0.0
        # Eq 14 with the controller's model (inflation damping, eqs 8-9).
        f = c_f0 - c_kx * x1 - c_bx * x2 - load
        g = c_g0 - c_gx * x1 - c_gv * x2
        delta = C1 * e - x2
        num = e - C1 * x2 - f + (C2 if delta > 0.0 else -C2 if delta < 0.0 else 0.0) + C3 * delta
        if -g_min < g < g_min:  # singular: saturate toward the side that reduces delta
            u = u_max if num * g >= 0.0 else 0.0
        else:
            u = num / g
            if u < 0.0:
                u = 0.0
            elif u > u_max:
                u = u_max
        # The plant (its own coefficients; eq 3 damping while deflating if switching).
        if switching and u < u_prev:
            b_x, b_v = p_bx_down, p_bv_down
        else:
            b_x, b_v = p_bx, p_bv
        f = p_f0 - p_kx * x1 - b_x * x2 - load
        g = p_g0 - p_gx * x1 - b_v * x2
        x1, x2 = x1 + T * x2, x2 + T * (f + g * u)  # eq 19, forward Euler
        u_prev = u
    e = xd - x1
    return cost + e + w * (-e if e < 0.0 else 0.0)


def _smoothed_rollout(k: float, c: dict[str, float], n_steps: int, switching: bool) -> float:
    """As `_exact_rollout` with `smoothing = eps > 0`: sgn, the valve clip and eq 20's corner
    replaced by the smoothed functions (tanh, softplus), called per step. Not timed by the
    benchmarks (they use the paper's exact cost); here so the tests cover the smoothed model."""
    eps, xd, alpha, u_max, T = c["eps"], c["xd"], c["alpha"], c["u_max"], c["T"]
    C1, C2, C3, gravity = c["C1"], c["C2"], c["C3"], c["gravity"]
    c_kx, p_kx = (c["c_K0"] + k) * c["two_m"], (c["p_K0"] + k) * c["two_m"]
    x1, x2, u_prev, cost = c["x1_0"], c["x2_0"], 0.0, 0.0
    for _ in range(n_steps):
        cost += _step_error(x1, xd, alpha, eps)
        load = gravity * math.sin(x1) if gravity else 0.0
        f = c["c_f0"] - c_kx * x1 - c["c_bx"] * x2 - load
        g = c["c_g0"] - c["c_gx"] * x1 - c["c_gv"] * x2
        e = xd - x1
        delta = C1 * e - x2
        num = e - C1 * x2 - f + C2 * _sign(delta, eps) + C3 * delta
        if abs(g) < c["g_min"]:
            u_raw = u_max if num * g >= 0 else 0.0
        else:
            u_raw = num / g
        u = _clip(u_raw, u_max, eps)
        down = switching and u < u_prev
        b_x, b_v = (c["p_bx_down"], c["p_bv_down"]) if down else (c["p_bx"], c["p_bv"])
        f = c["p_f0"] - p_kx * x1 - b_x * x2 - load
        g = c["p_g0"] - c["p_gx"] * x1 - b_v * x2
        x1, x2 = x1 + T * x2, x2 + T * (f + g * u)
        u_prev = u
    return cost + _step_error(x1, xd, alpha, eps)


def cost_function(scenario) -> Callable[[float], float]:
    """Eq 21 as a function of K alone, with the scenario's constants computed once (hoisted)."""
    c = _constants(scenario)
    n_steps, switching = scenario.n_steps, scenario.damping == "switching"
    rollout = _exact_rollout if c["eps"] == 0 else _smoothed_rollout

    def cost(k: float) -> float:
        k = float(k)
        if not k > 0:
            return INFEASIBLE_COST + abs(k)
        return rollout(k, c, n_steps, switching)

    return cost


def total_cost(k: float, scenario) -> float:
    """Eq 21: the rollout's summed error for K > 0, and 10e10 + |K| for K <= 0."""
    return cost_function(scenario)(k)


def total_costs(ks, scenario) -> list[float]:
    """Eq 21 at each K of `ks`, one rollout after another (the plain loop over a batch)."""
    cost = cost_function(scenario)
    return [cost(k) for k in ks]
