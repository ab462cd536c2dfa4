"""The paper's step-response loop and cost (eqs 7-11, 14, 19-21) in plain Python, `math` only.

This is what a MATLAB-style script ported line by line looks like: one spring constant at a time,
one Euler step per loop iteration, floats throughout. It reads every coefficient from a pamjax
`Scenario` (any object with the same attribute names works) but does not use pamjax's model code,
so agreement with `pamjax.total_cost` is an independent check of both.

Supported: both damping laws ("inflation", "switching"), a controller model that differs from the
plant (`scenario.model`), and the smoothed variant (`smoothing > 0`), each written the same way as
the pamjax docstrings state them.
"""

from __future__ import annotations

import math

#: Eq 21's penalty for K <= 0 ("10e10" as printed).
INFEASIBLE_COST = 10e10

_MUSCLE = ("F0", "F1", "K0", "K1", "B0", "B1", "B2", "B3")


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


def _params(scenario) -> dict[str, float]:
    """Every numeric coefficient as a Python float, plus the controller's muscle under 'c_*'."""
    names = (*_MUSCLE, "m", "r", "FL", "M", "L", "g0", "C1", "C2", "C3", "xd", "alpha", "u_max")
    p = {name: float(getattr(scenario, name)) for name in (*names, "x1_0", "x2_0")}
    model = scenario.model if scenario.model is not None else scenario
    p.update({"c_" + name: float(getattr(model, name)) for name in _MUSCLE})
    return p


def cost_rollout(k: float, scenario) -> float:
    """Sum of eq 20 over x(0) ... x(S), S = scenario.n_steps, for spring constant k > 0 (N/m)."""
    p = _params(scenario)
    eps = float(scenario.smoothing)
    T, g_min, switching = float(scenario.T), float(scenario.g_min), scenario.damping == "switching"
    m, r, FL, C1, xd = p["m"], p["r"], p["FL"], p["C1"], p["xd"]
    gravity = 2.0 * p["M"] * p["g0"] * p["L"] / (m * r * r)
    x1, x2, u_prev, cost = p["x1_0"], p["x2_0"], 0.0, 0.0
    for _ in range(scenario.n_steps):
        cost += _step_error(x1, xd, p["alpha"], eps)
        # Eq 14 with the controller's model (inflation damping, eqs 8-9).
        f = (
            2.0 * (p["c_F0"] - FL) / (m * r)
            - 2.0 * (p["c_K0"] + k) * x1 / m
            - 2.0 * p["c_B0"] * x2 / m
            - gravity * math.sin(x1)
        )
        g = 2.0 * (p["c_F1"] - p["c_K1"] * x1 * r - p["c_B1"] * x2 * r) / (m * r)
        e = xd - x1
        delta = C1 * e - x2
        numerator = e - C1 * x2 - f + p["C2"] * _sign(delta, eps) + p["C3"] * delta
        if abs(g) < g_min:  # singular: saturate toward the side that reduces delta
            u_raw = p["u_max"] if numerator * g >= 0 else 0.0
        else:
            u_raw = numerator / g
        u = _clip(u_raw, p["u_max"], eps)
        # The plant (its own coefficients; eq 3 damping while deflating if switching).
        if switching and u < u_prev:
            b_a, b_b = -p["B2"], -p["B3"]
        else:
            b_a, b_b = p["B0"], p["B1"]
        f = (
            2.0 * (p["F0"] - FL) / (m * r)
            - 2.0 * (p["K0"] + k) * x1 / m
            - 2.0 * b_a * x2 / m
            - gravity * math.sin(x1)
        )
        g = 2.0 * (p["F1"] - p["K1"] * x1 * r - b_b * x2 * r) / (m * r)
        x1, x2 = x1 + T * x2, x2 + T * (f + g * u)  # eq 19, forward Euler
        u_prev = u
    return cost + _step_error(x1, xd, p["alpha"], eps)


def total_cost(k: float, scenario) -> float:
    """Eq 21: the rollout's summed error for K > 0, and 10e10 + |K| for K <= 0."""
    k = float(k)
    if not k > 0:
        return INFEASIBLE_COST + abs(k)
    return cost_rollout(k, scenario)


def total_costs(ks, scenario) -> list[float]:
    """Eq 21 at each K of `ks`, one rollout after another (the plain loop over a batch)."""
    return [total_cost(k, scenario) for k in ks]
