"""Local sensitivity of the optimal spring by the implicit function theorem, on the smoothed cost.

At a minimum K* of f(K, theta), df/dK = 0. Differentiating that identity in theta gives

    dK*/dtheta = -(d2f / dK dtheta) / (d2f / dK2),

for every coefficient theta at once from autodiff: one Hessian-vector product in K and one
Jacobian of df/dK in theta. The exact cost (eq 21) is piecewise smooth with kinks from sgn, the
valve clip and the branch of eq 20, so its second derivatives say nothing about where the minimum
moves; the derivative is taken on the smoothed cost (`Scenario.smoothing = eps > 0`), whose
minimum is first polished by Newton's method from the K given.

This is the limit d -> 0 of eq 23's finite perturbations *of the smoothed cost*; it differs from
Table VII's finite +-10, +-20 perturbations of the exact cost where K* moves non-linearly over
that range or jumps between local minima (see docs/sensitivity.md).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp

from .._errors import InputError
from .._output import fields_of
from .._paper_values import TABLE_VII
from ..model._cost import total_cost
from ..model._scenario import Scenario
from ..optimize._grid import refined_optimum

#: Smoothing width used when the scenario's own is 0 (the exact cost): narrow enough that K*
#: stays near the exact cost's (paper preset: 331.5 against 328.3 N/m; at 0.01 the smoothed
#: minimum has moved to 489 N/m), wide enough that the curvature is resolved in float64.
DEFAULT_SMOOTHING = 1e-3
#: Before Newton, the smoothed minimum is bracketed on a log grid over k x [1/1.25, 1.25].
LOCAL_SPAN = 1.25


def resolve_smoothing(scenario: Scenario, smoothing: float | None = None) -> float:
    """The smoothing width to differentiate with: `smoothing`, else the scenario's if > 0, else
    `DEFAULT_SMOOTHING`; raise `InputError` unless it is a finite number > 0."""
    eps = smoothing if smoothing is not None else (scenario.smoothing or DEFAULT_SMOOTHING)
    if not 0 < eps < float("inf"):
        raise InputError(f"smoothing must be > 0 for the implicit sensitivity, got {eps!r}")
    return float(eps)


def _grad_k(k, thetas, scenario: Scenario, params: tuple[str, ...]):
    """df/dK at `k` with the coefficients `params` set to `thetas` (shape (len(params),))."""

    def cost(kk):
        s = scenario
        for j, p in enumerate(params):
            s = s.perturb(p, thetas[j] - getattr(scenario, p))
        return total_cost(kk, s)

    return jax.grad(cost)(k)


def polish_minimum(scenario: Scenario, k, steps: int = 30):
    """Newton's method on df/dK = 0 from `k` (N/m): returns (k, df/dK, d2f/dK2) at the end.

    A step is limited to +-10 % of K, and where the curvature is not positive it is replaced by a
    5 % step downhill, so the iteration cannot run to a maximum. Pure; vmappable over k.
    """
    thetas = jnp.zeros(0)

    def g(kk):
        return _grad_k(kk, thetas, scenario, ())

    def body(_, kk):
        grad, curv = jax.jvp(g, (kk,), (jnp.ones_like(kk),))
        newton = -grad / jnp.where(curv > 0, curv, 1.0)
        step = jnp.where(curv > 0, newton, -0.05 * kk * jnp.sign(grad))
        return kk + jnp.clip(step, -0.1 * kk, 0.1 * kk)

    k = jax.lax.fori_loop(0, steps, body, jnp.asarray(k, float))
    grad, curv = jax.jvp(g, (k,), (jnp.ones_like(k),))
    return k, grad, curv


@functools.partial(jax.jit, static_argnames=("params", "steps", "polish"))
def _implicit(scenario, k, params, steps, polish):
    if polish:
        # Smoothing moves the minimum: find the smoothed one near k on a grid first, so Newton
        # starts inside its basin.
        local = k * jnp.geomspace(1.0 / LOCAL_SPAN, LOCAL_SPAN, 201)
        k = refined_optimum(scenario, local, 21)[0]
        k, grad, curv = polish_minimum(scenario, k, steps)
    else:
        k = jnp.asarray(k, float)
        grad, curv = jax.jvp(
            lambda kk: _grad_k(kk, jnp.zeros(0), scenario, ()), (k,), (jnp.ones_like(k),)
        )
    thetas = jnp.stack([jnp.asarray(getattr(scenario, p), float) for p in params])
    cross = jax.jacfwd(_grad_k, argnums=1)(k, thetas, scenario, params)
    return k, grad, curv, -cross / curv


@dataclasses.dataclass(frozen=True)
class ImplicitSensitivity:
    """`implicit_sensitivity`'s result. `k_start`, `k_opt` in N/m; `grad` is df/dK at k_opt (rad
    per N/m, ~0 at a stationary point), `curvature` d2f/dK2 (> 0 at a `minimum`); `dk_dtheta` maps
    each parameter to dK*/dtheta (N/m per unit of theta)."""

    mode: str
    smoothing: float
    k_start: float
    k_opt: float
    grad: float
    curvature: float
    minimum: bool
    dk_dtheta: dict[str, float]

    @property
    def sensitivity(self) -> dict[str, float]:
        """|dK*/dtheta| per parameter, comparable with eq 23's S."""
        return {p: abs(v) for p, v in self.dk_dtheta.items()}

    def to_dict(self) -> dict:
        """The `implicit` object of `pamjax sensitivity --implicit --json`."""
        return {**fields_of(self), "sensitivity": self.sensitivity}


def implicit_sensitivity(
    scenario: Scenario,
    k: float,
    params: Sequence[str] = tuple(TABLE_VII),
    *,
    mode: str = "matched",
    smoothing: float | None = None,
    polish: bool = True,
    steps: int = 30,
) -> ImplicitSensitivity:
    """dK*/dtheta for every coefficient in `params`, by the implicit function theorem.

    `k` (N/m) is a starting point near a minimum (e.g. the grid optimum); with `polish` the
    smoothed cost's minimum within k x [0.8, 1.25] is found on a grid and refined by Newton's
    method first (smoothing moves the minimum a little).
    `smoothing` is the width eps of the smoothed cost (default: the scenario's, or
    `DEFAULT_SMOOTHING` if that is 0). `mode` as in `sensitivity_table`.

    Returns an `ImplicitSensitivity` (`.to_dict()` for JSON).
    """
    params = tuple(params)
    if not params:
        raise InputError("need at least one parameter")
    if not float(k) > 0:
        raise InputError(f"k must be > 0, got {k!r}")
    eps = resolve_smoothing(scenario, smoothing)
    base = dataclasses.replace(scenario.with_mode(mode), smoothing=float(eps))
    bad = [p for p in params if not hasattr(base, p) or p == "model"]
    if bad:
        raise InputError(f"unknown parameter(s): {', '.join(bad)}")
    k_opt, grad, curv, dk = _implicit(base, float(k), params, steps, polish)
    return ImplicitSensitivity(
        mode=mode,
        smoothing=float(eps),
        k_start=float(k),
        k_opt=float(k_opt),
        grad=float(grad),
        curvature=float(curv),
        minimum=bool(curv > 0),
        dk_dtheta=dict(zip(params, map(float, dk), strict=True)),
    )
