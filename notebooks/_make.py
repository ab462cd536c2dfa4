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

import jax
import jax.numpy as jnp
import numpy as np
from IPython.display import Image, Markdown, display

import pamjax
from pamjax import _paper_values as paper
from pamjax import _plots_report as plots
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
pamjax.calibration_record("paper") if hasattr(pamjax, "calibration_record") else "no record"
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
ks = jnp.asarray(paper.TABLE_KS)
costs = jax.vmap(pamjax.total_cost, in_axes=(0, None))(ks, scenario)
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

`pamjax.reproduce` writes REPORT.md, report.json and every figure. `quick=True` uses coarse grids
(seconds); `make reproduce` runs the full one. The README's comparison table is generated from the
report's JSON:
"""),
    code("""
report = pamjax.reproduce(out / "report", quick=True, log=None)
print("sections:", {name: data["available"] for name, data in report["sections"].items()})
display(Markdown(pamjax.readme_table(report)))
"""),
]


NOTEBOOKS = {"01_reproduce_paper": NB01}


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
