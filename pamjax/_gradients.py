"""Gradients of eq 21: forward mode (jvp), reverse mode (grad), the paper's central FDM (eq 22).

The exact cost is piecewise smooth in K: between two *events* (the sign of Delta flipping at some
sample, the valve saturating or leaving saturation, x crossing xd so that eq 20 switches branch,
the pressure switching between rising and falling) every sample is a smooth function of K, and
autodiff returns the derivative of that smooth piece. FDM differences the cost across a stencil of
width dK; when an event falls inside the stencil, FDM sees the jump (or kink) and autodiff does
not. Neither is wrong: autodiff is the one-sided truth of the piece, FDM the slope of the secant.
`grad_check` compares both over a K grid and flags the points where an event lies inside the
stencil, and the plateaus where the cost does not depend on K at all.

FDM step (eq 22, "dK close to zero"): dK = `FDM_REL_STEP` * max(|K|, 1) N/m. A relative step keeps
the truncation error (~dK^2 f''') and the round-off (~1e-16 f / dK) both far below 1e-6 of the
gradient over the whole 10 ... 10000 N/m range, while making a stencil that straddles an event
rare (the events are dense: the discrete sign chatters).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._cost import total_cost
from ._rollout import rollout
from ._scenario import NUMERIC_FIELDS, Scenario

#: Relative FDM step: dK = FDM_REL_STEP * max(|K|, 1) (see the module docstring).
FDM_REL_STEP = 1e-6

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
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    k = jnp.asarray(k, jnp.result_type(k, float))
    f = _cost_of(wrt, scenario)
    x = k if wrt == "k" else jnp.asarray(getattr(scenario, wrt), k.dtype)
    if method == "grad":
        return jax.grad(f)(x, k)
    if method == "jvp":
        return jax.jvp(lambda v: f(v, k), (x,), (jnp.ones_like(x),))[1]
    h = fdm_step(x) if dk is None else jnp.asarray(dk, x.dtype)
    # Eq 22: f(x + h/2) - f(x - h/2) over h.
    return (f(x + h / 2, k) - f(x - h / 2, k)) / h


def field_gradients(k, scenario: Scenario, method: str = "grad") -> dict[str, float]:
    """d(eq 21)/d(field) for every numeric scenario field at `k`, as a dict of floats.

    "grad": one reverse pass over the scenario pytree; "jvp": forward mode with one tangent per
    field, batched (`jacfwd`); "fdm": eq 22 per field with the relative step, batched by vmap.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    k = jnp.asarray(k, float)
    if method == "fdm":
        return dict(zip(NUMERIC_FIELDS, map(float, _fdm_fields(k, scenario)), strict=True))
    diff = jax.grad if method == "grad" else jax.jacfwd
    grads = jax.jit(diff(total_cost, argnums=1))(k, scenario)
    return {name: float(getattr(grads, name)) for name in NUMERIC_FIELDS}


@jax.jit
def _fdm_fields(k, scenario: Scenario):
    x = jnp.stack([jnp.asarray(getattr(scenario, n), k.dtype) for n in NUMERIC_FIELDS])
    h = fdm_step(x)

    def cost_at(values):
        fields = dict(zip(NUMERIC_FIELDS, values, strict=True))
        return total_cost(k, dataclasses.replace(scenario, **fields))

    shift = jnp.eye(x.size, dtype=x.dtype) * h / 2
    return (jax.vmap(cost_at)(x + shift) - jax.vmap(cost_at)(x - shift)) / h


# ---------------------------------------------------------------------------------------------
# grad-check: autodiff against FDM over a K grid, with the events inside each stencil named


def _events(k, scenario: Scenario):
    """Boolean event patterns of the rollout at `k`, each of shape (n_steps + 1,).

    Returns (sign of Delta > 0, saturated low, saturated high, above target (eq 20's branch),
    deflating, singular g). Two K whose patterns agree lie on the same smooth piece of the cost.
    """
    s = scenario
    tr = rollout(k, s)
    delta = s.C1 * (s.xd - tr.angle) - tr.velocity
    # The saturation as the controller saw it: u_raw is not stacked, so read it from the applied
    # pressure at the limits (exact when smoothing == 0).
    low = tr.saturated & (tr.pressure <= 0.0)
    high = tr.saturated & (tr.pressure >= s.u_max)
    above = tr.angle > s.xd
    deflating = jnp.append(False, tr.pressure[1:] < tr.pressure[:-1])
    return delta > 0, low, high, above, deflating, tr.singular


EVENT_NAMES = ("sign", "saturation_low", "saturation_high", "error_branch", "damping", "singular")


@functools.partial(jax.jit, static_argnames="rel_step")
def _check_point(k, scenario: Scenario, rel_step: float):
    """autodiff, FDM, the step, the cost and the changed events across the FDM stencil at `k`."""
    h = fdm_step(k, rel_step)
    value, auto = jax.value_and_grad(total_cost)(k, scenario)
    f_hi, f_lo = total_cost(k + h / 2, scenario), total_cost(k - h / 2, scenario)
    fdm = (f_hi - f_lo) / h
    changed = jnp.stack(
        [
            jnp.any(a != b)
            for a, b in zip(_events(k - h / 2, scenario), _events(k + h / 2, scenario), strict=True)
        ]
    )
    return auto, fdm, h, value, changed


def grad_check(
    scenario: Scenario,
    ks=None,
    n: int = 61,
    rel_step: float = FDM_REL_STEP,
    plateau_tol: float = 1e-12,
) -> dict:
    """Autodiff (reverse mode) against eq 22's central FDM at each K of `ks` (default: `n`
    log-spaced points in 10 ... 10000 N/m).

    Returns what `pamjax grad-check --json` prints: `points`, one per K, with `k`, `autodiff`,
    `fdm`, `rel_diff` = |autodiff - fdm| / max(|autodiff|, |fdm|), `dk`, `cost`, `kink` (an event
    inside the stencil, or a plateau), `events` (which events changed across the stencil) and
    `plateau` (both gradients below `plateau_tol` relative to the cost: the exact cost is flat
    there, so the relative difference means nothing); and `summary` with the counts and the
    median and maximum relative difference over the points that are not flagged.
    """
    if ks is None:
        ks = np.geomspace(10.0, 10000.0, n)
    ks = np.asarray(ks, dtype=float)
    if ks.ndim != 1 or ks.size == 0 or not np.all(ks > 0):
        raise ValueError("grad_check needs a non-empty 1-D array of K > 0")
    auto, fdm, h, value, changed = (
        np.asarray(a)
        for a in jax.vmap(_check_point, in_axes=(0, None, None))(
            jnp.asarray(ks), scenario, rel_step
        )
    )
    scale = np.maximum(np.abs(auto), np.abs(fdm))
    plateau = scale <= plateau_tol * np.maximum(np.abs(value), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, np.abs(auto - fdm) / np.where(scale > 0, scale, 1.0), 0.0)
    kink = changed.any(axis=1) | plateau
    points = [
        {
            "k": float(ks[i]),
            "autodiff": float(auto[i]),
            "fdm": float(fdm[i]),
            "rel_diff": float(rel[i]),
            "dk": float(h[i]),
            "cost": float(value[i]),
            "kink": bool(kink[i]),
            "plateau": bool(plateau[i]),
            "events": [name for name, c in zip(EVENT_NAMES, changed[i], strict=True) if c],
        }
        for i in range(ks.size)
    ]
    clean = rel[~kink]
    summary = {
        "n_points": int(ks.size),
        "n_flagged": int(kink.sum()),
        "n_kink": int(changed.any(axis=1).sum()),
        "n_plateau": int(plateau.sum()),
        "median_rel_diff_unflagged": float(np.median(clean)) if clean.size else None,
        "max_rel_diff_unflagged": float(np.max(clean)) if clean.size else None,
        "fdm_step": f"dK = {rel_step:g} * max(|K|, 1) N/m (eq 22, central)",
        "autodiff": "reverse mode (jax.grad); forward mode (jvp) agrees to round-off",
        "smoothing": scenario.smoothing,
    }
    return {"points": points, "summary": summary}
