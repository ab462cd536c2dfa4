"""Identify PAM coefficients (eqs 1-4) from recorded step responses, by autodiff.

Given logs of (angle, velocity, pressure) sampled every T (the `rig.csv` that
`python -m pamjax.validate` writes, or any arrays), `identify` fits a chosen subset of
F0 F1 K0 K1 B0 B1 so that the plant of eqs 7-11, 19, driven open loop by the *logged* pressure
from each run's logged initial state, reproduces the logged angle and velocity:

    minimise  sum over runs and samples of (angle_model - angle)^2 + (w (vel_model - vel))^2

with w = `velocity_weight` (default T, so both terms are in rad). Open-loop replay (output error)
is used rather than one-step regression because it is unbiased by velocity noise. Two stages:

1. equation error: x2(i+1) - x2(i) = T (f + g u) is linear in F0 F1 K0 K1 B0 B1 (eqs 8-9), so a
   least-squares solve gives the starting point (exact on noise-free data from this plant);
2. Levenberg-Marquardt on the replay residuals, with the Jacobian from `jax.jacfwd` through the
   `lax.scan` replay (parameters scaled by their starting values), which also gives standard
   errors from (J^T J)^-1 at the optimum.

The spring constant k and the rest of the scenario (m, r, FL, M, L, g0, T, damping law) are known.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import _limits as limits
from ._errors import InputError
from ._plant import State, euler_step
from ._scenario import Scenario
from .hardware._log import Runs

IDENTIFIABLE = ("F0", "F1", "K0", "K1", "B0", "B1")


@dataclasses.dataclass(frozen=True)
class Identified:
    """Result: the fitted scenario, per-parameter values and standard errors, fit quality."""

    scenario: Scenario
    names: tuple[str, ...]
    initial: dict[str, float]
    equation_error: dict[str, float]
    fitted: dict[str, float]
    std: dict[str, float | None]
    rms_initial: float  # rad: angle rms of the replay with the starting scenario
    rms_fitted: float
    iterations: int

    def to_dict(self) -> dict:
        return {
            "params": {
                n: {
                    "initial": self.initial[n],
                    "equation_error": self.equation_error[n],
                    "fitted": self.fitted[n],
                    "std": self.std[n],
                }
                for n in self.names
            },
            "rms_angle_rad": {"initial": self.rms_initial, "fitted": self.rms_fitted},
            "iterations": self.iterations,
        }


def _with(scenario: Scenario, names: Sequence[str], values) -> Scenario:
    return dataclasses.replace(scenario, **dict(zip(names, values, strict=True)))


def replay(scenario: Scenario, k, angle0, velocity0, pressure):
    """Open-loop Euler replay (eq 19) from (angle0, velocity0) under the logged `pressure` (n,):
    returns predicted (angle, velocity), shape (n,), sample 0 being the initial state."""

    def body(carry, u_pair):
        state, u_prev = carry
        u = u_pair
        nxt = euler_step(state, u, k, scenario, u < u_prev)
        return (nxt, u), state

    init = (State(angle0, velocity0), jnp.zeros_like(angle0))
    _, states = jax.lax.scan(body, init, pressure)
    return states.x1, states.x2


def _residuals(z, scale, names, scenario, k, runs: Runs, weight):
    values = scale * z
    s = _with(scenario, names, values)

    def one(angle, velocity, pressure, mask):
        a, v = replay(s, k, angle[0], velocity[0], pressure)
        return jnp.concatenate([(a - angle) * mask, weight * (v - velocity) * mask])

    return jax.vmap(one)(runs.angle, runs.velocity, runs.pressure, runs.mask).ravel()


def equation_error_fit(
    scenario: Scenario, k: float, runs: Runs, names: Sequence[str]
) -> np.ndarray:
    """Stage 1: least squares on x2(i+1) - x2(i) = T (f + g u), linear in the muscle coefficients.

    Uses the inflation law (eq 7) for the damping term; the coefficients not in `names` keep their
    scenario values.
    """
    s = scenario
    m, r, T = float(s.m), float(s.r), s.T
    rows, rhs = [], []
    for a, v, u, w in zip(runs.angle, runs.velocity, runs.pressure, runs.mask, strict=True):
        n = int(w.sum())
        x1, x2, p = a[: n - 1], v[: n - 1], u[: n - 1]
        acc = (v[1:n] - x2) / T
        cols = {
            "F0": np.full_like(x1, 2.0 / (m * r)),
            "K0": -2.0 * x1 / m,
            "B0": -2.0 * x2 / m,
            "F1": 2.0 * p / (m * r),
            "K1": -2.0 * x1 * p / m,
            "B1": -2.0 * x2 * p / m,
        }
        known = (
            -2.0 * float(s.FL) / (m * r)
            - 2.0 * k * x1 / m
            - 2.0 * float(s.M) * float(s.g0) * float(s.L) * np.sin(x1) / (m * r**2)
        )
        for name in IDENTIFIABLE:
            if name not in names:
                known = known + float(getattr(s, name)) * cols[name]
        rows.append(np.stack([cols[n] for n in names], axis=1))
        rhs.append(acc - known)
    A, b = np.concatenate(rows), np.concatenate(rhs)
    col_scale = np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    sol, *_ = np.linalg.lstsq(A / col_scale, b, rcond=None)
    return sol / col_scale


def identify(
    runs: Runs,
    scenario: Scenario,
    k: float,
    names: Sequence[str] = IDENTIFIABLE,
    iterations: int = 50,
    velocity_weight: float | None = None,
) -> Identified:
    """Fit the muscle coefficients `names` to the logged `runs` (see the module docstring)."""
    names = tuple(names)
    bad = [n for n in names if n not in IDENTIFIABLE]
    if bad or not names or len(set(names)) != len(names):
        raise InputError(
            f"params must be distinct names from {', '.join(IDENTIFIABLE)}, got {names}"
        )
    iterations = limits.check_count(iterations, "iterations")
    samples, per_run = int(np.sum(runs.mask)), int(runs.angle.shape[-1])
    limits.check(limits.identify_work(iterations, len(names), samples, per_run))
    weight = scenario.T if velocity_weight is None else velocity_weight
    k = float(k)
    initial = np.array([float(getattr(scenario, n)) for n in names])
    start = equation_error_fit(scenario, k, runs, names)
    if not np.all(np.isfinite(start)):
        start = initial
    scale = np.where(np.abs(start) > 1e-9, np.abs(start), np.maximum(np.abs(initial), 1.0))
    data = Runs(*(jnp.asarray(x) for x in (runs.angle, runs.velocity, runs.pressure, runs.mask)))
    res = jax.jit(lambda z: _residuals(z, scale, names, scenario, k, data, weight))
    jac = jax.jit(jax.jacfwd(lambda z: _residuals(z, scale, names, scenario, k, data, weight)))
    z = start / scale
    r = res(z)
    cost = float(r @ r)
    lam = 1e-3
    it = 0
    for it in range(1, iterations + 1):  # noqa: B007 - `it` is reported
        J = np.asarray(jac(z))
        g = J.T @ np.asarray(r)
        H = J.T @ J
        improved = False
        for _ in range(12):
            step = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), -g)
            z_new = z + step
            r_new = res(z_new)
            c_new = float(r_new @ r_new)
            if np.isfinite(c_new) and c_new < cost:
                z, r, lam, improved = z_new, r_new, max(lam / 3, 1e-12), True
                break
            lam *= 4
        if not improved or abs(cost - c_new) <= 1e-14 * max(cost, 1e-300):
            cost = min(cost, c_new) if improved else cost
            break
        cost = c_new
    fitted = scale * np.asarray(z)
    J = np.asarray(jac(z))
    dof = max(int(np.sum(runs.mask)) * 2 - len(names), 1)
    try:
        cov = np.linalg.inv(J.T @ J) * cost / dof
        std = [
            float(np.sqrt(c)) * float(s) if c >= 0 else None
            for c, s in zip(np.diag(cov), scale, strict=True)
        ]
    except np.linalg.LinAlgError:
        std = [None] * len(names)
    n_real = float(np.sum(runs.mask))

    def rms(values):
        rr = np.asarray(res(values / scale))
        return float(np.sqrt(np.sum(_angle_part(rr, runs)) / n_real))

    return Identified(
        scenario=_with(scenario, names, [float(v) for v in fitted]),
        names=names,
        initial=dict(zip(names, map(float, initial), strict=True)),
        equation_error=dict(zip(names, map(float, start), strict=True)),
        fitted=dict(zip(names, map(float, fitted), strict=True)),
        std=dict(zip(names, std, strict=True)),
        rms_initial=rms(initial),
        rms_fitted=rms(fitted),
        iterations=it,
    )


def _angle_part(rr: np.ndarray, runs: Runs) -> np.ndarray:
    """Squared angle residuals out of the stacked (angle, velocity) residual vector."""
    n_runs, n = runs.angle.shape
    return (rr.reshape(n_runs, 2 * n)[:, :n] ** 2).ravel()
