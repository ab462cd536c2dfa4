"""optax optimisers (adam, sgd with momentum) on log K, driven by the smoothed cost.

The exact cost of eq 21 is piecewise smooth with jumps (the discrete sign, the valve's clip, the
branch of eq 20), so its autodiff gradient says nothing about the jumps. Here the optimiser follows
the gradient of the *smoothed* cost (`Scenario.smoothing` = eps > 0, see `model._smooth`), and each
iterate is also scored by the exact cost; the result is the iterate with the lowest exact cost.
Optimising log K keeps K > 0 without eq 21's penalty and makes one learning rate fit the whole
10 ... 10000 N/m range (a step is a relative change of K).

`optax_minimize` is the pytree core shared with the multi-variable design (`_design`); it is pure
and vmap-able over starts, with `lax.scan` over the steps.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import _limits as limits
from .._errors import InputError
from .._paper_values import GDM_SETTINGS
from ..model._cost import total_cost
from ..model._scenario import Scenario

OPTIMIZERS = ("adam", "sgd")

#: Default smoothing width when the scenario has none (the exact cost): see docs/optimisers.md.
DEFAULT_SMOOTHING = 0.1

#: log K is kept in [log 1, log 1e5] N/m (a decade beyond the paper's 10 ... 10000 range each way):
#: a projected step, so that a flat or diverging stretch cannot send K to 0 or infinity.
LOG_K_BOUNDS = (0.0, float(np.log(1e5)))

#: Default learning rates on log-parameters: adam's is a relative step of K per iteration; sgd's
#: multiplies d cost / d log K, which is K dcost/dK ~ 10 rad on the paper preset.
DEFAULT_LEARNING_RATE = {"adam": 0.05, "sgd": 1e-3}


class OptaxRun(NamedTuple):
    """One start (arrays; batched along a leading axis by vmap). Parameters are a dict pytree."""

    params_start: dict
    params_opt: dict  # the iterate with the lowest exact cost
    cost: jnp.ndarray  # exact eq 21 at params_opt (rad)
    smoothed_cost: jnp.ndarray  # the smoothed cost at params_opt (rad)
    iterations: jnp.ndarray  # the iteration at which params_opt was reached
    params_history: dict  # each leaf (steps,)
    cost_history: jnp.ndarray  # (steps,) exact cost of each iterate


@dataclasses.dataclass(frozen=True, eq=False)
class OptaxResult:
    """`optax_optimize`'s result: numpy arrays, one row per start."""

    k_start: np.ndarray
    k_opt: np.ndarray
    cost: np.ndarray
    smoothed_cost: np.ndarray
    iterations: np.ndarray
    k_history: np.ndarray  # (n_starts, steps)
    cost_history: np.ndarray  # (n_starts, steps), exact cost

    def to_dict(self) -> dict:
        """Every field as plain lists (one entry per start)."""
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}


def checked_starts(starts) -> np.ndarray:
    """`starts` (N/m) as a 1-D float64 host array, checked there (XLA flushes 1e-320 to 0):
    non-empty, every K > 0; `InputError` otherwise."""
    host = np.atleast_1d(np.asarray(starts, float))
    if host.ndim != 1 or host.size == 0 or not np.all(host > 0):
        raise InputError("starts must be a non-empty 1-D sequence of spring constants > 0")
    return host


def make_optimizer(name: str, learning_rate: float | None = None):
    """An optax GradientTransformation: "adam", or "sgd" with momentum 0.9 (the paper's beta)."""
    if name not in OPTIMIZERS:
        raise InputError(f"optimizer must be one of {OPTIMIZERS}, got {name!r}")
    lr = DEFAULT_LEARNING_RATE[name] if learning_rate is None else learning_rate
    if name == "adam":
        return optax.adam(lr)
    return optax.sgd(lr, momentum=GDM_SETTINGS["beta"])


def smoothed(scenario: Scenario, smoothing: float | None = None) -> Scenario:
    """The scenario with smoothing `smoothing`, or its own, or `DEFAULT_SMOOTHING` if exact."""
    eps = smoothing if smoothing is not None else (scenario.smoothing or DEFAULT_SMOOTHING)
    return dataclasses.replace(scenario, smoothing=float(eps))


def optax_minimize(
    smooth_cost: Callable, exact_cost: Callable, params, tx, steps: int, project=None
) -> OptaxRun:
    """Run the optax transformation `tx` for `steps` on `smooth_cost(params)`; score every iterate
    with `exact_cost(params)` and keep the best. `project(params)` (optional) maps an updated
    iterate back into its box. Pure; vmap over `params` for several starts."""
    project = project or (lambda p: p)

    def body(carry, _):
        p, opt_state, best_p, best_cost, best_smooth, best_it, i = carry
        smooth, grads = jax.value_and_grad(smooth_cost)(p)
        exact = exact_cost(p)
        # A NaN gradient (a diverged rollout) must not poison the iterate: skip the update.
        grads = jax.tree.map(lambda g: jnp.where(jnp.isfinite(g), g, 0.0), grads)
        better = exact < best_cost
        best_p = jax.tree.map(lambda a, b: jnp.where(better, a, b), p, best_p)
        best_cost = jnp.where(better, exact, best_cost)
        best_smooth = jnp.where(better, smooth, best_smooth)
        best_it = jnp.where(better, i, best_it)
        updates, opt_state = tx.update(grads, opt_state, p)
        new = project(optax.apply_updates(p, updates))
        return (new, opt_state, best_p, best_cost, best_smooth, best_it, i + 1), (p, exact)

    inf = jnp.asarray(jnp.inf)
    carry = (params, tx.init(params), params, inf, inf, jnp.asarray(0), jnp.asarray(0))
    carry, (p_hist, c_hist) = jax.lax.scan(body, carry, length=steps)
    _, _, best_p, best_cost, best_smooth, best_it, _ = carry
    return OptaxRun(params, best_p, best_cost, best_smooth, best_it, p_hist, c_hist)


@functools.partial(jax.jit, static_argnames=("optimizer", "learning_rate", "steps", "smoothing"))
def _optimize_k(scenario, starts, optimizer, learning_rate, steps, smoothing):
    tx = make_optimizer(optimizer, learning_rate)
    soft = smoothed(scenario, smoothing)

    def one(k0):
        return optax_minimize(
            lambda p: total_cost(jnp.exp(p["log_k"]), soft),
            lambda p: total_cost(jnp.exp(p["log_k"]), scenario),
            {"log_k": jnp.log(k0)},
            tx,
            steps,
            lambda p: {"log_k": jnp.clip(p["log_k"], *LOG_K_BOUNDS)},
        )

    return jax.vmap(one)(starts)


def optax_optimize(
    scenario: Scenario,
    starts,
    *,
    optimizer: str = "adam",
    learning_rate: float | None = None,
    steps: int = 300,
    smoothing: float | None = None,
) -> OptaxResult:
    """Minimise eq 21 over K from every start (N/m, > 0) with an optax optimiser on log K.

    The gradient is the smoothed cost's (`smoothing`, default: the scenario's, or
    `DEFAULT_SMOOTHING` if it is exact); the reported K is the iterate with the lowest *exact*
    cost of the scenario as given. One jitted call, vmapped over starts.
    """
    host = checked_starts(starts)
    starts = jnp.asarray(host)
    make_optimizer(optimizer)  # validate the name before tracing
    steps = limits.check_count(steps, "steps")
    limits.check(limits.optax_work(starts.size, steps, scenario.n_steps))
    run = _optimize_k(scenario, starts, optimizer, learning_rate, int(steps), smoothing)
    return OptaxResult(
        host,
        np.exp(np.asarray(run.params_opt["log_k"])),
        np.asarray(run.cost),
        np.asarray(run.smoothed_cost),
        np.asarray(run.iterations),
        np.exp(np.asarray(run.params_history["log_k"])),
        np.asarray(run.cost_history),
    )
