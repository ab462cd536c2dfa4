"""Dense-grid optimum: the cost at every K of a grid, batched with vmap; exact for one variable.

The paper's cost is piecewise flat and rugged (saturation, the discrete sign), so a dense grid is
the reference every gradient-based optimiser is judged against.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._cost import total_cost
from .._scenario import Scenario

K_RANGE = (10.0, 10000.0)  # N/m, the paper's design range (Section III)


class GridResult(NamedTuple):
    """Result of `grid_search`: the best K (N/m), its cost (rad), and the whole landscape."""

    k_opt: float
    cost: float
    ks: np.ndarray
    costs: np.ndarray


def k_grid(n: int = 4001, k_min: float = K_RANGE[0], k_max: float = K_RANGE[1]) -> jnp.ndarray:
    """`n` log-spaced spring constants in [k_min, k_max] (N/m)."""
    return jnp.geomspace(k_min, k_max, n)


def grid_optimum(scenario: Scenario, ks: jnp.ndarray):
    """(k_opt, cost_min) over the grid `ks`; pure and vmappable over scenarios."""
    costs = jax.vmap(total_cost, in_axes=(0, None))(ks, scenario)
    i = jnp.argmin(costs)
    return ks[i], costs[i]


@jax.jit
def _landscape(scenario: Scenario, ks: jnp.ndarray):
    return jax.vmap(total_cost, in_axes=(0, None))(ks, scenario)


def grid_search(
    scenario: Scenario, n: int = 4001, k_min: float = K_RANGE[0], k_max: float = K_RANGE[1]
) -> GridResult:
    """The minimum of eq 21 over `n` log-spaced K in [k_min, k_max], with the landscape."""
    if not 0 < k_min < k_max:
        raise ValueError(f"need 0 < k_min < k_max, got {k_min}, {k_max}")
    ks = k_grid(n, k_min, k_max)
    costs = np.asarray(_landscape(scenario, ks))
    i = int(np.argmin(costs))
    return GridResult(float(ks[i]), float(costs[i]), np.asarray(ks), costs)
