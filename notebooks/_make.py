"""Write the example notebooks (without outputs) from the cell sources below.

    python notebooks/_make.py          # (re)write notebooks/*.ipynb
    python notebooks/_make.py --check  # exit 1 if a committed notebook differs from this script

Keeping the notebooks as code here makes their diffs readable; the .ipynb files are committed so
that they open directly in Jupyter. Each runs top to bottom in CI (tests/test_notebooks.py) in
seconds, so the searches in them use small grids; `pamjax reproduce` is where the full ones run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent


def md(text: str):
    return new_markdown_cell(text.strip())


def code(text: str):
    return new_code_cell(text.strip())


NB01 = [
    md("""
# 01 — The paper, reproduced

Zhou et al. (RA-L 2022) choose the spring of a PAM + spring antagonistic joint by minimising the
step-response error of eq 21 over the spring constant K. This notebook recomputes the paper's main
results with pamjax: the cost landscape and its optimum (Table III), the total errors of Table V,
the step responses of Fig 5 and the metrics of Table IV. `pamjax reproduce --out DIR` (or
`make reproduce`) does all of it, and more, in one go; here it is step by step.
"""),
    code("""
import tempfile
from pathlib import Path

import numpy as np
from IPython.display import Image, Markdown, display

import pamjax
from pamjax import paper_values as paper
from pamjax import plots
from pamjax.optimize import grid_search

scenario = pamjax.paper_scenario()
out = Path(tempfile.mkdtemp(prefix="pamjax-nb01-"))
print({name: scenario.to_dict()[name] for name in ("C1", "C2", "C3", "horizon", "xd", "u_max")})
"""),
    md("""
The `paper` preset reads Table II as printed (m = 15, r = 5, pressure in kPa). The SMC gains and
the horizon are not in the paper: they were fitted to Table V's simulation column by
`pamjax calibrate`, which records what it did:
"""),
    code("""
record = pamjax.calibration_record("paper")  # the preset's [meta] table
record
"""),
    md("""
## The cost landscape (eq 21) and its optimum

The cost is a sum over a few seconds of a sampled, saturated, sign-switching closed loop: it is
piecewise flat and rugged. In one dimension a dense grid, evaluated in one `vmap`ped call, is exact
up to its spacing.
"""),
    code("""
grid = grid_search(scenario, n=801)
print(f"grid optimum K* = {grid.k_opt:.1f} N/m, cost {grid.cost:.3f} rad "
      f"(paper: {paper.K_OPT_TEXT:g} N/m, {paper.TABLE_III_COST:g} rad)")
plots.plot_landscape(grid.ks, grid.costs, out / "landscape.png",
                     optimum=(grid.k_opt, grid.cost),
                     paper_points=(paper.TABLE_KS, paper.TABLE_V_SIM),
                     paper_optimum=(paper.K_OPT_TEXT, paper.TABLE_III_COST))
display(Image(filename=out / "landscape.png"))
"""),
    md("## Table V: total error at the paper's springs"),
    code("""
costs = pamjax.costs_at(paper.TABLE_KS, scenario)  # eq 21 at the five springs, one vmapped call
rows = ["| K (N/m) | paper (simulation) | pamjax | diff |", "|---|---|---|---|"]
for k, c, p in zip(paper.TABLE_KS, np.asarray(costs), paper.TABLE_V_SIM):
    rows.append(f"| {k:g} | {p:.3f} | {c:.3f} | {c - p:+.3f} |")
display(Markdown("\\n".join(rows)))
"""),
    md("## Fig 5 and Table IV: step responses"),
    code("""
sims = [pamjax.simulate(k, scenario) for k in paper.FIG5_KS]
plots.plot_step_responses([(f"K = {s.k:g} N/m", s.trajectory) for s in sims], scenario,
                          out / "fig5.png", title="Fig 5 (pamjax)")
display(Image(filename=out / "fig5.png"))
for s in sims:
    m = s.metrics
    settle = "never" if m["settling_time_s"] is None else f"{1000 * m['settling_time_s']:.0f} ms"
    print(f"K = {s.k:6g}: overshoot {m['overshoot_rad']:.3f} rad, delay "
          f"{1000 * m['delay_time_s']:.0f} ms, settling {settle}, "
          f"steady-state error {m['steady_state_error_rad']:.3f} rad")
"""),
    md("""
## The whole report

`pamjax.reproduce` writes REPORT.md, report.json and every figure. `quick=True` uses coarse grids,
few starts and few samples (seconds), so **its numbers are not the full run's**: the sensitivities
of Table VII and the readings' distances can differ several-fold (the table's header says
"quick"). `make reproduce` runs the full one, whose numbers the README quotes. The comparison
table is generated from the report's JSON:
"""),
    code("""
report = pamjax.reproduce(out / "report", quick=True, log=None)
print("sections:", {name: data["available"] for name, data in report["sections"].items()})
display(Markdown(pamjax.readme_table(report)))
"""),
]


NB03 = [
    md("""
# 03 — Sensitivity of the optimal spring, and a spring that tolerates a spread of muscles

Section V-D of the paper perturbs one PAM coefficient at a time by +20, +10, -10, -20, re-finds
the optimal K and averages |dK*/dtheta| (eq 23, Tables VI-VII). The paper does not say whether the
controller's model moves with the perturbed muscle, so pamjax offers both readings:

- `matched`: the controller is designed for the perturbed muscle (design sensitivity);
- `mismatch`: the controller keeps the nominal model (robustness to a muscle unlike its model).

Then: the local sensitivity by the implicit function theorem, a Monte Carlo tolerance sweep, and a
*robust* spring that minimises the expected cost over that spread. Grids are small here so the
notebook runs in seconds; `pamjax sensitivity` and `pamjax reproduce` use the dense ones.
"""),
    code("""
import tempfile
from pathlib import Path

from IPython.display import Image, display

import pamjax
from pamjax import paper_values as paper
from pamjax import plots
from pamjax.optimize import k_grid

scenario = pamjax.paper_scenario()
ks = k_grid(801)  # log-spaced 10 ... 10000 N/m; every re-optimisation is refined between points
out = Path(tempfile.mkdtemp(prefix="pamjax-nb03-"))
"""),
    md("## Tables VI-VII, both modes (24 re-optimisations per mode, one batched call each)"),
    code("""
tables = {mode: pamjax.sensitivity_table(scenario, mode=mode, method="grid", ks=ks)
          for mode in ("matched", "mismatch")}
for result in tables.values():
    print(result.text(), end="\\n\\n")
"""),
    code("""
params = list(paper.TABLE_VII)
ours = {mode: [{r.param: r.sensitivity for r in result.rows}[p] for p in params]
        for mode, result in tables.items()}
plots.plot_sensitivity(params, [paper.TABLE_VII[p] for p in params], ours, out / "sensitivity.png")
display(Image(filename=out / "sensitivity.png"))
"""),
    md("""
K0 and the spring K enter eq 8 only as their sum, so in matched mode K*(K0 + d) = K*(K0) - d
exactly: S(K0) = 1, a check of the machinery rather than of the muscle. The other rows depend on
the rugged landscape: a perturbation can move K* to another local minimum, which is why finite
perturbations and the local derivative below can disagree.

## Local sensitivity by the implicit function theorem

At a minimum, df/dK = 0; differentiating that identity gives dK*/dtheta = -f_Ktheta / f_KK, all
coefficients at once from autodiff, on the smoothed cost (eps > 0) whose minimum is polished by
Newton's method first.
"""),
    code("""
k_star = tables["matched"].k_opt
local = pamjax.implicit_sensitivity(scenario, k_star, mode="matched")
print(f"smoothed minimum K* = {local.k_opt:.1f} N/m (exact-cost grid: {k_star:.1f} N/m), "
      f"curvature {local.curvature:.3g}")
finite = {row.param: row.sensitivity for row in tables["matched"].rows}
for p, d in local.dk_dtheta.items():
    print(f"{p}: dK*/dtheta = {d:+.4f}   |.| = {abs(d):.4f}   eq 23 (finite, exact cost) = "
          f"{finite[p]:.4f}")
"""),
    md("""
## Monte Carlo: the same spring on a batch of muscles

Every coefficient of Table VII uniform within +-10 % of nominal (`pamjax.sweep`'s default spec),
the controller keeping the nominal model (`mismatch`): the cost at the nominal K*, and each
sample's own optimum.
"""),
    code("""
sweep = pamjax.sweep(scenario, 256, seed=0, k=k_star, optimum=True, grid_points=101)
print(sweep.text())
display(Image(filename=plots.plot_sweep(sweep, out / "sweep.png")))
"""),
    md("## A robust spring: minimise the expected cost over the spread"),
    code("""
robust = pamjax.robust_optimum(scenario, 128, seed=0, grid_points=61, n_fine=11)
print(robust.text())
display(Image(filename=plots.plot_robust(robust, out / "robust.png")))
"""),
    md("""
## What the controller's model decides (the designer's lesson)

Table VII is measured *through the controller*. With eq 14's full model (the `paper` preset,
matched mode) the controller cancels K1, B1 and F1, so the optimal spring does not depend on
them at all. The model readings of `pamjax.readings` change what the controller knows; each is
fitted to Table V and can be used as any scenario. Here: the full model, a g(x) without K1, and
a g(x) without B1 with the plant integrated in 10 steps per sample (docs/readings.md).
"""),
    code("""
import pamjax.readings

names = ("paper", "omit_K1", "omit_B1_sub10")
by_reading = {}
for name in names:
    s = pamjax.readings.reading_scenario(name)
    result = pamjax.sensitivity_table(s, mode="matched", method="grid", ks=k_grid(401), n_fine=21)
    by_reading[name] = {row.param: row.sensitivity for row in result.rows}
    print(f"{name:>14}: K* = {result.k_opt:6.1f} N/m   "
          + "  ".join(f"{p} {v:7.3f}" for p, v in by_reading[name].items()))

# S floored at 1e-3 so that a coefficient the controller cancels (S = 0) still shows on the log axis
floored = {name: [max(by_reading[name][p], 1e-3) for p in params] for name in names}
plots.plot_sensitivity(params, [paper.TABLE_VII[p] for p in params], floored,
                       out / "readings_sensitivity.png")
display(Image(filename=out / "readings_sensitivity.png"))
"""),
    md("""
Whatever the controller does not cancel, the optimal spring follows: leave B1 out of g and
S(B1) becomes the largest, as in the paper's Table VII. So identify carefully the coefficients
your controller does *not* cancel; with an exact model-based controller, the spring depends only
on the passive terms K0, B0 and F0.
"""),
]


NB02 = [
    md("""
# 02 — Autodiff against the paper's finite differences

The paper differentiates its cost (eq 21) by central finite differences (eq 22) and descends
with momentum. pamjax's rollout is a `jax.lax.scan`, so the same cost has exact derivatives by
forward (`jax.jvp`) and reverse (`jax.grad`) mode. They agree wherever the cost is smooth; they
legitimately differ where an *event* (the sign of Delta flipping, the valve saturating, eq 20
switching branch) lies inside the FDM stencil, and on plateaus. This notebook shows both, and
what the smoothing option changes.
"""),
    code("""
%matplotlib inline
import functools
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from IPython.display import Image, display

import pamjax
from pamjax import plots
from pamjax.optimize import gdm_multistart

scenario = pamjax.paper_scenario()
out = Path(tempfile.mkdtemp(prefix="pamjax-nb02-"))
k = 300.0
"""),
    md("## One K, three derivatives"),
    code("""
cost = lambda kk: pamjax.total_cost(kk, scenario)
reverse = jax.grad(cost)(k)
forward = jax.jvp(cost, (k,), (1.0,))[1]
print(f"f({k:g}) = {float(cost(k)):.6f} rad")
print(f"grad   : {float(reverse):+.10e} rad per N/m")
print(f"jvp    : {float(forward):+.10e}")
for dk in (1e2, 1e1, 1.0, 1e-2, 1e-4, 1e-6, 1e-8):
    fdm = (cost(k + dk / 2) - cost(k - dk / 2)) / dk  # eq 22
    print(f"FDM dK = {dk:7.0e}: {float(fdm):+.10e}")
"""),
    md("""
A wide stencil averages over many kinks (the paper's "dK close to zero" matters); a very narrow
one drowns in round-off. In between, FDM meets autodiff on a smooth piece.

The same reverse pass gives the derivative with respect to every numeric field of the scenario,
because the `Scenario` is a pytree:
"""),
    code("""
grads = jax.grad(pamjax.total_cost, argnums=1)(k, scenario)
for name in ("K0", "K1", "B0", "B1", "F0", "F1", "C1", "C2", "C3"):
    print(f"d f / d {name:<3} = {float(getattr(grads, name)):+.6e}")
"""),
    md("## Over the whole range: `pamjax.grad_check` (what `pamjax grad-check` prints)"),
    code("""
check = pamjax.grad_check(scenario, n=41)
print({key: value for key, value in check.summary.items() if not isinstance(value, str)})
for p in check.points:
    if p["kink"]:
        print(f"flagged K = {p['k']:8.1f}: autodiff {p['autodiff']:+.3e}, FDM {p['fdm']:+.3e},"
              f" events {p['events']}")
plots.plot_grad_check(check.k, check.autodiff, check.fdm, check.kink, out / "grad_check.png")
display(Image(filename=out / "grad_check.png"))
"""),
    md("""
## Smoothing

`smoothing = eps > 0` replaces sgn by tanh(./eps), the valve clip by a softplus-rounded clip and
eq 20's branch by a smooth one. As eps -> 0 the smoothed cost approaches the exact one; for any
eps > 0 the cost is differentiable everywhere, and its autodiff gradient agrees with its own FDM
wherever the FDM step resolves the smoothed features (the median relative difference below).
"""),
    code("""
ks = jnp.geomspace(10.0, 10000.0, 201)
exact = jax.vmap(pamjax.total_cost, in_axes=(0, None))(ks, scenario)


@functools.partial(jax.jit, static_argnames="eps")
def smoothed(eps):
    # The smoothed landscape, and its autodiff and eq 22 gradients at every 10th K.
    f = jax.vmap(lambda kk: pamjax.total_cost(kk, scenario.replace(smoothing=eps)))
    kg = ks[::10]
    h = 1e-6 * kg
    auto = jax.vmap(jax.grad(lambda kk: f(kk[None])[0]))(kg)
    return f(ks), auto, (f(kg + h / 2) - f(kg - h / 2)) / h


for eps in (0.1, 0.01, 0.001):
    costs, auto, fdm = smoothed(eps)
    rel = jnp.abs(auto - fdm) / jnp.maximum(jnp.maximum(jnp.abs(auto), jnp.abs(fdm)), 1e-300)
    gap = float(jnp.max(jnp.abs(costs - exact)))
    print(f"eps = {eps:<6g} max |smoothed - exact| = {gap:.4f} rad; autodiff vs FDM at"
          f" {auto.size} K: median rel. diff {float(jnp.median(rel)):.1e}")
    for kk, a, d in zip(ks[::10], auto, fdm):
        if abs(a - d) > 1e-3 * max(abs(a), abs(d)):
            print(f"    differs at K = {float(kk):7.1f}: autodiff {float(a):+.3e},"
                  f" FDM {float(d):+.3e}")
"""),
    md("""
Where the two still differ on the smoothed cost, either both are ~0 (a plateau, where a relative
difference means nothing), or the smoothed cost has a near-jump that a width-eps smoothing does not
resolve: there the FDM value keeps growing as its step shrinks, so no finite step measures the
slope, while autodiff returns the (huge) slope of the smooth function. Smaller eps approaches the
exact cost but brings more such features; a larger eps is smoother but moves the landscape.
"""),
    md("""
## What it means for the optimiser

Autodiff on the exact cost sees only the slope of the current piece: on a plateau it is zero and
the descent stalls there, so the random walk has to do the work; an FDM stencil that straddles a
step sees its secant instead. With pamjax's small relative FDM step (1e-6 K) the two agree almost
everywhere, so the paper's GDM (`grad="fdm"`) and its autodiff variant take nearly the same path:
"""),
    code("""
starts = [10.0, 100.0, 2000.0, 5000.0, 10000.0]
runs = {grad: gdm_multistart(scenario, starts, grad=grad, seed=0) for grad in ("fdm", "autodiff")}
for grad, run in runs.items():
    print(f"{grad:>8}: K* = {np.round(run.k_opt, 2)}, cost = {np.round(run.cost, 4)}, "
          f"iterations = {run.iterations}")
print("largest |K*_fdm - K*_autodiff| =",
      float(np.max(np.abs(runs["fdm"].k_opt - runs["autodiff"].k_opt))), "N/m")
"""),
]


NB04 = [
    md("""
# 04 — Validating the spring on the rig (here: the emulator)

`python -m pamjax.validate --port PORT --spring-k K --out DIR` runs step responses on a rig that
speaks pamjax's protocol (`hardware/PROTOCOL.md`), logs every sample to `DIR/rig.csv`, simulates
the same scenario, and writes `validate.json`, `report.md` and `rig_vs_sim.png` (rig and
simulation side by side, Table IV-V and Fig 6 style).

Without a rig, `python -m pamjax.hardware.emulator` stands in for one on a pseudo-terminal: it
prints `PORT <path>` and serves the protocol with the plant model and, optionally, what real rigs
add (valve lag and dead time, dead zone, sensor noise, friction; `--rig paper-rig` is fitted to
the paper's prototype column). On your rig, replace the port by e.g. `/dev/ttyUSB0`.
"""),
    code("""
import subprocess
import sys
import tempfile
from pathlib import Path

from IPython.display import Image, Markdown, display

from pamjax import validate

out = Path(tempfile.mkdtemp(prefix="pamjax-nb04-"))
# Twice real time, and a watchdog that tolerates a busy notebook host (the firmware's is 3 periods).
EMULATOR_SPEED = ["--time-scale", "2", "--watchdog-periods", "40"]


def run_on_emulator(name, emulator_flags, validate_flags):
    \"\"\"Start an emulator, validate against it, stop it; returns validate's exit code.\"\"\"
    cmd = [sys.executable, "-m", "pamjax.hardware.emulator", *EMULATOR_SPEED, *emulator_flags]
    emulator = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        first = emulator.stdout.readline().split()
        assert first[:1] == ["PORT"], first
        return validate.main(["--port", first[1], "--out", str(out / name), *validate_flags])
    finally:
        emulator.terminate()
        emulator.wait(timeout=10)
        emulator.stdout.close()
"""),
    md("""
`--time-scale 2` runs the emulator twice as fast as real time (its clock still counts 35 ms
periods). A real rig's watchdog faults and vents when the host misses three periods; a notebook
kernel on a busy machine can pause longer than that, hence `--watchdog-periods 40` here.

## An ideal rig: the rig reproduces the simulation
"""),
    code("""
rc = run_on_emulator("ideal", ["--rig", "ideal"], ["--spring-k", "300"])
print("exit code", rc)
display(Markdown((out / "ideal" / "report.md").read_text()))
display(Image(filename=out / "ideal" / "rig_vs_sim.png"))
"""),
    md("## A rig with the paper prototype's non-idealities"),
    code("""
rc = run_on_emulator("paper-rig", ["--rig", "paper-rig"], ["--spring-k", "300"])
print("exit code", rc)
display(Markdown((out / "paper-rig" / "report.md").read_text()))
display(Image(filename=out / "paper-rig" / "rig_vs_sim.png"))
"""),
    md("""
Every sample is in `rig.csv` as it arrived (flushed per row), so a run that faults or loses the
link keeps its data; `validate` then vents the valve and exits with code 1.
"""),
    code("""
print((out / "paper-rig" / "rig.csv").read_text().splitlines()[:4])
"""),
]


NOTEBOOKS = {
    "01_reproduce_paper": NB01,
    "02_autodiff_vs_fdm": NB02,
    "03_sensitivity_and_robust_design": NB03,
    "04_rig_validation": NB04,
}


def build(cells) -> nbformat.NotebookNode:
    nb = new_notebook(cells=cells)
    kernel = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["kernelspec"] = kernel
    nb.metadata["language_info"] = {"name": "python"}
    # Stable ids so that regenerating an unchanged notebook changes nothing.
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i:02d}"
    return nb


def render(cells) -> str:
    return nbformat.writes(build(cells)) + "\n"


def main(argv: list[str]) -> int:
    check = "--check" in argv
    stale = []
    for name, cells in NOTEBOOKS.items():
        path = HERE / f"{name}.ipynb"
        text = render(cells)
        if check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
    if stale:
        print(f"out of date (run python notebooks/_make.py): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
