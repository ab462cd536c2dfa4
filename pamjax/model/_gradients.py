"""Gradients of eq 21: forward mode (jvp), reverse mode (grad), the paper's central FDM (eq 22).

The exact cost is piecewise smooth in K: between two *events* (the sign of Delta flipping at some
sample, the valve saturating or leaving saturation, x crossing xd so that eq 20 switches branch,
the pressure switching between rising and falling) every sample is a smooth function of K, and
autodiff returns the derivative of that smooth piece. FDM differences the cost across a stencil of
width dK; when an event falls inside the stencil, FDM sees the jump (or kink) and autodiff does
not. Neither is wrong: autodiff is the one-sided truth of the piece, FDM the slope of the secant.
`grad_check` (`analysis._grad_check`) compares both over a K grid and flags the points where an
event lies inside the stencil, and the plateaus where the cost does not depend on K at all.

FDM step (eq 22, "dK close to zero"): dK = `FDM_REL_STEP` * max(|K|, 1) N/m. A relative step keeps
the truncation error (~dK^2 f''') and the round-off (~1e-16 f / dK) both far below 1e-6 of the
gradient over the whole 10 ... 10000 N/m range, while making a stencil that straddles an event
rare (the events are dense: the discrete sign chatters).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from .._defaults import FDM_REL_STEP as FDM_REL_STEP  # dK = FDM_REL_STEP * max(|K|, 1)
from .._errors import InputError
from ._cost import as_spring, total_cost
from ._scenario import NUMERIC_FIELDS, Scenario
from ._stability import explain_unstable

METHODS = ("fdm", "jvp", "grad")


def fdm_step(x, rel_step: float = FDM_REL_STEP):
    """The central-difference step for a variable of value `x`: rel_step * max(|x|, 1)."""
    return rel_step * jnp.maximum(jnp.abs(x), 1.0)


def _cost_of(wrt: str, scenario: Scenario):
    """f(value) = total_cost with `value` substituted for K (wrt="k") or for one numeric field."""
    if wrt == "k":
        return lambda value, k: total_cost(value, scenario)
    if wrt not in NUMERIC_FIELDS:
        raise ValueError(f"wrt must be 'k' or a numeric scenario field, got {wrt!r}")
    # dataclasses.replace, not Scenario.replace: the value is traced inside jit/vmap.
    return lambda value, k: total_cost(k, dataclasses.replace(scenario, **{wrt: value}))


def cost_gradient(k, scenario: Scenario, method: str = "fdm", dk=None, wrt: str = "k"):
    """d(eq 21)/d(wrt) at spring constant `k` (N/m) by "fdm" (eq 22), "jvp" or "grad" (reverse).

    `wrt` is "k" (the default, rad per N/m) or a numeric scenario field (rad per unit of that
    field). `dk` is the FDM step in the unit of `wrt` (default `fdm_step(value)`); ignored by the
    autodiff methods. Scalar in, scalar out; jit- and vmap-able (in `k` and in the scenario).
    Called on concrete values, a gradient that is not finite (K past the forward-Euler bound,
    where the cost itself is +inf) is `InputError` saying why, never a NaN.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    k = as_spring(k)
    gradient = _gradient(k, scenario, method, dk, wrt)
    if not isinstance(gradient, jax.core.Tracer) and not bool(jnp.isfinite(gradient)):
        raise InputError(f"d(eq 21)/d{wrt} is not finite: {explain_unstable(float(k), scenario)}")
    return gradient


def _gradient(k, scenario: Scenario, method: str, dk, wrt: str):
    f = _cost_of(wrt, scenario)
    x = k if wrt == "k" else jnp.asarray(scenario.value(wrt), k.dtype)
    if method == "grad":
        return jax.grad(f)(x, k)
    if method == "jvp":
        return jax.jvp(lambda v: f(v, k), (x,), (jnp.ones_like(x),))[1]
    h = fdm_step(x) if dk is None else jnp.asarray(dk, x.dtype)
    # Eq 22: f(x + h/2) - f(x - h/2) over h.
    return (f(x + h / 2, k) - f(x - h / 2, k)) / h


def field_gradients(k, scenario: Scenario, method: str = "grad") -> dict[str, float]:
    """d(eq 21)/d(field) for every numeric field that is a leaf of `scenario` (the required ones
    and the rig's effects it models, `Scenario.leaf_fields`) at `k`, as a dict of floats.

    "grad": one reverse pass over the scenario pytree; "jvp": forward mode with one tangent per
    field, batched (`jacfwd`); "fdm": eq 22 per field with the relative step, batched by vmap.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    k = jnp.asarray(k, float)
    if method == "fdm":
        names = scenario.leaf_fields()
        return dict(zip(names, map(float, _fdm_fields(k, scenario)), strict=True))
    grads = _FIELD_DERIVATIVES[method](k, scenario)
    return {name: float(getattr(grads, name)) for name in scenario.leaf_fields()}


#: The compiled field derivatives, made once, so repeated calls reuse one program per method.
_FIELD_DERIVATIVES = {
    "grad": jax.jit(jax.grad(total_cost, argnums=1)),
    "jvp": jax.jit(jax.jacfwd(total_cost, argnums=1)),
}


@jax.jit
def _fdm_fields(k, scenario: Scenario):
    names = scenario.leaf_fields()
    x = jnp.stack([jnp.asarray(getattr(scenario, n), k.dtype) for n in names])
    h = fdm_step(x)

    def cost_at(values):
        fields = dict(zip(names, values, strict=True))
        return total_cost(k, dataclasses.replace(scenario, **fields))

    shift = jnp.eye(x.size, dtype=x.dtype) * h / 2
    return (jax.vmap(cost_at)(x + shift) - jax.vmap(cost_at)(x - shift)) / h
