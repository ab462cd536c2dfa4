"""One reading against the tables it was not fitted to: III, IV, VI (B0 row) and VII.

Everything runs in one compiled program per reading (compiling is most of the time): a vmapped
grid search and a vmapped GDM over the same 49 scenarios (the nominal one, then the 24
perturbations of Tables VI-VII in `matched` mode, then the same 24 in `mismatch` mode), Table
V's totals and Table IV's responses. The
nominal scenario carries its controller model explicitly (`with_mismatched_model`), so both
modes share one pytree structure and one compiled program; in matched mode a perturbation moves
the plant and that model together, which is the same as the controller designing with the
perturbed muscle. The nominal GDM runs are Table III's (the five starts, seed 0).

Distances to the paper (docs/readings.md), all dimensionless, 0 = the paper's numbers:

- table_v: rms relative error of eq 21 at Table V's five K (the fitted table);
- table_iii: mean over Table III's five starts of |ln(K*_gdm / K*_paper)|, the paper's optimiser
  from the paper's starts (`table_iii_grid`: |ln(K*_grid / 319)|, the exact optimum);
- table_iv: mean |ln(t / t_paper)| over Table IV's five delay times and the four finite settling
  times (a response that never settles counts with the horizon, a lower bound of its settling
  time); `table_iv_delay`: the delays only;
- table_vi_b0: sum |dK*_m - dK*_paper,m| / sum |dK*_paper,m| over the four B0 perturbations;
- table_vii: mean over the six coefficients of |ln(S / S_paper)|, S floored at `S_FLOOR`.

table_vi_b0 and table_vii are computed for each mode and optimiser (`..._matched_gdm`, ...); the
headline value is the paper's optimiser (GDM) in whichever mode comes closer.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import _paper_values as pv
from .._limits import GRID_POINTS
from ..analysis._sensitivity import METHODS, PARAMS, eq23, grid_shift
from ..analysis._sensitivity import perturbations_in_range as applied_deltas
from ..model._cost import costs_at
from ..model._metrics import step_metrics
from ..model._rollout import rollout
from ..model._scenario import MODES, Scenario
from ..optimize import gdm_optimum, k_grid, start_keys
from ..optimize._grid import refined_optimum

DELTAS = pv.TABLE_VI_DELTAS
#: Floor of S in Table VII's log distance: below the grid's resolution of K* (about 1e-4 K* over
#: a mean |delta| of 15) a zero and a tiny S are the same measurement.
S_FLOOR = 1e-3
#: The grid's size and refinement, as `pamjax sensitivity` uses them.
GRID_N, N_FINE = GRID_POINTS, 101
#: Paper's Table III mean optimum (N/m), the grid optimum's reference.
K_OPT_PAPER = float(np.mean(pv.TABLE_III_K_OPT))
IV_TIMES = ("delay_time_ms", "settling_time_ms")
#: GDM iteration budget per run: about 3x the paper's "within 350 iterations"; a run that uses
#: it up returns the best K it evaluated (docs/readings.md measures what the cap changes).
MAX_ITER = 1000


def perturbed_batch(scenario: Scenario):
    """(scenarios, in_axes, grid shifts, labels): nominal, 24 matched, 24 mismatch perturbations.

    The perturbations are the ones `pamjax.sensitivity_table` applies: Table VI's deltas, clipped
    where they would cross a coefficient's non-strict hard bound (B1 = 9 - 20 is taken at B1 = 0),
    and each label carries the delta applied, which eq 23 divides by. Only the six coefficients
    (of the plant and of the controller's model) are batched; every other field stays a scalar
    shared by the batch, so the rollout keeps its unbatched fast paths (the load term's branch).
    """
    base = scenario.with_mismatched_model()
    steps = [(p, d) for p in PARAMS for d in applied_deltas(base, p, list(DELTAS))[0]]
    scenarios = [base]
    labels = [("nominal", None, 0.0)]
    for mode in MODES:
        scenarios += [_perturb(base, p, d, mode == "matched") for p, d in steps]
        labels += [(mode, p, d) for p, d in steps]
    shifts = [grid_shift(p, d) for _, p, d in labels]

    def column(get):
        return jnp.asarray([float(get(s)) for s in scenarios])

    plant = {p: column(lambda s, p=p: getattr(s, p)) for p in PARAMS}
    model = {p: column(lambda s, p=p: getattr(s.model, p)) for p in PARAMS}
    batch = dataclasses.replace(base, **plant, model=dataclasses.replace(base.model, **model))
    axes = jax.tree.map(lambda _: None, base)
    axes = dataclasses.replace(
        axes,
        **dict.fromkeys(PARAMS, 0),
        model=dataclasses.replace(axes.model, **dict.fromkeys(PARAMS, 0)),
    )
    return batch, axes, jnp.asarray(shifts), labels


def _perturb(base: Scenario, name: str, delta: float, matched: bool) -> Scenario:
    """`base` (its model frozen) with coefficient `name` moved by `delta`: the plant's, and in
    matched mode the model's too, so that both modes keep one pytree structure (matched mode is
    otherwise `model=None`, `Scenario.with_mode`)."""
    moved = base.perturb(name, delta)
    if not matched:
        return moved
    model = base.model
    model = dataclasses.replace(model, **{name: getattr(model, name) + delta})
    return dataclasses.replace(moved, model=model)


@functools.partial(jax.jit, static_argnames=("axes", "n_fine", "max_iter"))
def _measure(scenario, batch, axes, grids, starts, keys, n_fine, max_iter):
    """Every number of one evaluation in one compiled program (compiling dominates otherwise):
    the grid and GDM optima of the batch, Table V's totals and Table IV's responses."""

    def gdm(s):
        run = jax.vmap(lambda k0, key: gdm_optimum(s, k0, key, max_iter=max_iter))(starts, keys)
        return run.k_opt, run.cost, run.iterations

    ks = jnp.asarray(pv.TABLE_KS)
    return (
        jax.vmap(refined_optimum, in_axes=(axes, 0, None))(batch, grids, n_fine),
        jax.vmap(gdm, in_axes=(axes,))(batch),
        costs_at(ks, scenario),
        jax.vmap(lambda k: rollout(k, scenario).angle)(ks),
    )


def _sensitivities(k_opts: np.ndarray, labels) -> dict:
    """{mode: {"S": {param: S}, "b0_shifts": [...]}} from the batch's optima (row 0 nominal)."""
    out = {}
    for mode in MODES:
        rows = [i for i, (m, _, _) in enumerate(labels) if m == mode]
        s_of, b0 = {}, []
        for p in PARAMS:
            idx = [i for i in rows if labels[i][1] == p]
            shifts = [float(k_opts[i] - k_opts[0]) for i in idx]
            deltas = [labels[i][2] for i in idx]
            s_of[p] = eq23(shifts, deltas)
            if p == "B0":
                b0 = shifts
        out[mode] = {"S": s_of, "b0_shifts": b0}
    return out


def table_iv(scenario: Scenario, angles) -> dict:
    """Table IV's four metrics at its five K from the responses `angles` (one row per K):
    {metric: [value per K]}, times in ms, None = never."""
    t = np.arange(np.shape(angles)[1]) * scenario.T
    rows = [step_metrics(t, np.asarray(a), float(scenario.xd)) for a in angles]
    ms = {"settling_time_ms": "settling_time_s", "delay_time_ms": "delay_time_s"}
    out = {"ks": list(pv.TABLE_KS)}
    out["overshoot_rad"] = [r["overshoot_rad"] for r in rows]
    for key, src in ms.items():
        out[key] = [None if r[src] is None else 1000.0 * r[src] for r in rows]
    out["steady_state_error_rad"] = [r["steady_state_error_rad"] for r in rows]
    return out


def table_iv_distance(iv: dict, horizon_s: float, keys=IV_TIMES) -> float:
    """Mean |ln(t / t_paper)| over the finite paper times of `keys` (module docstring)."""
    terms = []
    for key in keys:
        for ours, paper in zip(iv[key], pv.TABLE_IV_SIM[key], strict=True):
            if not math.isfinite(paper):
                continue
            t = 1000.0 * horizon_s if ours is None else max(ours, 1e-9)
            terms.append(abs(math.log(t / paper)))
    return float(np.mean(terms))


def table_vii_distance(s_of: dict) -> float:
    """Mean over the six coefficients of |ln(max(S, S_FLOOR) / S_paper)|."""
    return float(np.mean([abs(math.log(max(s_of[p], S_FLOOR) / pv.TABLE_VII[p])) for p in PARAMS]))


def table_vi_distance(shifts) -> float:
    paper = np.asarray(pv.TABLE_VI_K_SHIFTS_B0)
    return float(np.sum(np.abs(np.asarray(shifts) - paper)) / np.sum(np.abs(paper)))


def table_v(costs) -> list[dict]:
    """Eq 21 at Table V's five K (`costs`) beside the paper's simulation column."""
    return [
        {"k": k, "target": t, "cost": float(c), "relative_residual": float(c / t - 1.0)}
        for k, t, c in zip(pv.TABLE_KS, pv.TABLE_V_SIM, costs, strict=True)
    ]


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """A fitted reading measured against Tables III-VII (plain Python values, JSON-ready)."""

    table_v: list  # {k, target, cost, relative_residual} per Table V spring
    k_opt: float  # grid optimum (refined), N/m
    cost_opt: float
    table_iii: list  # GDM from each of Table III's starts: {k_start, k_opt, cost, iterations}
    table_iv: dict
    table_vi_b0: dict  # deltas, paper, and the B0 shifts per mode and optimiser
    table_vii: dict  # {mode: {param: S}}, the paper's GDM from Table III's starts
    table_vii_grid: dict  # {mode: {param: S}}, the dense grid
    distances: dict


def _log_ratio(ours: float, paper: float) -> float:
    return abs(math.log(ours / paper))


def distances(v: list, iii: list, k_grid_opt: float, iv: dict, horizon: float, sens: dict) -> dict:
    """The distances of the module docstring, from the evaluation's pieces."""
    dist = {
        "table_v": float(np.sqrt(np.mean([p["relative_residual"] ** 2 for p in v]))),
        "table_iii": float(
            np.mean(
                [_log_ratio(r["k_opt"], k) for r, k in zip(iii, pv.TABLE_III_K_OPT, strict=True)]
            )
        ),
        "table_iii_grid": _log_ratio(k_grid_opt, K_OPT_PAPER),
        "table_iv": table_iv_distance(iv, horizon),
        "table_iv_delay": table_iv_distance(iv, horizon, ("delay_time_ms",)),
    }
    for method in METHODS:
        for mode in MODES:
            dist[f"table_vi_b0_{mode}_{method}"] = table_vi_distance(
                sens[method][mode]["b0_shifts"]
            )
            dist[f"table_vii_{mode}_{method}"] = table_vii_distance(sens[method][mode]["S"])
    mode = min(MODES, key=lambda m: dist[f"table_vii_{m}_gdm"])
    dist["table_vii"] = dist[f"table_vii_{mode}_gdm"]
    dist["table_vii_mode"] = mode
    dist["table_vi_b0"] = min(dist[f"table_vi_b0_{m}_gdm"] for m in MODES)
    return dist


def evaluate(
    scenario: Scenario, grid_n: int = GRID_N, n_fine: int = N_FINE, max_iter: int = MAX_ITER
) -> Evaluation:
    """Measure a (fitted) scenario against Tables III-VII; see the module docstring.

    `grid_n` log-spaced K in 10 ... 10000 N/m refined by `n_fine` points for the grid optima;
    `max_iter` GDM iterations per run.
    """
    batch, axes, shifts, labels = perturbed_batch(scenario)
    starts = jnp.asarray(pv.TABLE_III_STARTS)
    keys = start_keys(0, starts.shape[0])
    grids = k_grid(grid_n)[None, :] - shifts[:, None]
    out = _measure(scenario, batch, axes, grids, starts, keys, n_fine, max_iter)
    (grid_k, grid_c), (gdm_k, gdm_c, gdm_it), costs, angles = jax.tree.map(np.asarray, out)
    gdm_best = gdm_k[np.arange(gdm_k.shape[0]), np.argmin(gdm_c, axis=1)]  # best of the starts

    sens = {"grid": _sensitivities(grid_k, labels), "gdm": _sensitivities(gdm_best, labels)}
    iii = [
        {"k_start": float(k0), "k_opt": float(k), "cost": float(c), "iterations": int(n)}
        for k0, k, c, n in zip(pv.TABLE_III_STARTS, gdm_k[0], gdm_c[0], gdm_it[0], strict=True)
    ]
    iv = table_iv(scenario, angles)
    v = table_v(costs)
    vi = {"deltas": list(DELTAS), "paper": list(pv.TABLE_VI_K_SHIFTS_B0)}
    for method in METHODS:
        for m in MODES:
            vi[m if method == "grid" else f"{m}_gdm"] = sens[method][m]["b0_shifts"]
    return Evaluation(
        table_v=v,
        k_opt=float(grid_k[0]),
        cost_opt=float(grid_c[0]),
        table_iii=iii,
        table_iv=iv,
        table_vi_b0=vi,
        table_vii={m: sens["gdm"][m]["S"] for m in MODES},
        table_vii_grid={m: sens["grid"][m]["S"] for m in MODES},
        distances=distances(v, iii, float(grid_k[0]), iv, scenario.horizon, sens),
    )
