"""`grad_check`: autodiff against eq 22's central FDM over a K grid, with the events named.

The exact cost is piecewise smooth in K (`model._gradients`): where an event (the sign of Delta
flipping, the valve saturating or leaving saturation, eq 20 switching branch, the pressure turning,
the controller's g(x) going singular) lies inside the FDM stencil, FDM sees the jump and autodiff
does not. `grad_check` evaluates both at every K of a grid in one vmapped call, compares the event
patterns of the rollouts at the two ends of each stencil, and flags the points where one changed,
and the plateaus where the cost does not depend on K at all.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import _limits as limits
from .._errors import InputError
from .._output import jsonable
from ..model._cost import total_cost
from ..model._gradients import FDM_REL_STEP, fdm_step
from ..model._rollout import rollout
from ..model._scenario import Scenario
from ..optimize._grid import K_RANGE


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


@dataclasses.dataclass(frozen=True, eq=False)
class GradCheck:
    """`grad_check`'s result: arrays of shape (n,), one entry per K, and a summary.

    `k` (N/m); `autodiff` and `fdm` (rad per N/m); `rel_diff` = |autodiff - fdm| /
    max(|autodiff|, |fdm|); `dk` the FDM step (N/m); `cost` (rad); `kink`: an event inside the
    stencil, a plateau or a `nonfinite` point; `plateau`: both gradients below `plateau_tol`
    relative to the cost (the exact cost is flat there, so the relative difference means
    nothing); `events`: which
    events changed across each stencil (names from `EVENT_NAMES`); `nonfinite`: the cost or a
    gradient is not finite there (an unstable rollout at K or inside the stencil): that point's
    autodiff, fdm, rel_diff and cost are NaN (null in JSON), and it is flagged, never compared.
    """

    k: np.ndarray
    autodiff: np.ndarray
    fdm: np.ndarray
    rel_diff: np.ndarray
    dk: np.ndarray
    cost: np.ndarray
    kink: np.ndarray
    plateau: np.ndarray
    events: tuple[tuple[str, ...], ...]
    summary: dict
    nonfinite: np.ndarray

    @property
    def points(self) -> list[dict]:
        """One plain dict per K, as `pamjax grad-check --json` prints them (None for the
        numbers of a `nonfinite` point)."""
        return [
            {
                "k": float(self.k[i]),
                "autodiff": jsonable(self.autodiff[i]),
                "fdm": jsonable(self.fdm[i]),
                "rel_diff": jsonable(self.rel_diff[i]),
                "dk": float(self.dk[i]),
                "cost": jsonable(self.cost[i]),
                "kink": bool(self.kink[i]),
                "plateau": bool(self.plateau[i]),
                "events": list(self.events[i]),
                "nonfinite": bool(self.nonfinite[i]),
            }
            for i in range(self.k.size)
        ]

    def to_dict(self) -> dict:
        """The `pamjax grad-check --json` object: `points` and `summary`."""
        return {"points": self.points, "summary": dict(self.summary)}


def grad_check(
    scenario: Scenario,
    ks=None,
    n: int = 61,
    rel_step: float = FDM_REL_STEP,
    plateau_tol: float = 1e-12,
) -> GradCheck:
    """Autodiff (reverse mode) against eq 22's central FDM at each K of `ks` (default: `n`
    log-spaced points over the grids' range, `pamjax.optimize.k_grid`).

    Returns a `GradCheck`: the per-K arrays, and a `summary` with the counts and the median and
    maximum relative difference over the points that are not flagged.
    """
    if ks is None:
        n = limits.check_count(n, "n")
        limits.check(limits.grad_check_work(n, scenario.n_steps))  # before the grid exists
        ks = np.geomspace(*K_RANGE, n)
    else:
        ks = np.asarray(ks, dtype=float)
        if ks.ndim != 1 or ks.size == 0 or not np.all(ks > 0):
            raise InputError("grad_check needs a non-empty 1-D array of K > 0")
        limits.check(limits.grad_check_work(ks.size, scenario.n_steps))
    auto, fdm, h, value, changed = (
        np.asarray(a)
        for a in jax.vmap(_check_point, in_axes=(0, None, None))(
            jnp.asarray(ks), scenario, rel_step
        )
    )
    nonfinite = ~(np.isfinite(auto) & np.isfinite(fdm) & np.isfinite(value))
    auto, fdm, value = (np.where(nonfinite, np.nan, a) for a in (auto, fdm, value))
    scale = np.maximum(np.abs(auto), np.abs(fdm))
    with np.errstate(invalid="ignore", divide="ignore"):
        plateau = scale <= plateau_tol * np.maximum(np.abs(value), 1.0)
        rel = np.where(scale > 0, np.abs(auto - fdm) / np.where(scale > 0, scale, 1.0), 0.0)
    rel = np.where(nonfinite, np.nan, rel)
    kink = changed.any(axis=1) | plateau | nonfinite
    events = tuple(
        tuple(name for name, c in zip(EVENT_NAMES, row, strict=True) if c) for row in changed
    )
    clean = rel[~kink]
    summary = {
        "n_points": int(ks.size),
        "n_flagged": int(kink.sum()),
        "n_kink": int(changed.any(axis=1).sum()),
        "n_plateau": int(plateau.sum()),
        "n_nonfinite": int(nonfinite.sum()),
        "median_rel_diff_unflagged": float(np.median(clean)) if clean.size else None,
        "max_rel_diff_unflagged": float(np.max(clean)) if clean.size else None,
        "fdm_step": f"dK = {rel_step:g} * max(|K|, 1) N/m (eq 22, central)",
        "autodiff": "reverse mode (jax.grad); forward mode (jvp) agrees to round-off",
        "smoothing": scenario.smoothing,
    }
    return GradCheck(ks, auto, fdm, rel, h, value, kink, plateau, events, summary, nonfinite)
