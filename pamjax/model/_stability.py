"""Where the forward-Euler rollout is unstable, said in words: the bound, for error messages.

`total_cost` returns `UNSTABLE_COST` (+inf) where the rollout diverges (`model._rollout`); the
CLI and the host functions that must not return such a value (`simulate`, the optimisers'
starts, `cost --k`) refuse it with `explain_unstable`, which names the bound two ways:

- measured: the largest K below which this scenario's rollout stays bounded (`stable_limit`,
  one batched scan of log-spaced K), about 3.1e4 N/m in the `paper` preset and 9.1e3 N/m in `si`;
- the rule of thumb of the open-loop plant, 2 (K0 + K) T^2 / m < 4 (`euler_bound`): 2.4e4 N/m in
  `paper`. It is only a rule: the SMC cancels f(x) while the valve is not saturated, so in `si`
  (m = 0.015 kg) the rule says every K is unstable, yet K up to 9.1e3 N/m is stable.
"""

from __future__ import annotations

import jax
import numpy as np

from .._errors import InputError
from ._cost import costs_at
from ._rollout import escape_radius, rollout
from ._scenario import Scenario

#: The jitted full rollout, shared with `simulate` (one compiled program for both).
jit_rollout = jax.jit(rollout)
_costs = jax.jit(costs_at)


def euler_bound(scenario: Scenario) -> float:
    """K (N/m) where the open-loop plant's Euler step stops being stable by the rule
    2 (K0 + K) T^2 / m < 4, i.e. K < 2 m / T^2 - K0 (can be <= 0: then no K passes the rule)."""
    return float(2.0 * scenario.m / scenario.T**2 - scenario.K0)


def stable_limit(scenario: Scenario, k_unstable: float, points: int = 65) -> float | None:
    """The largest K below which the cost is finite, found on a log grid over [1 N/m,
    `k_unstable`] refined twice between its last stable and first unstable points (under 1 % in
    K for any range up to 1e300); None when even 1 N/m is unstable."""
    lo, hi = 1.0, max(float(k_unstable), 1.0 + 1e-9)
    for _ in range(3):
        ks = np.geomspace(lo, hi, points)
        bad = ~np.isfinite(np.asarray(_costs(ks, scenario)))
        if not bad.any():
            return float(ks[-1])
        first = int(np.argmax(bad))
        if first == 0:
            return None if lo == 1.0 else lo
        lo, hi = float(ks[first - 1]), float(ks[first])
    return lo


def explain_unstable(k: float, scenario: Scenario) -> str:
    """One line: why the cost at `k` is not finite, and the bound (for `InputError`)."""
    tr = jit_rollout(float(k), scenario)
    angle = np.asarray(tr.angle)
    radius = float(escape_radius(scenario))
    outside = ~(np.abs(angle) <= radius)
    if not outside.any():
        return (
            f"the cost at K = {k:g} N/m is not finite: eq 20's sum over {angle.size} samples "
            "overflows float64 (the scenario's values are too large)"
        )
    t = float(np.asarray(tr.t)[int(np.argmax(outside))])
    limit = stable_limit(scenario, k)
    where = (
        f"here it stays bounded for K up to about {limit:.3g} N/m"
        if limit is not None
        else "here it diverges for every K from 1 N/m"
    )
    rule = euler_bound(scenario)
    rule_text = f"; the open-loop rule 2(K0+K)T^2/m < 4 gives {rule:.3g} N/m" if rule > 0 else ""
    return (
        f"K = {k:g} N/m: the rollout is unstable (the angle leaves |x1| <= {radius:.3g} rad at "
        f"t = {t:.3g} s: forward Euler with T = {scenario.T:g} s diverges); {where}{rule_text}; "
        "use a smaller K or T"
    )


def check_stable(ks, costs, scenario: Scenario, what: str = "") -> None:
    """`InputError` explaining the first K of `ks` whose cost in `costs` is not finite."""
    bad = ~np.isfinite(np.asarray(costs, dtype=float))
    if bad.any():
        k = float(np.asarray(ks, dtype=float)[int(np.argmax(bad))])
        raise InputError(f"{what}{explain_unstable(k, scenario)}")
