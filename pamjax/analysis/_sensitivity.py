"""Tables VI-VII: perturb one PAM coefficient at a time, re-find K*, average |dK*/dtheta| (eq 23).

All re-optimisations (the nominal one plus len(params) x len(deltas) perturbed ones, 25 for the
paper's table) run as one vmapped call over a batch of scenarios.

Two readings of "perturb the model" (`Scenario.with_mode`; docs/sensitivity.md):

- `matched`: the controller's model moves with the plant (design sensitivity: the controller is
  designed for the perturbed muscle);
- `mismatch`: the controller keeps the nominal model and only the plant moves (robustness to a
  muscle that differs from its model).

Re-finding K* by `method="grid"`: the cost at every K of a log grid (`_limits.GRID_POINTS`, 4001
points, 10 ... 10000 N/m), then a linear grid of `n_fine` points between the best point's
neighbours, so K* is resolved to about 1e-4 of itself instead of the coarse step (0.17 %). For
the K0 row the grid is laid in K0 + K (it moves by -dK0): K0 and the spring K enter eq 8 only
as their sum, so in matched mode K*(K0 + d) = K*(K0) - d holds on that grid to rounding, and the
row reads 1.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .. import _limits as limits
from .._defaults import SENSITIVITY_METHODS
from .._errors import InputError
from .._output import fields_of
from .._paper_values import TABLE_III_STARTS, TABLE_VI_DELTAS, TABLE_VI_K_SHIFTS_B0, TABLE_VII
from ..model._cost import is_penalty
from ..model._ranges import RANGES, clip_to_range, meaning
from ..model._scenario import EFFECT_FIELDS, MUSCLE_FIELDS, Scenario
from ..optimize._gdm import gdm_optimum, start_keys
from ..optimize._grid import k_grid, refined_optimum

#: The coefficients of Table VII, in its order.
PARAMS = tuple(TABLE_VII)
METHODS = SENSITIVITY_METHODS


@dataclasses.dataclass(frozen=True)
class SensitivityRow:
    """One coefficient: its perturbations, the shifts of K* they cause (N/m), and eq 23's S."""

    param: str
    deltas: tuple[float, ...]
    k_shifts: tuple[float, ...]
    sensitivity: float
    #: The perturbations applied, in the coefficient's unit: `deltas` (or their share of the
    #: nominal value), clipped where they would cross the coefficient's hard range.
    applied: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        lists = {n: list(getattr(self, n)) for n in ("deltas", "k_shifts", "applied")}
        return {**fields_of(self), **lists}


@dataclasses.dataclass(frozen=True)
class SensitivityResult:
    """Eq 23 for every coefficient: `rows` in the order asked, `k_opt` the nominal optimum."""

    mode: str
    method: str
    k_opt: float
    cost: float
    relative: bool
    rows: tuple[SensitivityRow, ...]
    #: What the range check did to the perturbations: one line per coefficient clipped at its
    #: hard range or taken outside its nominal one (`model._ranges`).
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The `pamjax sensitivity --json` object (docs/architecture.md), plus the paper's S."""
        data = fields_of(self, "mode", "method", "k_opt", "cost")
        data["relative_deltas"] = self.relative
        data["rows"] = [row.to_dict() for row in self.rows]
        data["notes"] = list(self.notes)
        data["paper"] = {"table_vii": TABLE_VII, "table_vi_b0_k_shifts": TABLE_VI_K_SHIFTS_B0}
        return data

    def text(self) -> str:
        """The table beside the paper's Table VII (and Table VI for B0)."""
        unit = "%" if self.relative else ""
        lines = [
            f"sensitivity ({self.mode} mode, {self.method}): nominal K* = {self.k_opt:.2f} N/m,"
            f" cost {self.cost:.4f} rad",
            f"{'param':>6} {'S (eq 23)':>10} {'paper':>8} {'diff':>9}   dK* (N/m) for d"
            f" = {', '.join(f'{d:+g}{unit}' for d in self.rows[0].deltas) if self.rows else ''}",
        ]
        for row in self.rows:
            paper = TABLE_VII.get(row.param)
            paper_text = f"{paper:8.3f} {row.sensitivity - paper:+9.3f}" if paper else " " * 18
            shifts = ", ".join(f"{s:+.1f}" for s in row.k_shifts)
            lines.append(f"{row.param:>6} {row.sensitivity:10.3f} {paper_text}   {shifts}")
            if row.param == "B0" and not self.relative and row.deltas == TABLE_VI_DELTAS:
                paper_b0 = ", ".join(f"{s:+.0f}" for s in TABLE_VI_K_SHIFTS_B0)
                lines.append(f"{'':>6} {'':>10} {'':>18}   paper Table VI: {paper_b0}")
        return "\n".join(lines)


def eq23(k_shifts: Sequence[float], deltas: Sequence[float]) -> float:
    """Eq 23's S: the mean of |dK*_m / d_m| over one coefficient's perturbations m."""
    return float(np.mean([abs(dk / d) for dk, d in zip(k_shifts, deltas, strict=True)]))


def grid_shift(param: str | None, delta: float) -> float:
    """How far the K grid of a perturbation is moved down: by `delta` for K0 (K0 and the spring
    K enter eq 8 only as K0 + K, so the grid is laid in K0 + K), 0 otherwise."""
    return delta if param == "K0" else 0.0


def _stack(scenarios: Sequence[Scenario]) -> Scenario:
    # On the host (NumPy): small jnp ops outside the batched call would each be a program to
    # trace and compile (or load from the CLI's compile cache) on every call.
    return jax.tree.map(lambda *xs: np.stack([np.asarray(x, float) for x in xs]), *scenarios)


@functools.partial(jax.jit, static_argnames="n_fine")
def _batched_grid(scenarios: Scenario, grids: jnp.ndarray, n_fine: int):
    return jax.vmap(refined_optimum, in_axes=(0, 0, None))(scenarios, grids, n_fine)


def sensitivity_table(
    scenario: Scenario,
    mode: str = "matched",
    method: str = "grid",
    deltas: Sequence[float] = TABLE_VI_DELTAS,
    params: Sequence[str] = PARAMS,
    *,
    relative: bool = False,
    ks: jnp.ndarray | None = None,
    n_fine: int = 101,
    shift_k0: bool = True,
    gdm_options: dict | None = None,
) -> SensitivityResult:
    """Eq 23 / Tables VI-VII: S = mean_m |dK*_m / d_m| for each coefficient in `params`.

    `deltas` are in each coefficient's unit (the paper's +20, +10, -10, -20), or in % of its
    nominal value with `relative=True`. `mode` is "matched" or "mismatch" (module docstring).
    `method="grid"` re-finds K* on `ks` (default `k_grid()`, N/m) refined by `n_fine`
    points; `method="gdm"` runs the paper's GDM + random walk from Table III's five starts and
    keeps the best (`gdm_options`: `starts`, `seed`, and `pamjax.optimize.gdm_optimum`'s
    keywords). All re-optimisations run in one batched call. S is in N/m per unit of the
    coefficient whichever way the deltas are given.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    params, deltas = tuple(params), tuple(float(d) for d in deltas)
    if not params or not deltas:
        raise InputError("need at least one parameter and one delta")
    allowed = {*MUSCLE_FIELDS, "m", "r", "FL", "M", "L", *EFFECT_FIELDS}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise InputError(
            f"cannot perturb {', '.join(unknown)} (PAM, joint or rig-effect fields only)"
        )
    if any(d == 0 for d in deltas):
        raise InputError("deltas must be non-zero (eq 23 divides by them)")
    base = scenario.with_mode(mode)
    # An effect not modelled (None) is modelled at 0 in the base, so every row stacks alike.
    base = dataclasses.replace(base, **{p: base.value(p) for p in params if p in EFFECT_FIELDS})
    ks = k_grid() if ks is None else jnp.asarray(ks, float)

    steps = []  # (param, absolute delta), in row-major order of the table
    notes = []
    for p in params:
        nominal = float(base.value(p))
        if relative and nominal == 0:
            raise InputError(f"{p} is 0: relative deltas would not move it")
        asked = [nominal * d / 100.0 if relative else d for d in deltas]
        applied, note = perturbations_in_range(base, p, asked)
        steps += [(p, d) for d in applied]
        notes += [note] if note else []
    scenarios = [base] + [base.perturb(p, d) for p, d in steps]
    if method == "grid":
        n_rollouts = len(scenarios) * (ks.shape[0] + n_fine)
        limits.check(limits.grid_work(n_rollouts, base.n_steps, "the sensitivity table"))
    else:
        options = gdm_options or {}
        n_runs = len(scenarios) * len(options.get("starts", TABLE_III_STARTS))
        limits.check(limits.gdm_work(n_runs, options.get("max_iter", 3000), base.n_steps))
    shifts = [0.0] + [grid_shift(p, d) if shift_k0 else 0.0 for p, d in steps]
    grids = np.stack([np.asarray(ks) - s for s in shifts])

    if method == "grid":
        k_opts, costs = _batched_grid(_stack(scenarios), grids, n_fine)
    else:
        k_opts, costs = _batched_gdm(_stack(scenarios), gdm_options or {})
    k_opts, costs = np.asarray(k_opts), np.asarray(costs)
    for (p, d), c in zip([("nominal", 0.0), *steps], costs, strict=True):
        if not np.isfinite(c) or is_penalty(c):
            what = "the nominal scenario" if p == "nominal" else f"{p} {d:+g}"
            raise InputError(
                f"{what}: no K of the grid has a stable rollout with K0 + K > 0 (no cost there)"
            )

    k0 = float(k_opts[0])
    rows = []
    for r, p in enumerate(params):
        block = slice(r * len(deltas), (r + 1) * len(deltas))
        absolute = [d for _, d in steps[block]]
        k_shift = [float(k - k0) for k in k_opts[1:][block]]
        s = eq23(k_shift, absolute)
        rows.append(SensitivityRow(p, deltas, tuple(k_shift), s, tuple(absolute)))
    cost = float(costs[0])
    return SensitivityResult(mode, method, k0, cost, relative, tuple(rows), tuple(notes))


def perturbations_in_range(
    base: Scenario, name: str, asked: list[float]
) -> tuple[list[float], str]:
    """The perturbations of `name` the table applies, and a note on what the range check did.

    Every perturbed scenario goes through the one range check (`Scenario.replace`, so
    `model._ranges`): a delta that would take the coefficient across a non-strict hard bound
    (B1 >= 0, say: the paper's Table VI takes B1 = 9 down by 20) is clipped to the bound, since
    eq 23 is a slope and any step inside the range measures it; one across a strict bound (F1 > 0,
    m > 0), or one the clip leaves at zero, is refused. A value outside the nominal range only
    (K1 < 0) is kept and noted."""
    nominal = float(getattr(base, name))
    applied, clipped, outside, why = [], [], [], ""
    for d in asked:
        try:
            moved = base.replace(**{name: nominal + d})
        except InputError as exc:
            bound = clip_to_range(name, nominal + d)
            if bound is None or bound == nominal:
                raise InputError(f"perturbing {name} by {d:+g}: {exc}") from None
            clipped.append(f"{d:+g}")
            why = why or f"{exc}".split(", got")[0]
            d = bound - nominal
            moved = base.replace(**{name: bound})
        applied.append(d)
        if name in RANGES and meaning(name, float(getattr(moved, name)), moved):
            outside.append(f"{nominal + d:g}")
    parts = []
    if clipped:
        parts.append(f"{name} {', '.join(clipped)} clipped to {name} = {nominal + d:g} ({why})")
    if outside:
        lo, hi = RANGES[name].nominal
        shown = ", ".join(outside)
        parts.append(f"{name} = {shown} is outside its nominal range [{lo:g}, {hi:g}] (kept)")
    return applied, "; ".join(parts)


def _batched_gdm(scenarios: Scenario, options: dict):
    """Re-find K* for every scenario by the paper's GDM + random walk, in one vmapped call.

    Each scenario runs from every start of `options["starts"]` (default Table III's five), with
    the same walk keys for every scenario (common random numbers: a shift of K* is not a change
    of walk), and keeps its best run. Other options go to `pamjax.optimize.gdm_optimum`.
    """
    options = dict(options)
    starts = jnp.asarray(options.pop("starts", TABLE_III_STARTS), float)
    keys = start_keys(int(options.pop("seed", 0)), starts.shape[0])
    try:
        frozen = tuple(sorted(options.items()))
        hash(frozen)
    except TypeError:
        raise InputError(f"GDM options must be plain values, got {options!r}") from None
    return _gdm_batch(scenarios, starts, keys, frozen)


@functools.partial(jax.jit, static_argnames="options")
def _gdm_batch(scenarios, starts, keys, options):
    def per_scenario(s):
        def per_start(k0, key):
            run = gdm_optimum(s, k0, key, **dict(options))
            return run.k_opt, run.cost

        ks, cs = jax.vmap(per_start)(starts, keys)
        i = jnp.argmin(cs)
        return ks[i], cs[i]

    return jax.vmap(per_scenario)(scenarios)
