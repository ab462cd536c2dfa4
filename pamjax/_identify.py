"""Identify PAM coefficients (eqs 1-4) from recorded step responses, by autodiff.

Given logs of (angle, velocity, pressure) sampled every T (the `rig.csv` that
`python -m pamjax.validate` writes, or any arrays), `identify` fits F0 F1 K0 K1 B0 B1 so that the
plant of eqs 7-11, 19, driven open loop by the *logged* pressure, reproduces the logged angle and
velocity (output error, which velocity noise does not bias):

    minimise  sum over runs and samples of ((angle_model - angle) / s_a)^2
                                          + ((vel_model - vel) / s_v)^2

1. Start: the equation error x2(i+1) - x2(i) = T (f + g u) is linear in the six coefficients
   (eqs 8-9), so a least-squares solve gives a starting point (exact on noise-free data).
2. Levenberg-Marquardt on the replay residuals, the Jacobian from `jax.jacfwd` through the
   `lax.scan` replay. Each run's start state (x1, x2) is fitted too, starting from its first
   sample: a joint rests where friction left it, and its first reading is as noisy as the rest.
   The coefficients with a hard physical sign stay in range (F1 > 0, B0 >= 0, B1 >= 0, K0 + K > 0,
   `pamjax._ranges`): the steps are projected on those bounds and a coefficient the data push
   past one stays on it (active set), reported as "at bound".
3. Noise: s_a and s_v are the rms residuals of a first fit (angle and velocity weighted 1 : T),
   then the fit is repeated with those weights.
4. Identifiability (`pamjax._identifiability`): the rank and condition number of the whitened
   Jacobian and each coefficient's standard error. A coefficient whose standard error exceeds half
   its size (or that the data cannot see at all) is not identifiable: by default it is fixed at its
   prior value (the scenario's) and the rest refitted, one at a time, worst first; with
   `fix_unidentifiable=False` `identify` raises `NotIdentifiable` instead.

The spring constant k and the rest of the scenario (m, r, FL, M, L, g0, T, damping law) are known.
Only K0 + k enters the plant, so K0 is the joint's stiffness beyond the spring that k says.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import _identifiability as ida
from ._errors import InputError
from ._plant import State, euler_step
from ._ranges import hard_lower_bound, meaning
from ._scenario import Scenario

IDENTIFIABLE = ("F0", "F1", "K0", "K1", "B0", "B1")
#: Scale of the fitted start state (rad, rad/s): the LM works in these units.
_X0_SCALE = np.array([0.01, 0.1])


class NotIdentifiable(InputError):
    """The data do not determine a coefficient that was asked for (exit code 2 in the CLI)."""


@dataclasses.dataclass(frozen=True)
class Runs:
    """Logged step responses, padded to one length: arrays of shape (n_runs, n_max); `mask` marks
    real samples (1) and padding (0); `xd` is each run's target (NaN where unknown)."""

    angle: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    mask: np.ndarray
    xd: np.ndarray

    @classmethod
    def from_lists(cls, angles, velocities, pressures, xd=None) -> Runs:
        if not angles:
            raise InputError("no runs to identify from")
        n = max(len(a) for a in angles)
        if min(len(a) for a in angles) < 3:
            raise InputError("each run needs at least 3 samples to identify from")

        def pad(rows):
            out = np.zeros((len(rows), n))
            for i, r in enumerate(rows):
                out[i, : len(r)] = r
            return out

        mask = pad([np.ones(len(a)) for a in angles])
        xd = np.full(len(angles), np.nan) if xd is None else np.asarray(xd, float)
        return cls(pad(angles), pad(velocities), pad(pressures), mask, xd)

    @property
    def n_samples(self) -> int:
        return int(self.mask.sum())


@dataclasses.dataclass(frozen=True)
class Coefficient:
    """One coefficient's result. `status`: "identified" (with `std`), "not identifiable" (fixed at
    its prior), "at bound" (on its hard physical limit) or "not fitted" (not asked for)."""

    name: str
    value: float
    prior: float
    status: str
    std: float | None
    correlations: dict[str, float]
    note: str

    def to_dict(self) -> dict:
        std = self.std if self.status == "identified" else self.status
        return {
            "fitted": self.value,
            "std": std,
            "status": self.status,
            "prior": self.prior,
            "correlations": self.correlations,
            "note": self.note,
        }


@dataclasses.dataclass(frozen=True)
class Identified:
    """Result: the fitted scenario, each coefficient's value and status, fit quality."""

    scenario: Scenario
    coefficients: dict[str, Coefficient]
    rank: int
    condition_number: float
    noise: tuple[float, float]  # rms residual of angle (rad) and velocity (rad/s)
    autocorrelation: float
    inflation: float
    rms_initial: float  # rad: angle rms of the replay with the starting scenario
    rms_fitted: float
    start_states: np.ndarray  # (n_runs, 2): fitted x1, x2 at each run's first sample
    iterations: int

    @property
    def fitted(self) -> dict[str, float]:
        return {n: c.value for n, c in self.coefficients.items()}

    @property
    def std(self) -> dict[str, float | None]:
        return {n: c.std for n, c in self.coefficients.items()}

    def names(self, status: str) -> list[str]:
        return [n for n, c in self.coefficients.items() if c.status == status]

    def to_dict(self) -> dict:
        return {
            "params": {n: c.to_dict() for n, c in self.coefficients.items()},
            "identifiability": {
                "rank": self.rank,
                "condition_number": self.condition_number,
                "not_identifiable": self.names("not identifiable"),
                "at_bound": self.names("at bound"),
            },
            "noise": {
                "angle_rad": self.noise[0],
                "velocity_rad_s": self.noise[1],
                "residual_autocorrelation": self.autocorrelation,
                "std_inflation": self.inflation,
            },
            "rms_angle_rad": {"initial": self.rms_initial, "fitted": self.rms_fitted},
            "start_states": self.start_states.tolist(),
            "iterations": self.iterations,
        }


def replay(scenario: Scenario, k, angle0, velocity0, pressure):
    """Open-loop Euler replay (eq 19) from (angle0, velocity0) under the logged `pressure` (n,):
    returns predicted (angle, velocity), shape (n,), sample 0 being the initial state."""

    def body(carry, u):
        state, u_prev = carry
        nxt = euler_step(state, u, k, scenario, u < u_prev)
        return (nxt, u), state

    init = (State(angle0, velocity0), jnp.zeros_like(angle0))
    _, states = jax.lax.scan(body, init, pressure)
    return states.x1, states.x2


def _residuals(params, x0, scenario, k, data, weights):
    """Whitened residuals, runs x (angle samples, velocity samples), flattened."""
    s = dataclasses.replace(scenario, **dict(zip(IDENTIFIABLE, params, strict=True)))

    def one(angle, velocity, pressure, mask, start):
        a, v = replay(s, k, start[0], start[1], pressure)
        return jnp.concatenate([(a - angle) * mask * weights[0], (v - velocity) * mask * weights[1]])

    return jax.vmap(one)(data[0], data[1], data[2], data[3], x0).ravel()


_res = jax.jit(_residuals)
_jac = jax.jit(jax.jacfwd(_residuals, argnums=(0, 1)))


def equation_error_fit(scenario: Scenario, k: float, runs: Runs, names: Sequence[str]):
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
        rhs.append((v[1:n] - x2) / T - known)
    A, b = np.concatenate(rows), np.concatenate(rhs)
    col_scale = np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    sol, *_ = np.linalg.lstsq(A / col_scale, b, rcond=None)
    return sol / col_scale


@dataclasses.dataclass
class _Problem:
    """The data and fixed settings of one identification, and the LM on a chosen free set."""

    scenario: Scenario
    k: float
    runs: Runs
    weights: np.ndarray
    lower: np.ndarray  # (6,) hard lower bounds (with a margin where strict)
    scale: np.ndarray  # (6,) the coefficients' own sizes

    def __post_init__(self):
        r = self.runs
        self.data = tuple(jnp.asarray(x) for x in (r.angle, r.velocity, r.pressure, r.mask))

    def residuals(self, params, x0) -> np.ndarray:
        out = _res(jnp.asarray(params), jnp.asarray(x0), self.scenario, self.k, self.data,
                   jnp.asarray(self.weights))  # fmt: skip
        return np.asarray(out)

    def jacobian(self, params, x0) -> np.ndarray:
        """(n, 6 + 2 n_runs) Jacobian in scaled units (coefficients / scale, x0 / _X0_SCALE)."""
        jp, jx = _jac(jnp.asarray(params), jnp.asarray(x0), self.scenario, self.k, self.data,
                      jnp.asarray(self.weights))  # fmt: skip
        jx = np.asarray(jx) * _X0_SCALE
        return np.concatenate([np.asarray(jp) * self.scale, jx.reshape(jx.shape[0], -1)], axis=1)

    def fit(self, params, x0, free, iterations):
        """Box-constrained Levenberg-Marquardt over params[free] and every run's x0."""
        params, x0 = np.array(params, float), np.array(x0, float)
        cols = np.concatenate([free, np.ones(x0.size, bool)])
        lower = np.concatenate([self.lower / self.scale, np.full(x0.size, -np.inf)])[cols]

        def unpack(v):
            p = params.copy()
            p[free] = v[: free.sum()] * self.scale[free]
            return p, v[free.sum() :].reshape(x0.shape) * _X0_SCALE

        v = np.concatenate([params[free] / self.scale[free], (x0 / _X0_SCALE).ravel()])
        v = np.maximum(v, lower)
        r = self.residuals(*unpack(v))
        cost, lam, it = float(r @ r), 1e-3, 0
        for it in range(1, iterations + 1):  # noqa: B007 - `it` is reported
            J = self.jacobian(*unpack(v))[:, cols]
            g, H = J.T @ r, J.T @ J
            # On a bound with the gradient pushing past it: hold (the active set).
            hold = (v <= lower) & (g > 0)
            move = ~hold
            d = np.diag(H)[move] + 1e-12 * max(float(np.max(np.diag(H))), 1e-300)
            improved = False
            for _ in range(15):
                step = np.zeros_like(v)
                A = H[np.ix_(move, move)] + lam * np.diag(d)
                step[move] = np.linalg.solve(A, -g[move])
                v_new = np.maximum(v + step, lower)
                r_new = self.residuals(*unpack(v_new))
                c_new = float(r_new @ r_new)
                if np.isfinite(c_new) and c_new < cost:
                    improved = True
                    break
                lam *= 4.0
            if not improved:
                break
            done = cost - c_new <= 1e-12 * cost
            v, r, cost, lam = v_new, r_new, c_new, max(lam / 3.0, 1e-12)
            if done:
                break
        p, x = unpack(v)
        J = self.jacobian(p, x)
        at_bound = np.zeros(6, bool)
        at_bound[free] = (v[: free.sum()] <= lower[: free.sum()]) & ((J[:, cols].T @ r)[
            : free.sum()] >= 0)  # fmt: skip
        return p, x, r, J, cost, it, at_bound


def _lower_bounds(k: float, scale: np.ndarray) -> np.ndarray:
    out = []
    for name, s in zip(IDENTIFIABLE, scale, strict=True):
        lo, strict = hard_lower_bound(name, k)
        margin = 1e-6 * max(s, abs(lo)) if strict else 0.0
        out.append(lo + margin)
    return np.array(out)


def _angle_rms(problem: _Problem, params, x0) -> float:
    runs = problem.runs
    n_runs, n = runs.angle.shape
    r = problem.residuals(params, x0).reshape(n_runs, 2, n)[:, 0] / problem.weights[0]
    return float(np.sqrt(np.sum(r**2) / runs.n_samples))


def _noise(problem: _Problem, r: np.ndarray, n_free: int) -> np.ndarray:
    """rms residual per channel (angle, velocity), in data units, corrected for the fit's dof."""
    runs = problem.runs
    n_runs, n = runs.angle.shape
    per = (r.reshape(n_runs, 2, n) / problem.weights[None, :, None]) ** 2
    dof_share = max(1.0 - n_free / (2 * runs.n_samples), 0.5)
    rms = np.sqrt(per.sum(axis=(0, 2)) / (runs.n_samples * dof_share))
    return np.maximum(rms, 1e-12)


def identify(
    runs: Runs,
    scenario: Scenario,
    k: float,
    names: Sequence[str] = IDENTIFIABLE,
    iterations: int = 100,
    fix_unidentifiable: bool = True,
    controller: str = "recorded",
) -> Identified:
    """Fit the muscle coefficients `names` to the logged `runs` (see the module docstring).

    `scenario` is the one the runs were recorded with: its coefficients are the priors (start and
    fixed values). `controller`: "recorded" (default) keeps the controller's model at the
    recorded scenario's muscle in the returned scenario (`model`), so that it simulates what the
    rig did; "fitted" lets the controller design with the fitted muscle too.
    """
    names = tuple(names)
    bad = [n for n in names if n not in IDENTIFIABLE]
    if bad or not names or len(set(names)) != len(names):
        raise InputError(
            f"params must be distinct names from {', '.join(IDENTIFIABLE)}, got {names}"
        )
    if controller not in ("recorded", "fitted"):
        raise InputError(f"controller must be 'recorded' or 'fitted', got {controller!r}")
    u_max = float(scenario.u_max)
    high = runs.pressure * runs.mask > u_max * (1 + 1e-6)
    if np.any(high):
        run, i = np.argwhere(high)[0]
        raise InputError(
            f"run {run} has pressure {runs.pressure[run, i]:g} at sample {i}, above the "
            f"scenario's u_max = {u_max:g}: recorded with another valve range or unit?"
        )
    targets = np.unique(np.round(runs.xd[np.isfinite(runs.xd)], 6))
    pairs = [p for p in (("F0", "K0"), ("F1", "K1")) if set(p) <= set(names)]
    if fix_unidentifiable and len(targets) == 1 and pairs:
        raise NotIdentifiable(
            f"the log has steps to one target only (xd = {targets[0]:g} rad): its equilibrium is "
            f"one point of the muscle's force map, so {' and '.join('/'.join(p) for p in pairs)} "
            "trade off against each other; record at least two targets (validate --xd 0.698 "
            "1.047), or fit fewer coefficients with --params (e.g. F1,B0,B1)"
        )
    k = float(k)
    prior = np.array([float(getattr(scenario, n)) for n in IDENTIFIABLE])
    scale = np.maximum(np.abs(prior), 1e-3)
    problem = _Problem(scenario, k, runs, np.array([1.0, scenario.T]), _lower_bounds(k, scale),
                       scale)  # fmt: skip
    free = np.array([n in names for n in IDENTIFIABLE])
    x0 = np.stack([runs.angle[:, 0], runs.velocity[:, 0]], axis=1)

    start = prior.copy()
    ee = equation_error_fit(scenario, k, runs, [n for n in IDENTIFIABLE if n in names])
    start[free] = np.where(np.isfinite(ee), ee, prior[free])
    start = np.maximum(start, problem.lower + 0.01 * scale * (problem.lower > -np.inf))
    fits = [problem.fit(p, x0, free, iterations) for p in (start, prior)]
    best = min(fits, key=lambda f: f[4])
    noise = _noise(problem, best[2], int(free.sum()) + x0.size)
    problem.weights = 1.0 / noise
    total_iterations = sum(f[5] for f in fits)
    not_identifiable: dict[str, tuple[str, dict]] = {}
    while True:
        params, x0_fit, r, J, cost, it, at_bound = problem.fit(best[0], best[1], free, iterations)
        total_iterations += it
        best = (params, x0_fit)
        est = free & ~at_bound
        cols = np.concatenate([est, np.ones(x0.size, bool)])
        dof = 2 * runs.n_samples - int(cols.sum())
        n_runs, n = runs.angle.shape
        per_channel = r.reshape(n_runs, 2, n)
        rho = max(ida.lag1_autocorrelation(per_channel[:, c], runs.mask) for c in (0, 1))
        analysis = ida.analyse(J[:, cols], r, dof, rho)
        std = np.full(6, np.nan)
        std[est] = analysis.std[: est.sum()] * scale[est]
        size = np.maximum(np.abs(params), np.abs(prior))
        rel = np.where(est, std / size, 0.0)
        worst = int(np.argmax(rel))
        if not (est.any() and (analysis.singular or rel[worst] > ida.RELATIVE_STD_MAX)):
            break
        sub = tuple(n for n, c in zip(_col_names(runs), cols, strict=True) if c)
        corr = ida.high_correlations(analysis, sub, sub.index(IDENTIFIABLE[worst]),
                                     np.arange(est.sum()))  # fmt: skip
        why = _why_not(IDENTIFIABLE[worst], std[worst], size[worst], corr, analysis.singular)
        if not fix_unidentifiable:
            raise NotIdentifiable(f"{why}; {SUGGESTION}")
        not_identifiable[IDENTIFIABLE[worst]] = (why, corr)
        free[worst] = False
        best = (np.where(np.arange(6) == worst, prior, params), x0_fit)

    if not np.isfinite(cost):
        raise InputError("the fit diverged: the model's replay of this log overflows")
    if fix_unidentifiable and not est.any():
        raise NotIdentifiable(f"the log determines none of {', '.join(names)}; {SUGGESTION}")
    est_names = [n for n, e in zip(IDENTIFIABLE, est, strict=True) if e]
    fitted = _with(scenario, params)
    coefficients = {}
    for i, name in enumerate(IDENTIFIABLE):
        value = float(params[i])
        if name in not_identifiable:
            status, why, corr = "not identifiable", *not_identifiable[name]
        elif at_bound[i]:
            status, why, corr = "at bound", _at_bound_note(name, value), {}
        elif est[i]:
            j = est_names.index(name)
            corr = ida.high_correlations(analysis, tuple(est_names), j, np.arange(len(est_names)))
            status, why = "identified", meaning(name, value, fitted)
        else:
            status, why, corr = "not fitted", "", {}
        coefficients[name] = Coefficient(
            name, value, float(prior[i]), status,
            float(std[i]) if status == "identified" else None, corr, why,
        )  # fmt: skip
    model = scenario.controller_muscle() if controller == "recorded" else None
    problem.weights = np.array([1.0, scenario.T])
    return Identified(
        scenario=dataclasses.replace(fitted, model=model),
        coefficients=coefficients,
        rank=analysis.rank,
        condition_number=analysis.condition_number,
        noise=(float(noise[0]), float(noise[1])),
        autocorrelation=analysis.rho,
        inflation=analysis.inflation,
        rms_initial=_angle_rms(problem, prior, x0),
        rms_fitted=_angle_rms(problem, params, x0_fit),
        start_states=x0_fit,
        iterations=total_iterations,
    )


SUGGESTION = (
    "record more targets (e.g. --xd 0.5 0.8 1.1), steps with another spring, or longer steps; "
    "or leave it out of --params to keep its prior value"
)


def _col_names(runs: Runs) -> tuple[str, ...]:
    return IDENTIFIABLE + tuple(f"x0[{i}]" for i in range(2 * runs.angle.shape[0]))


def _why_not(name, std, size, corr, singular) -> str:
    if singular or not np.isfinite(std):
        head = f"{name} is not identifiable from this log: the data cannot see it"
    else:
        head = (
            f"{name} is not identifiable from this log: its standard error {std:.3g} is "
            f"{std / size:.0%} of its size {size:.3g}"
        )
    if corr:
        head += " (correlated " + ", ".join(f"{v:+.3f} with {n}" for n, v in corr.items()) + ")"
    return head


def _at_bound_note(name: str, value: float) -> str:
    return (
        f"{name} = {value:.4g} is on its hard physical limit: the data push it past, which no "
        "muscle does (the model misses something the rig does, e.g. friction or a dead zone)"
    )


def _with(scenario: Scenario, values) -> Scenario:
    return dataclasses.replace(
        scenario, **{n: float(v) for n, v in zip(IDENTIFIABLE, values, strict=True)}
    )
