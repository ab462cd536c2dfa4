"""Identify PAM coefficients (eqs 1-4) and the rig's effects from recorded runs, by autodiff.

Given logs of (angle, velocity, pressure) sampled every T (the `rig.csv` that
`python -m pamjax.validate` writes, or any arrays), `identify` fits F0 F1 K0 K1 B0 B1 and the rig's
effects (`model._effects`: friction, dead zone, dead time, valve lag, supply limit) so that the
plant of eqs 7-11, 19 with those effects, driven open loop by the *logged* command, reproduces the
logged angle and velocity (output error, which velocity noise does not bias):

    minimise  sum over runs and samples of ((angle_model - angle) / s_a)^2
                                          + ((vel_model - vel) / s_v)^2

1. Start: the equation error x2(i+1) - x2(i) = T (f + g u) is linear in the six muscle
   coefficients (eqs 8-9), so a least-squares solve gives a starting point (exact on noise-free
   data without effects); the effects start at a third of, once and three times their scale
   (`effect_scale`), and the fit with the lowest cost is kept.
2. Levenberg-Marquardt on the replay residuals, the Jacobian from `jax.jacfwd` through the
   `lax.scan` replay. Each run's start state (x1, x2) is fitted too, starting from its first
   sample: a joint rests where friction left it, and its first reading is as noisy as the rest.
   The coefficients with a hard physical sign stay in range (F1 > 0, B0 >= 0, B1 >= 0, K0 + K > 0,
   every effect >= 0, `model._ranges`): the steps are projected on those bounds and a
   coefficient the data push past one stays on it (active set), reported as "at bound".
3. Noise: s_a and s_v are the rms residuals of a first fit (angle and velocity weighted 1 : T),
   then the fit is repeated with those weights.
4. Identifiability (`identification._identifiability`): the rank and condition number of the
   whitened Jacobian and each coefficient's standard error. A coefficient whose standard error
   exceeds half its size (max(|fitted|, |prior|), for an effect at least a tenth of its scale),
   or that the data cannot see at all, is not
   identifiable: by default it is fixed at its prior value (the scenario's) and the rest
   refitted, one at a time, worst first; with `fix_unidentifiable=False` `identify` raises
   `NotIdentifiable` instead. By
   default, steps to a single target are refused outright: one equilibrium cannot separate F0
   from K0, nor F1 from K1.

The spring constant k (one per run) and the rest of the scenario (m, r, FL, M, L, g0, T, damping
law) are known.
Only K0 + k enters the plant, so K0 is the joint's stiffness beyond the spring that k says.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from .. import _limits as limits
from .._defaults import DEFAULT
from .._errors import InputError
from ..model._ranges import meaning
from ..model._scenario import Scenario
from . import _identifiability as ida
from ._fit import EFFECTS, IDENTIFIABLE, MUSCLE, Fit, Problem, equation_error_fit, replay
from ._runs import Runs

__all__ = ["DEFAULT", "IDENTIFIABLE", "Identified", "NotIdentifiable", "identify", "replay"]


def effect_scale(name: str, scenario: Scenario) -> float:
    """The size an effect is fitted in units of (and started from a share of): what a rig has."""
    u_max = float(scenario.u_max)
    return {
        "friction": 10.0,
        "dead_zone": 0.02 * u_max,
        "dead_time": scenario.T,
        "valve_tau": scenario.T,
        "supply_deficit": 0.05 * u_max,
        "viscous": 1.0,
    }[name]


class NotIdentifiable(InputError):
    """The data do not determine a coefficient that was asked for (exit code 2 in the CLI)."""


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
    #: Covariance of the identified coefficients (`names("identified")`, in that order; their
    #: units), the start states marginalised: what the data leave uncertain (`_record`).
    covariance: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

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
            "covariance": {
                "fields": self.names("identified"),
                "matrix": self.covariance.tolist(),
            },
        }


def _check(runs: Runs, scenario: Scenario, names: tuple[str, ...], controller: str, auto: bool):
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
            f"{runs.labels[run]} has pressure {runs.pressure[run, i]:g} at sample {i}, above the "
            f"scenario's u_max = {u_max:g}: recorded with another valve range or unit?"
        )
    targets = np.unique(np.round(runs.xd[np.isfinite(runs.xd)], 6))
    pairs = [p for p in (("F0", "K0"), ("F1", "K1")) if set(p) <= set(names)]
    if auto and len(targets) == 1 and pairs:
        raise NotIdentifiable(
            f"the log has steps to one target only (xd = {targets[0]:g} rad): its equilibrium is "
            f"one point of the muscle's force map, so {' and '.join('/'.join(p) for p in pairs)} "
            "trade off against each other; record at least two targets (validate --xd 0.698 "
            "1.047), or fit fewer coefficients with --params (e.g. F1,B0,B1)"
        )


def _first_fit(problem: Problem, prior: np.ndarray, free: np.ndarray, iterations: int) -> Fit:
    """From the equation-error solution and from the priors, angle and velocity weighted 1 : T;
    the best one. Then each channel is weighted by its own noise level. A fitted effect starts
    at least a third of its scale inside its bound 0 (at 0 a lag or a dead time has no slope),
    and from the priors with the effects at 1 and 3 times their scale too."""
    runs = problem.runs
    x0 = np.stack([runs.angle[:, 0], runs.velocity[:, 0]], axis=1)
    start = prior.copy()
    muscle = np.array([n in MUSCLE for n in problem.names])
    names = [n for n, f in zip(problem.names, free & muscle, strict=True) if f]
    if names:
        ee = equation_error_fit(problem.scenario, problem.k, runs, names)
        start[free & muscle] = np.where(np.isfinite(ee), ee, prior[free & muscle])
    inside = problem.lower + 0.01 * problem.scale * np.isfinite(problem.lower)
    effect_start = np.where(free & ~muscle, np.maximum(prior, problem.scale / 3.0), prior)
    start = np.where(muscle, np.maximum(start, inside), effect_start)
    starts = [start, np.where(muscle, prior, start)]
    if (free & ~muscle).any():  # the effects' scales differ between rigs: start from 1 and 3 too
        starts += [np.where(free & ~muscle, f * problem.scale, prior) for f in (1.0, 3.0)]
    fits = [problem.fit(p, x0, free, iterations) for p in starts]
    best = min(fits, key=_cost)
    stuck = best.at_bound & ~muscle  # an effect on 0, where a lag has no slope: try from its scale
    if stuck.any():
        fits.append(problem.fit(np.where(stuck, problem.scale, best.params), x0, free, iterations))
        best = min(fits, key=_cost)
    problem.weights = 1.0 / problem.noise(best, int(free.sum()) + x0.size)
    return best._replace(iterations=sum(f.iterations for f in fits))


def _cost(fit: Fit) -> float:
    return fit.cost if np.isfinite(fit.cost) else np.inf


def _analyse(problem: Problem, fit: Fit, free: np.ndarray):
    """Identifiability of the coefficients estimated (free, not on a bound) with the start states:
    (estimated mask, analysis, standard errors (p,), NaN where not estimated)."""
    est = free & ~fit.at_bound
    cols = np.concatenate([est, np.ones(fit.x0.size, bool)])
    dof = 2 * problem.runs.n_samples - int(cols.sum())
    channels = problem.channels(fit.residuals)
    rho = max(ida.lag1_autocorrelation(channels[:, c], problem.runs.mask) for c in (0, 1))
    analysis = ida.analyse(fit.jacobian[:, cols], fit.residuals, dof, rho)
    std = np.full(free.size, np.nan)
    std[est] = analysis.std[: est.sum()] * problem.scale[est]
    return est, analysis, std


def _covariance(analysis, std: np.ndarray, est: np.ndarray) -> np.ndarray:
    """The estimated coefficients' covariance in their own units: their block of the
    correlation (the start states marginalised) scaled by their standard errors."""
    s = std[est]
    n = int(est.sum())
    return analysis.correlation[:n, :n] * np.outer(s, s)


def check_work(runs: Runs, names: Sequence[str], iterations: int) -> int:
    """`iterations` checked, and the fit's work (`pamjax._limits.identify_work`: time and memory
    grow with runs x samples) within the budget, or `InputError` with the estimate."""
    iterations = limits.check_count(iterations, "iterations")
    samples, per_run = int(np.sum(runs.mask)), int(runs.angle.shape[-1])
    n_runs = int(runs.angle.shape[0])
    limits.check(limits.identify_work(iterations, len(names), samples, per_run, n_runs))
    return iterations


def identify(
    runs: Runs,
    scenario: Scenario,
    k,
    names: Sequence[str] = DEFAULT,
    iterations: int = 100,
    fix_unidentifiable: bool = True,
    controller: str = "recorded",
) -> Identified:
    """Fit the muscle coefficients and rig effects `names` to the logged `runs` (see the module
    docstring).

    `scenario` is the one the runs were recorded with: its coefficients are the priors (start and
    fixed values; an effect it does not model is 0). `k` is the spring (N/m) of every run, or one
    per run (runs recorded with several springs). `controller`: "recorded" (default) keeps the
    controller's model at the recorded scenario's muscle in the returned scenario (`model`), so
    that it simulates what the rig did; "fitted" lets the controller design with the fitted muscle
    too.
    """
    names = tuple(names)
    _check(runs, scenario, names, controller, fix_unidentifiable)
    iterations = check_work(runs, names, iterations)
    k = np.broadcast_to(np.asarray(k, float), runs.angle.shape[:1]).copy()
    modelled = set(scenario.effects())
    replayed = tuple(n for n in IDENTIFIABLE if n in MUSCLE or n in names or n in modelled)
    prior = np.array([float(scenario.value(n)) for n in replayed])
    scale = np.array(
        [
            max(abs(p), 1e-3) if n in MUSCLE else effect_scale(n, scenario)
            for n, p in zip(replayed, prior, strict=True)
        ]
    )
    problem = Problem(scenario, k, runs, np.array([1.0, scenario.T]), scale, replayed)
    free = np.array([n in names for n in replayed])
    fit = _first_fit(problem, prior, free, iterations)
    iterations_done = fit.iterations
    dropped: dict[str, tuple[str, dict]] = {}
    while True:
        fit = problem.fit(fit.params, fit.x0, free, iterations)
        iterations_done += fit.iterations
        est, analysis, std = _analyse(problem, fit, free)
        size = np.maximum(np.abs(fit.params), np.abs(prior))
        size = np.where([n in EFFECTS for n in replayed], np.maximum(size, 0.1 * scale), size)
        rel = np.where(est, std / size, 0.0)
        worst = int(np.argmax(rel))
        if not (est.any() and (analysis.singular or rel[worst] > ida.RELATIVE_STD_MAX)):
            break
        # Not identifiable: say why, then refuse, or fix it at its prior and refit the rest.
        cols = np.concatenate([est, np.ones(fit.x0.size, bool)])
        sub = tuple(n for n, c in zip(_col_names(replayed, runs), cols, strict=True) if c)
        name = replayed[worst]
        corr = ida.high_correlations(analysis, sub, sub.index(name), np.arange(est.sum()))
        why = _why_not(name, std[worst], size[worst], corr, analysis.singular)
        if not fix_unidentifiable:
            raise NotIdentifiable(f"{why}; {SUGGESTION}")
        dropped[name] = (why, corr)
        free[worst] = False
        fit = fit._replace(params=np.where(np.arange(free.size) == worst, prior, fit.params))
    if not np.isfinite(fit.cost):
        raise InputError("the fit diverged: the model's replay of this log overflows")
    if not est.any():
        raise NotIdentifiable(f"the log determines none of {', '.join(names)}; {SUGGESTION}")
    fitted = _with(scenario, replayed, fit.params)
    est_names = tuple(n for n, e in zip(replayed, est, strict=True) if e)
    coefficients = {}
    for i, name in enumerate(replayed):
        value, corr, why = float(fit.params[i]), {}, ""
        if name in dropped:
            status, (why, corr) = "not identifiable", dropped[name]
        elif fit.at_bound[i]:
            status, why = "at bound", _at_bound_note(name, value)
        elif est[i]:
            j = est_names.index(name)
            corr = ida.high_correlations(analysis, est_names, j, np.arange(len(est_names)))
            status, why = "identified", meaning(name, value, fitted) if name in MUSCLE else ""
        else:
            status = "not fitted"
        std_i = float(std[i]) if status == "identified" else None
        coefficients[name] = Coefficient(name, value, float(prior[i]), status, std_i, corr, why)
    noise = 1.0 / problem.weights
    x0_logged = np.stack([runs.angle[:, 0], runs.velocity[:, 0]], axis=1)
    return Identified(
        scenario=dataclasses.replace(
            fitted, model=scenario.controller_muscle() if controller == "recorded" else None
        ),
        coefficients=coefficients,
        rank=analysis.rank,
        condition_number=analysis.condition_number,
        noise=(float(noise[0]), float(noise[1])),
        autocorrelation=analysis.rho,
        inflation=analysis.inflation,
        rms_initial=problem.angle_rms(prior, x0_logged),
        rms_fitted=problem.angle_rms(fit.params, fit.x0),
        start_states=fit.x0,
        iterations=iterations_done,
        covariance=_covariance(analysis, std, est),
    )


SUGGESTION = (
    "record more targets (e.g. --xd 0.5 0.8 1.1), steps with another spring, or longer steps; "
    "or leave it out of --params to keep its prior value"
)


def _col_names(names: tuple[str, ...], runs: Runs) -> tuple[str, ...]:
    return names + tuple(f"x0[{i}]" for i in range(2 * runs.angle.shape[0]))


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
    if name in EFFECTS:
        return f"{name} = {value:.4g}: the data show none (on its lower bound 0)"
    return (
        f"{name} = {value:.4g} is on its hard physical limit: the data push it past, which no "
        "muscle does (the model misses something the rig does, e.g. friction or a dead zone)"
    )


def _with(scenario: Scenario, names: tuple[str, ...], values) -> Scenario:
    """`scenario` with the fitted values; an effect fitted to 0 is not modelled (None)."""
    fitted = {n: float(v) for n, v in zip(names, values, strict=True)}
    return dataclasses.replace(
        scenario, **{n: None if n in EFFECTS and v == 0.0 else v for n, v in fitted.items()}
    )
