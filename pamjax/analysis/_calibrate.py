"""Identify what the paper leaves unstated: the SMC gains C1, C2, C3 and the horizon.

The only targets are Table V's simulated total errors at K = 60, 300, 600, 2000, 8000 N/m. The fit
minimises the mean squared relative error of eq 21 at those five K:

    loss(C) = mean_j (f(K_j; C) / target_j - 1)^2

over log C (the gains must stay > 0, eq 14) for each candidate horizon (a static setting: it fixes
the scan length), in two stages:

1. a global stage: `samples` gain triples drawn log-uniformly from `GAIN_BOX` (PRNG-keyed), all
   evaluated in one vmapped call per chunk;
2. a local stage: the best `refine` triples are refined by Adam (optax) on the exact cost's
   autodiff gradient, all candidates at once (vmap) with `lax.scan` over the steps, keeping the
   best loss seen.

The exact cost is piecewise smooth in the gains (the sign of eq 14 and the valve clip switch), so
its gradient only sees the local piece; the global stage is what finds the right basin, and the
local stage what polishes it. The result records the targets, the fit and the residual per K.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import _limits as limits
from .. import _paper_values as _paper
from .._defaults import CALIBRATION_HORIZONS
from .._errors import InputError
from .._output import Progress
from ..model._config import preset_data
from ..model._cost import costs_at
from ..model._scenario import Scenario

#: log10 bounds of the global search for (C1, C2, C3).
GAIN_BOX = ((-1.0, 2.0), (-2.0, 4.0), (-2.0, 4.0))
HORIZONS = CALIBRATION_HORIZONS  # s


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """Fitted gains and horizon, with the fit at each Table V point."""

    C1: float
    C2: float
    C3: float
    horizon: float
    loss: float  # mean squared relative error at the targets
    ks: tuple[float, ...]
    targets: tuple[float, ...]
    fitted: tuple[float, ...]
    per_horizon: dict[float, float]  # best loss found at each candidate horizon

    @property
    def relative_residuals(self) -> tuple[float, ...]:
        return tuple(f / t - 1.0 for f, t in zip(self.fitted, self.targets, strict=True))

    def apply(self, scenario: Scenario) -> Scenario:
        return scenario.replace(C1=self.C1, C2=self.C2, C3=self.C3, horizon=self.horizon)

    def to_dict(self) -> dict:
        return {
            "gains": {"C1": self.C1, "C2": self.C2, "C3": self.C3},
            "horizon_s": self.horizon,
            "loss": self.loss,
            "points": [
                {"k": k, "target": t, "fitted": f, "relative_residual": f / t - 1.0}
                for k, t, f in zip(self.ks, self.targets, self.fitted, strict=True)
            ],
            "per_horizon_loss": {str(h): v for h, v in self.per_horizon.items()},
        }


def _with_gains(scenario: Scenario, log_gains) -> Scenario:
    c1, c2, c3 = jnp.exp(log_gains)
    return dataclasses.replace(scenario, C1=c1, C2=c2, C3=c3)


def fit_loss(log_gains, scenario: Scenario, ks, targets):
    """Mean squared relative error of eq 21 at `ks` against `targets`, for natural-log gains."""
    s = _with_gains(scenario, log_gains)
    costs = costs_at(ks, s)
    return jnp.mean((costs / targets - 1.0) ** 2)


@jax.jit
def _batched_loss(log_gains, scenario, ks, targets):
    return jax.vmap(fit_loss, in_axes=(0, None, None, None))(log_gains, scenario, ks, targets)


@jax.jit
def _refine(log_gains, scenario, ks, targets, learning_rate, steps_template):
    """Adam on each row of `log_gains` (vmapped); returns the best point and loss seen per row."""
    opt = optax.adam(learning_rate)
    value_and_grad = jax.value_and_grad(fit_loss)

    def one(x0):
        def body(carry, _):
            x, state, best_x, best_loss = carry
            loss, grad = value_and_grad(x, scenario, ks, targets)
            better = loss < best_loss
            best_x = jnp.where(better, x, best_x)
            best_loss = jnp.where(better, loss, best_loss)
            # A NaN/inf gradient (never expected; guarded anyway) would end the walk silently.
            grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
            updates, state = opt.update(grad, state, x)
            return (optax.apply_updates(x, updates), state, best_x, best_loss), None

        init = (x0, opt.init(x0), x0, jnp.asarray(jnp.inf, x0.dtype))
        (x, _state, best_x, best_loss), _ = jax.lax.scan(body, init, steps_template)
        last = fit_loss(x, scenario, ks, targets)
        return jnp.where(last < best_loss, x, best_x), jnp.minimum(last, best_loss)

    return jax.vmap(one)(log_gains)


def calibrate(
    scenario: Scenario,
    *,
    horizons: Sequence[float] = HORIZONS,
    samples: int = 20000,
    refine: int = 64,
    steps: int = 200,
    learning_rate: float = 0.02,
    seed: int = 0,
    ks: Sequence[float] = _paper.TABLE_KS,
    targets: Sequence[float] = _paper.TABLE_V_SIM,
    chunk: int = 5000,
    show_progress: bool = True,
) -> CalibrationResult:
    """Fit C1, C2, C3 and pick the horizon so eq 21 at `ks` matches `targets` (Table V).

    Reproducible: the same arguments and seed give the same result. See the module docstring.
    """
    samples, refine = limits.check_count(samples, "samples"), limits.check_count(refine, "refine")
    steps, seed = limits.check_count(steps, "steps", 0), limits.check_seed(seed)
    if len(ks) != len(targets) or not ks:
        raise InputError("ks and targets must have the same, non-zero length")
    if not horizons or any(not h >= scenario.T for h in horizons):
        raise InputError(f"every horizon must be >= T = {scenario.T} s (and one at least)")
    by_horizon = [scenario.replace(horizon=float(h)) for h in horizons]  # each validated once
    horizon_steps = [s.n_steps for s in by_horizon]
    limits.check(
        limits.calibrate_work(samples, min(refine, samples), steps, len(ks), horizon_steps, chunk)
    )
    ks_arr = jnp.asarray(ks, float)
    t_arr = jnp.asarray(targets, float)
    box = np.log(10.0) * np.asarray(GAIN_BOX)
    key = jax.random.PRNGKey(seed)
    draws = jax.random.uniform(key, (samples, 3), minval=box[:, 0], maxval=box[:, 1])
    refine = min(refine, samples)
    template = jnp.zeros(steps)

    best = None
    per_horizon = {}
    total = len(horizons) * (-(-samples // chunk) + 1)
    bar = Progress(total, "calibrate", enabled=show_progress)
    for horizon, s in zip(horizons, by_horizon, strict=True):
        losses = []
        for start in range(0, samples, chunk):
            losses.append(np.asarray(_batched_loss(draws[start : start + chunk], s, ks_arr, t_arr)))
            bar.update()
        losses = np.concatenate(losses)
        losses = np.where(np.isfinite(losses), losses, np.inf)
        top = np.argsort(losses, kind="stable")[:refine]
        x, loss = _refine(draws[top], s, ks_arr, t_arr, learning_rate, template)
        bar.update()
        i = int(jnp.argmin(loss))
        per_horizon[float(horizon)] = float(loss[i])
        if best is None or float(loss[i]) < best[0]:
            best = (float(loss[i]), float(horizon), np.exp(np.asarray(x[i])))
    bar.close()

    if not np.isfinite(best[0]):
        raise InputError(
            "no gain triple of the global stage gives a finite loss at any horizon (every"
            " rollout unstable): a smaller T, or other values"
        )
    loss, horizon, (c1, c2, c3) = best
    fitted_s = dataclasses.replace(scenario, C1=c1, C2=c2, C3=c3, horizon=horizon)
    fitted = costs_at(ks_arr, fitted_s)
    return CalibrationResult(
        float(c1),
        float(c2),
        float(c3),
        horizon,
        loss,
        tuple(float(k) for k in ks),
        tuple(float(t) for t in targets),
        tuple(float(f) for f in fitted),
        per_horizon,
    )


def calibration_record(preset_name: str = "paper") -> dict:
    """The provenance stored in a preset's `[meta]` table: command, targets, fit, residuals
    (empty when the preset has none); `InputError` for an unknown preset."""
    return preset_data(preset_name).get("meta", {})
