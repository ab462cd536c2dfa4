"""Multi-variable design: optimise K together with other scenario fields (F_L, the gains, ...).

`--design k,FL` optimises the spring constant and its pre-tension as one pytree
`{"k": log K, "FL": log F_L}`. Every design variable is optimised in log space, so it stays > 0 and
one learning rate fits variables of different scales (K ~ 1e3 N/m, F_L ~ 10 N, C2 ~ 10 rad/s^2);
the driver is an optax optimiser on the smoothed cost, scored by the exact cost, as for K alone
(`_optax`). The paper optimises K only; this is an extension, not a reproduction.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import _limits as limits
from .._errors import InputError
from ..model._cost import total_cost
from ..model._scenario import NUMERIC_FIELDS, Scenario
from ._optax import LOG_K_BOUNDS, checked_starts, make_optimizer, optax_minimize, smoothed

#: log of every other design variable stays within this many e-folds of its starting value.
LOG_SPAN = float(np.log(100.0))


@dataclasses.dataclass(frozen=True, eq=False)
class DesignResult:
    """`design_optimize`'s result: one row per start; `start`/`opt` map each name to an array."""

    names: tuple[str, ...]
    start: dict[str, np.ndarray]
    opt: dict[str, np.ndarray]
    cost: np.ndarray  # exact eq 21 at `opt` (rad)
    smoothed_cost: np.ndarray
    iterations: np.ndarray
    cost_history: np.ndarray  # (n_starts, steps), exact cost

    def to_dict(self) -> dict:
        """Every field as plain lists (one entry per start); `start`/`opt` keyed by name."""
        arrays = ("cost", "smoothed_cost", "iterations", "cost_history")
        return {
            "names": list(self.names),
            "start": {n: v.tolist() for n, v in self.start.items()},
            "opt": {n: v.tolist() for n, v in self.opt.items()},
            **{name: getattr(self, name).tolist() for name in arrays},
        }


def parse_design(text: str | tuple[str, ...]) -> tuple[str, ...]:
    """("k", "FL", ...) from "k,FL,..."; K must be one of them, the others numeric fields."""
    names = tuple(n.strip() for n in text.split(",")) if isinstance(text, str) else tuple(text)
    if not names or any(not n for n in names):
        raise InputError(f"empty design variable in {text!r}")
    if "k" not in names:
        raise InputError("the design must include k (the spring constant)")
    unknown = [n for n in names if n != "k" and n not in NUMERIC_FIELDS]
    if unknown:
        raise InputError(f"unknown design variable(s): {', '.join(unknown)}")
    if len(set(names)) != len(names):
        raise InputError(f"repeated design variable in {text!r}")
    return names


def _cost(params: dict, scenario: Scenario):
    values = {n: jnp.exp(v) for n, v in params.items()}
    k = values.pop("k")
    return total_cost(k, dataclasses.replace(scenario, **values))


@functools.partial(jax.jit, static_argnames=("optimizer", "learning_rate", "steps", "smoothing"))
def _run(scenario, params0, optimizer, learning_rate, steps, smoothing):
    tx = make_optimizer(optimizer, learning_rate)
    soft = smoothed(scenario, smoothing)

    def one(p0):
        def project(p):
            # K in its box; every other variable within LOG_SPAN of where it started.
            return {
                n: jnp.clip(v, *LOG_K_BOUNDS) if n == "k" else jnp.clip(v, p0[n] - LOG_SPAN,
                                                                          p0[n] + LOG_SPAN)
                for n, v in p.items()
            }  # fmt: skip

        return optax_minimize(
            lambda p: _cost(p, soft), lambda p: _cost(p, scenario), p0, tx, steps, project
        )

    return jax.vmap(one)(params0)


def design_optimize(
    scenario: Scenario,
    design: str | tuple[str, ...],
    starts,
    *,
    optimizer: str = "adam",
    learning_rate: float | None = None,
    steps: int = 300,
    smoothing: float | None = None,
) -> DesignResult:
    """Optimise K (from each of `starts`, N/m) jointly with the fields named in `design`
    (starting at the scenario's values, which must be > 0). One jitted call, vmapped over starts.
    """
    names = parse_design(design)
    make_optimizer(optimizer)
    starts = checked_starts(starts)
    steps = limits.check_count(steps, "steps")
    limits.check(limits.optax_work(starts.size, steps, scenario.n_steps, len(names)))
    params0 = {}
    for name in names:
        if name == "k":
            values = starts
        else:
            value = float(getattr(scenario, name))
            if not value > 0:
                raise InputError(f"design variable {name} must start > 0 (log space), got {value}")
            values = np.full(starts.shape, value)
        params0[name] = jnp.log(jnp.asarray(values))
    run = _run(scenario, params0, optimizer, learning_rate, int(steps), smoothing)
    return DesignResult(
        names,
        {n: np.exp(np.asarray(v)) for n, v in params0.items()},
        {n: np.exp(np.asarray(v)) for n, v in run.params_opt.items()},
        np.asarray(run.cost),
        np.asarray(run.smoothed_cost),
        np.asarray(run.iterations),
        np.asarray(run.cost_history),
    )
