"""pamjax's figures: step responses, landscapes, optimiser runs, gradients, sensitivity, sweeps.

    from pamjax import plots
    plots.plot_step_responses([("K = 300 N/m", pamjax.simulate(300.0, s).trajectory)], s, "r.png")

Every function draws one figure from plain numbers (a `Scenario` only for the target and the
pressure unit, a result for `plot_sweep` and `plot_robust`), writes it to `path` as a PNG at
120 dpi with labelled axes and units, and returns the path. The figures are
`matplotlib.figure.Figure` objects built directly, never through pyplot: importing or calling
this module does not touch the caller's backend (a notebook keeps its inline plots), leaves no
open figures behind, and works headless. `import pamjax` does not import this module (nor
matplotlib); the report, the CLI's `--plot` options and the notebooks do.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ._output import write_whole
from .model._scenario import Scenario

if TYPE_CHECKING:
    from .analysis._robust import RobustResult
    from .analysis._sweep import SweepResult

DPI = 120
#: Costs at or above this are eq 21's K <= 0 penalty (10e10 + |K|), not a step-response error.
PENALTY_FLOOR = 1e10


def pressure_unit(scenario: Scenario) -> str:
    """The unit of u in the scenario's reading: kPa (`paper`) or MPa (`si`)."""
    return "kPa" if scenario.units == "paper" else "MPa"


#: One colour per optimiser run, the same in every panel of a figure; C0 (pamjax's landscape) and
#: C3 (the paper) are left out.
RUN_COLORS = ("C1", "C2", "C4", "C5", "C6", "C7", "C8", "C9")


def run_color(i: int) -> str:
    """The colour of run `i` (of a multi-start search, or of a rig run) in every panel."""
    return RUN_COLORS[i % len(RUN_COLORS)]


def _subplots(nrows: int, ncols: int, figsize, **kw):
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kw)


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_whole(path, lambda tmp: fig.savefig(tmp, dpi=DPI))


def _draw_response(ax_angle, ax_u, curves, scenario: Scenario, targets=None) -> None:
    for label, tr, *style in curves:
        kw = style[0] if style else {}
        ax_angle.plot(tr.t, tr.angle, label=label, **kw)
        ax_u.step(tr.t, tr.pressure, where="post", lw=1, alpha=0.8, **kw)
    for i, xd in enumerate([float(scenario.xd)] if targets is None else targets):
        ax_angle.axhline(xd, color="k", ls="--", lw=1, label=None if i else "target")
    ax_angle.set_ylabel("angle (rad)")
    ax_angle.grid(alpha=0.3)
    u_max, unit = float(scenario.u_max), pressure_unit(scenario)
    top = max((float(np.max(np.asarray(c[1].pressure), initial=0.0)) for c in curves), default=0)
    if top >= 0.25 * u_max:  # else the valve limit would squash the traces to the bottom
        ax_u.axhline(u_max, color="grey", ls=":", lw=1)
    else:
        ax_u.set_ylim(0, 1.1 * top if top > 0 else 1.0)
        ax_u.text(0.99, 0.95, f"valve limit u_max = {u_max:g} {unit}: off scale", ha="right",
                  va="top", fontsize=7, color="grey", transform=ax_u.transAxes)  # fmt: skip
    ax_u.set_ylabel(f"pressure ({unit})")
    ax_u.set_xlabel("time (s)")
    ax_u.set_xlim(0, max(float(np.max(c[1].t, initial=0.0)) for c in curves) or 1.0)
    ax_u.grid(alpha=0.3)


def plot_step_responses(curves, scenario: Scenario, path, title: str = "", targets=None) -> Path:
    """Angle and pressure against time; `curves` is [(label, Trajectory)] (Fig 5 style), e.g.
    `[(f"K = {sim.k:g} N/m", sim.trajectory) for sim in sims]` from `pamjax.simulate`.

    A curve may carry a third item, line style keywords (`{"color": "C1", "ls": "--"}`), and
    anything with `t`, `angle` and `pressure` arrays draws as a trajectory (a rig run's log, for
    a rig-vs-simulation overlay); a label of None keeps a curve out of the legend. `targets`
    draws several targets (default: the scenario's xd).
    """
    fig, (ax_angle, ax_u) = _subplots(2, 1, (7, 6), sharex=True)
    _draw_response(ax_angle, ax_u, curves, scenario, targets)
    ax_angle.legend(loc="lower right", fontsize=8)
    if title:
        ax_angle.set_title(title)
    return _save(fig, path)


def plot_panels(panels, path) -> Path:
    """One column per experiment; `panels` is [(title, scenario, [(label, Trajectory)])]."""
    n = len(panels)
    fig, axes = _subplots(2, n, (4.2 * n, 6), sharex="col", squeeze=False)
    for j, (title, scenario, curves) in enumerate(panels):
        _draw_response(axes[0, j], axes[1, j], curves, scenario)
        axes[0, j].set_title(title, fontsize=10)
    axes[0, 0].legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def _draw_landscape(ax, ks, costs, optimum=None, paper_points=None, paper_optimum=None, paths=()):
    ax.plot(ks, costs, lw=1, color="C0", label="pamjax, eq 21 on the grid", zorder=3)
    if optimum is not None:
        label = f"grid optimum K = {optimum[0]:.0f} N/m"
        ax.plot(*optimum, "o", color="C0", ms=7, label=label, zorder=4)
    if paper_points is not None:
        label = "paper, Table V (simulation)"
        ax.plot(*paper_points, "s", color="C3", mfc="none", label=label, zorder=4)
    if paper_optimum is not None:
        label = "paper optimum (Table III)"
        ax.plot(*paper_optimum, "*", color="C3", ms=12, label=label, zorder=4)
    for i, (label, path_k, path_c) in enumerate(paths):
        path_k, path_c = _feasible(path_k, path_c)
        color = run_color(i)
        ax.plot(path_k, path_c, ".", ms=3, alpha=0.5, color=color, label=label)
        if path_c.size:
            best = int(np.argmin(path_c))
            ax.plot(path_k[best], path_c[best], "o", mfc="none", mec=color, ms=10)
    costs = np.asarray(costs, dtype=float)
    span = float(np.max(costs) - np.min(costs)) or 1.0
    ax.set_ylim(float(np.min(costs)) - 0.05 * span, float(np.max(costs)) + 0.05 * span)
    ax.set_xlim(float(np.min(ks)), float(np.max(ks)))
    ax.set_xscale("log")
    ax.set_xlabel("spring constant K (N/m)")
    ax.set_ylabel("total error f(K) (rad)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)


def _feasible(ks, costs):
    """The evaluated points of a run: NaN padding dropped, and the steps to K <= 0 (eq 21's
    penalty, 10e10 + |K|), which would flatten every other point of the axes."""
    ks, costs = np.asarray(ks, dtype=float), np.asarray(costs, dtype=float)
    ok = np.isfinite(ks) & np.isfinite(costs) & (costs < PENALTY_FLOOR)
    return ks[ok], costs[ok]


def plot_landscape(
    ks,
    costs,
    path,
    optimum: tuple[float, float] | None = None,
    paper_points: tuple[Sequence[float], Sequence[float]] | None = None,
    paper_optimum: tuple[float, float] | None = None,
    paths: Sequence[tuple[str, Sequence[float], Sequence[float]]] = (),
) -> Path:
    """Eq 21 against K (log axis), the grid optimum, the paper's Table V points and any runs.

    `paths` are [(label, ks, costs)], drawn as the points each run evaluated (not joined: random
    walks jump), each run's best circled.
    """
    fig, ax = _subplots(1, 1, (7, 4.5))
    _draw_landscape(ax, ks, costs, optimum, paper_points, paper_optimum, paths)
    ax.set_title("Cost landscape, eq 21")
    return _save(fig, path)


def plot_landscapes(curves, path, title: str = "", y_max: float | None = None) -> Path:
    """Several landscapes on one log-K axis; `curves` is [(label, ks, costs)].

    With `y_max`, costs above it (e.g. diverged rollouts) are drawn at `y_max` as crosses.
    """
    fig, ax = _subplots(1, 1, (7, 4.5))
    for i, (label, ks, costs) in enumerate(curves):
        ks, costs = np.asarray(ks), np.asarray(costs)
        if y_max is None:
            ax.plot(ks, costs, lw=1.2, color=f"C{i}", label=label)
            continue
        high = costs > y_max
        ax.plot(ks, np.where(high, np.nan, costs), lw=1.2, color=f"C{i}", label=label)
        if high.any():
            ax.plot(
                ks[high],
                np.full(high.sum(), y_max),
                "x",
                ms=3,
                color=f"C{i}",
                label=f"{label}: cost > {y_max:g} rad (off scale)",
            )
    ax.set_xscale("log")
    ax.set_xlabel("spring constant K (N/m)")
    ax.set_ylabel("total error f(K) (rad)")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, path)


def _draw_convergence(ax_k, ax_c, runs, paper_k=None, emphasis=None) -> None:
    top = 0.0
    for i, (label, ks, costs) in enumerate(runs):
        ks, costs = np.asarray(ks, dtype=float), np.asarray(costs, dtype=float)
        used = np.isfinite(ks)  # histories are NaN after a run's last iteration
        ks, costs = ks[used], costs[used]
        it = np.arange(len(ks))
        bad = costs >= PENALTY_FLOOR
        lw = 2.2 if i == emphasis else 1.0
        kw = {"lw": lw, "color": run_color(i), "zorder": 3 if i == emphasis else 2}
        ax_k.plot(it, np.where(bad, np.nan, ks), label=label, **kw)
        ax_c.plot(it, np.where(bad, np.nan, costs), **kw)
        top = max(top, float(np.max(costs[~bad], initial=0.0)))
        for j in it[bad]:
            ax_c.axvline(j, color="grey", lw=0.5, alpha=0.5)
    if paper_k is not None:
        ax_k.axhline(paper_k, color="C3", ls="--", lw=1, label=f"paper optimum {paper_k:g} N/m")
    ax_k.set_yscale("log")
    ax_k.set_ylabel("spring constant K (N/m)")
    ax_k.grid(alpha=0.3, which="both")
    ax_k.legend(fontsize=8)
    ax_c.set_ylim(0, 1.05 * top if top > 0 else 1.0)
    ax_c.set_ylabel("total error f(K) (rad)")
    ax_c.set_xlabel("iteration (grey lines: a walk stepped to K <= 0, eq 21 penalty)")
    ax_c.grid(alpha=0.3)


def plot_convergence(
    runs, path, paper_k: float | None = None, title: str = "", emphasis: int | None = None
) -> Path:
    """Fig 4: K and f(K) against the iteration; `runs` is [(label, ks, costs)] (NaN-padded
    histories, as `pamjax.optimize.GdmResult` holds them, are cut at the last iteration), run
    `emphasis` drawn thicker (the start the paper's figure shows).

    Iterations where a random walk stepped to K <= 0 (eq 21's penalty) are marked, not drawn to
    scale: they would flatten every other point of the axes.
    """
    fig, (ax_k, ax_c) = _subplots(2, 1, (7, 6), sharex=True)
    _draw_convergence(ax_k, ax_c, runs, paper_k, emphasis)
    if title:
        ax_k.set_title(title)
    return _save(fig, path)


def plot_optimization(runs, landscape, path, title: str = "") -> Path:
    """Fig 4 beside the landscape: K and f(K) against the iteration for each run (left), and
    eq 21 over K with every point each run evaluated and its best circled (right).

    `runs` is [(label, ks, costs)] as for `plot_convergence`; `landscape` is `(ks, costs)` of a
    dense grid. A grid-only search passes no runs: then the landscape alone is drawn.
    """
    ks, costs = (np.asarray(a, dtype=float) for a in landscape)
    if not runs:
        fig, ax_l = _subplots(1, 1, (7, 4.5))
        ok = np.isfinite(costs)
        i = int(np.argmin(np.where(ok, costs, np.inf)))
        _draw_landscape(ax_l, ks[ok], costs[ok], optimum=(ks[i], costs[i]))
        ax_l.set_title(title or "landscape, eq 21")
        return _save(fig, path)
    fig = Figure(figsize=(12, 6), layout="constrained")
    grid = fig.add_gridspec(2, 2)
    ax_k, ax_l = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[:, 1])
    ax_c = fig.add_subplot(grid[1, 0], sharex=ax_k)
    _draw_convergence(ax_k, ax_c, runs)
    i = int(np.argmin(costs))
    _draw_landscape(ax_l, ks, costs, optimum=(ks[i], costs[i]), paths=runs)
    ax_k.set_title("convergence (Fig 4 style)")
    ax_l.set_title("landscape: every point evaluated; o = each run's best")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_grad_check(ks, autodiff, fdm, flagged, path) -> Path:
    """Autodiff against the FDM of eq 22 over K, and their relative difference; kinks marked."""
    ks, autodiff, fdm = (np.asarray(a, dtype=float) for a in (ks, autodiff, fdm))
    flagged = np.asarray(flagged, dtype=bool)
    fig, (ax_g, ax_r) = _subplots(2, 1, (7, 6), sharex=True)
    ax_g.plot(ks, fdm, "s", mfc="none", ms=5, color="C1", label="FDM, eq 22")
    ax_g.plot(ks, autodiff, ".", ms=4, color="C0", label="autodiff")
    ax_g.set_yscale("symlog", linthresh=1e-4)
    ax_g.set_ylabel("df/dK (rad m/N)")
    ax_g.legend(fontsize=8)
    ax_g.grid(alpha=0.3, which="both")
    scale = np.maximum(np.maximum(np.abs(autodiff), np.abs(fdm)), 1e-300)
    rel = np.abs(autodiff - fdm) / scale
    rel = np.maximum(rel, 1e-17)  # exact agreement drawn at the floor of the log axis
    ax_r.plot(ks[~flagged], rel[~flagged], ".", color="C0", label="smooth points")
    ax_r.plot(ks[flagged], rel[flagged], "x", color="C3", label="flagged (kink or plateau)")
    ax_r.set_yscale("log")
    ax_r.set_xscale("log")
    ax_r.set_xlabel("spring constant K (N/m)")
    ax_r.set_ylabel("relative difference (-)")
    ax_r.legend(fontsize=8)
    ax_r.grid(alpha=0.3, which="both")
    ax_g.set_title("Autodiff vs finite differences")
    return _save(fig, path)


def plot_sensitivity(params, paper, modes: dict[str, Sequence[float | None]], path) -> Path:
    """Table VII as bars: the paper's S beside each pamjax mode (N/m per unit of the parameter)."""
    fig, ax = _subplots(1, 1, (9, 4))
    n = 1 + len(modes)
    width = 0.8 / n
    x = np.arange(len(params))
    ax.bar(x, paper, width, label="paper, Table VII", color="C3")
    values = {
        m: np.array([np.nan if v is None else v for v in vs], float) for m, vs in modes.items()
    }
    shown = np.concatenate([np.asarray(paper, float), *values.values()])
    positive = shown[np.isfinite(shown) & (shown > 0)]
    floor = float(np.min(positive)) / 10 if positive.size else 1e-3
    zero_label = "S = 0 (K* does not move; drawn at the axis floor)"
    for i, (mode, vals) in enumerate(values.items(), start=1):
        color = f"C{i - 1}"
        ax.bar(x + i * width, np.where(vals > 0, vals, np.nan), width, color=color,
               label=f"pamjax, {mode}")  # fmt: skip
        zero = vals == 0
        if zero.any():
            ax.plot(x[zero] + i * width, np.full(zero.sum(), floor), "v", color=color, ms=8,
                    mec="k", label=zero_label)  # fmt: skip
            zero_label = None
    ax.set_xticks(x + 0.4 - width / 2, params)
    ax.set_yscale("log")
    ax.set_ylim(bottom=floor / 2)
    ax.set_ylabel("sensitivity S (N/m per unit)")
    ax.set_xlabel("PAM coefficient")
    ax.set_title("Table VII: sensitivity of the optimal K")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1))  # clear of the bars
    return _save(fig, path)


def _hist(ax, stats: dict, values, xlabel: str, log: bool, marker: float | None = None) -> None:
    if values is not None and np.isfinite(values).all():
        # Kept samples: bins over their own range (log-spaced for K*, which spans decades).
        lo, hi = float(np.min(values)), float(np.max(values))
        if log and lo > 0 and hi > lo:
            bins = np.geomspace(lo, hi, 51)
            ax.set_xscale("log")
        else:
            bins = 50
        ax.hist(values, bins=bins, alpha=0.6)
    else:
        # Streaming statistics only: the fixed-range bins, cut to the values seen.
        h = stats["histogram"]
        if h["edges"]:
            ax.stairs(np.asarray(h["counts"]), np.asarray(h["edges"]), fill=True, alpha=0.6)
            ax.set_xlim(stats["min"], stats["max"])
    ax.axvline(stats["mean"], color="k", ls="--", lw=1, label="mean")
    if marker is not None:
        ax.axvline(marker, color="C3", ls=":", lw=1.5, label="K used")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("samples")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)


def plot_sweep(result: SweepResult, path) -> Path:
    """The histograms of a `pamjax.sweep`: the cost at K and, when re-found, each sample's K*
    (from the kept samples, else from the streaming fixed-range bins)."""
    panels = 2 if result.k_opt is not None else 1
    fig, axes = _subplots(1, panels, (5 * panels, 4), squeeze=False)
    axes = axes[0]
    _hist(axes[0], result.cost, result.costs, f"cost at K = {result.k:.4g} N/m (rad)", log=False)
    if result.k_opt is not None:
        label = "optimal K per sample (N/m)"
        _hist(axes[1], result.k_opt, result.k_opts, label, log=True, marker=result.k)
    fig.suptitle(f"{result.samples} samples, seed {result.seed}, {result.mode} mode")
    return _save(fig, path)


def plot_robust(result: RobustResult, path) -> Path:
    """A `pamjax.robust_optimum`: its objective J(K) (mean or quantile of eq 21 over the samples)
    against K, with the nominal K* and the robust K marked."""
    fig, ax = _subplots(1, 1, (7, 4.5))
    label = f"{result.objective_name} of eq 21 over {result.samples} samples"
    ax.plot(result.ks, result.objectives, ".-", ms=3, lw=1, label=label)
    ax.axvline(
        result.k_nominal, color="C3", ls="--", label=f"nominal K* {result.k_nominal:.0f} N/m"
    )
    ax.axvline(result.k_robust, color="C2", label=f"robust K {result.k_robust:.0f} N/m")
    ax.set_xscale("log")
    ax.set_xlabel("spring constant K (N/m)")
    ax.set_ylabel(f"{result.objective_name} total error (rad)")
    ax.set_title(f"Robust design ({result.mode} mode, seed {result.seed})")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, path)
