"""Dense-grid optimum: the cost at every K of a grid, batched with vmap; exact for one variable.

The paper's cost is piecewise flat and rugged (saturation, the discrete sign), so a dense grid is
the reference every gradient-based optimiser is judged against. Every grid search in pamjax goes
through here: `grid_search` (the landscape and its minimum), `refined_optimum` (the minimum,
refined between the best point's neighbours; pure, so the sensitivity table, the sweeps and the
implicit sensitivity vmap it over scenarios) and `nominal_optimum` (its jitted host wrapper).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import _limits as limits
from .._errors import InputError
from .._limits import GRID_POINTS
from .._output import fields_of
from ..model._cost import costs_at, is_penalty, without_penalty
from ..model._scenario import Scenario

#: The grids' design range, N/m. The paper searches 0 - 10000 N/m (Section V-A); a log grid
#: cannot start at 0, so it starts at 10 N/m, the smallest of Table III's starts.
K_RANGE = (10.0, 10000.0)


@dataclasses.dataclass(frozen=True)
class GridResult:
    """Result of `grid_search`: the best K (N/m), its cost (rad), and the whole landscape."""

    k_opt: float
    cost: float
    ks: np.ndarray
    costs: np.ndarray

    def to_dict(self) -> dict:
        return {**fields_of(self), "ks": self.ks.tolist(), "costs": self.costs.tolist()}


def k_grid(
    n: int = GRID_POINTS, k_min: float = K_RANGE[0], k_max: float = K_RANGE[1]
) -> jnp.ndarray:
    """`n` log-spaced spring constants in [k_min, k_max] (N/m)."""
    return jnp.geomspace(k_min, k_max, n)


def _best(ks, costs):
    """(index, K, cost) of the lowest cost; the first one on ties."""
    i = jnp.argmin(costs)
    return i, ks[i], costs[i]


def refined_optimum(scenario: Scenario, ks: jnp.ndarray, n_fine: int = 101):
    """(k_opt, cost) on the grid `ks`, refined by `n_fine` linear points between the best one's
    neighbours (`n_fine = 0`: no refinement). Pure; vmappable over scenarios and grids.
    """
    i, k_best, c_best = _best(ks, costs_at(ks, scenario))
    if n_fine == 0:
        return k_best, c_best
    lo = ks[jnp.maximum(i - 1, 0)]
    hi = ks[jnp.minimum(i + 1, ks.shape[0] - 1)]
    fine = lo + (hi - lo) * jnp.linspace(0.0, 1.0, n_fine)
    _, k_fine, c_fine = _best(fine, costs_at(fine, scenario))
    # The fine grid need not contain the coarse point itself (log vs linear spacing): keep it
    # if it is still the best, so refining can never make K* worse.
    better = c_fine < c_best
    return jnp.where(better, k_fine, k_best), jnp.where(better, c_fine, c_best)


def grid_optimum(scenario: Scenario, ks: jnp.ndarray):
    """(k_opt, cost_min) over the grid `ks`, unrefined; pure and vmappable over scenarios."""
    return refined_optimum(scenario, ks, 0)


@functools.partial(jax.jit, static_argnums=2)
def _refined_optimum(scenario: Scenario, ks: jnp.ndarray, n_fine: int):
    return refined_optimum(scenario, ks, n_fine)


def nominal_optimum(scenario: Scenario, ks: jnp.ndarray | None = None, n_fine: int = 101):
    """The K* (N/m) of `scenario` and its cost (rad) as floats: `refined_optimum` on `ks`
    (default `k_grid()`: `GRID_POINTS` K), jitted. The nominal optimum of the sweeps and the
    robust design; `InputError` when no K of the grid has a stable rollout."""
    ks = k_grid() if ks is None else ks
    k, c = _refined_optimum(scenario, ks, n_fine)
    _check_some_feasible(c, ks, scenario)
    _check_some_stable(c, ks)
    return float(k), float(c)


def _check_some_feasible(costs, ks, scenario: Scenario) -> None:
    """`InputError` when every cost (or the best) is eq 21's penalty: no K of the grid has
    K0 + K > 0."""
    if np.all(is_penalty(costs)):
        raise InputError(
            f"no K in {float(ks[0]):g} ... {float(ks[-1]):g} N/m is feasible: K0 + K must be > 0"
            f" and K0 = {float(scenario.K0):g} N/m"
        )


def _check_some_stable(best_cost, ks) -> None:
    if not np.isfinite(best_cost):
        raise InputError(
            f"no K in {float(ks[0]):g} ... {float(ks[-1]):g} N/m has a stable rollout (every cost"
            " is UNSTABLE_COST): a smaller T, or other values"
        )


_landscape = jax.jit(costs_at)


def grid_search(
    scenario: Scenario, n: int = GRID_POINTS, k_min: float = K_RANGE[0], k_max: float = K_RANGE[1]
) -> GridResult:
    """The minimum of eq 21 over `n` log-spaced K in [k_min, k_max], with the landscape."""
    if not 0 < k_min < k_max:
        raise InputError(f"need 0 < k_min < k_max, got {k_min}, {k_max}")
    limits.check(limits.grid_work(limits.check_count(n, "n"), scenario.n_steps))
    ks = k_grid(n, k_min, k_max)
    costs = np.asarray(_landscape(ks, scenario))
    _check_some_feasible(costs, ks, scenario)
    costs = without_penalty(costs)
    i = int(np.argmin(costs))
    _check_some_stable(costs[i], ks)
    return GridResult(float(ks[i]), float(costs[i]), np.asarray(ks), costs)
