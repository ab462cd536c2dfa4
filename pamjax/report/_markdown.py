"""REPORT.md, rendered from a report dict (`pamjax.report`), and the cell formats it shares with
the README's table (`_readme`).

Only formatting lives here: every number comes from the report, which `reproduce` also writes as
report.json, so the markdown can be regenerated from the JSON alone.
"""

from __future__ import annotations

import json
from typing import Any

from . import _readings

#: What a quick report's numbers are, said wherever they are shown.
QUICK_NOTE = (
    "**Quick run** (coarse grids, few starts and samples, for tests and the notebooks): these "
    "are not the full run's numbers; the sensitivities and the readings' distances can differ "
    "several-fold. `pamjax reproduce` without `--quick` (`make reproduce`) gives those."
)

TITLES = {
    "calibration": "Scenario and calibration",
    "table_iii": "Table III and Fig 4: GDM from five starts",
    "grid": "Cost landscape and grid optimum",
    "tables_iv_v": "Tables IV and V: step-response metrics and total error",
    "fig5": "Fig 5: step responses",
    "grad_check": "Autodiff vs finite differences",
    "sensitivity": "Tables VI and VII: sensitivity of the optimal K",
    "additional": "Additional experiments (Section V-C)",
    "units": "Unit reading: paper vs SI presets",
    "readings": "Model readings: which reading reproduces which table",
}

_IV_METRICS = (
    ("overshoot_rad", "overshoot (rad)", 3),
    ("settling_time_ms", "settling time (ms)", 0),
    ("delay_time_ms", "delay time (ms)", 0),
    ("steady_state_error_rad", "steady-state error (rad)", 3),
)


def fmt(value: Any, digits: int = 3, never: str = "n/a") -> str:
    """A number with `digits` decimals; `never` for None (a level never reached)."""
    if value is None:
        return never
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        return f"{value:.{digits}f}"
    return str(value)


def _short(value: Any) -> str:
    """Integers as integers, other numbers to 3 significant digits, the rest as text."""
    if isinstance(value, float) and not value.is_integer():
        return f"{value:.3g}"
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"{value:g}"
    return fmt(value)


def signed(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:+.{digits}f}"


def md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _figures(data: dict[str, Any]) -> list[str]:
    return [f"![{name}]({name})" for name in data.get("figures", [])]


def _unavailable(data: dict[str, Any]) -> list[str]:
    if "error" in data:
        return [f"**Failed:** `{data['error']}`"]
    return [f"*Not available:* {data.get('reason', 'no data')}."]


def _calibration(d: dict[str, Any]) -> list[str]:
    if "used" not in d:  # the section failed or was interrupted before it had the scenario
        return _unavailable(d)
    used = d["used"]
    lines = [
        "Gains and horizon used (not in the paper; see docs/reproduce.md): "
        + ", ".join(f"{k} = {v:.6g}" for k, v in used.items())
        + "."
    ]
    if not d["available"]:
        return [*lines, "", *_unavailable(d)]
    record = dict(d["record"])
    lines += ["", f"Calibration record (from {d['source']}):", ""]
    columns = [c for c in ("ks", "targets", "fitted", "relative_residuals") if c in record]
    if "ks" in columns and len(columns) > 1:
        n = len(record["ks"])
        if all(isinstance(record[c], list) and len(record[c]) == n for c in columns):
            rows = [[fmt(record[c][i], 6 if c != "ks" else 0) for c in columns] for i in range(n)]
            lines += [*md_table(columns, rows), ""]
            for c in columns:
                record.pop(c)
    lines += [f"- {key}: `{json.dumps(value, default=str)}`" for key, value in record.items()]
    return lines


def _table_iii(d: dict[str, Any]) -> list[str]:
    header = ["start K (N/m)", "paper K*", "pamjax K*", "diff", "paper cost", "pamjax cost"]
    header += ["diff", "iterations", "to best", "walks", "gap to grid"]
    rows = [
        [
            fmt(r["k_start"], 0),
            fmt(r["paper_k_opt"], 0),
            fmt(r["k_opt"], 1),
            signed(r["diff_k_opt"], 1),
            fmt(r["paper_cost"], 2),
            fmt(r["cost"], 3),
            signed(r["diff_cost"]),
            fmt(r["iterations"], 0),
            fmt(r["iterations_to_best"], 0),
            fmt(r["walks"], 0),
            f"{100 * r['gap_to_grid_rel']:+.2f} %",
        ]
        for r in d["rows"]
    ]
    lines = md_table(header, rows)
    paper_ks = [r["paper_k_opt"] for r in d["rows"]]
    lines += [
        "",
        f"The paper: every start converged to {min(paper_ks):g}-{max(paper_ks):g} N/m with cost "
        f"{d['rows'][0]['paper_cost']:g} rad, within "
        f"{d['paper_max_iterations']} iterations. Dense-grid optimum of this scenario: "
        f"K* = {d['grid_k_opt']:.1f} N/m, cost {d['grid_cost']:.3f} rad.",
    ]
    if d.get("note"):
        lines += ["", d["note"]]
    return lines


def _grid(d: dict[str, Any]) -> list[str]:
    return [
        f"Dense grid: {d['n']} log-spaced K in [{d['k_min']:g}, {d['k_max']:g}] N/m. "
        f"Optimum K* = {d['k_opt']:.1f} N/m (paper {d['paper_k_opt']:g}, diff "
        f"{signed(d['diff_k_opt'], 1)}), cost {d['cost']:.3f} rad (paper {d['paper_cost']:g}, "
        f"diff {signed(d['diff_cost'])})."
    ]


def _tables_iv_v(d: dict[str, Any]) -> list[str]:
    lines = ["Table IV, simulation column (diff = pamjax - paper; never = does not settle):", ""]
    rows = []
    for key, label, digits in _IV_METRICS:
        for r in d["table_iv"]["rows"]:
            cell = r[key]
            paper = "never" if cell["paper_never"] else fmt(cell["paper"], digits)
            ours = fmt(cell["pamjax"], digits, never="never")
            rows.append([label, fmt(r["k"], 0), paper, ours, signed(cell["diff"], digits)])
    lines += md_table(["metric", "K (N/m)", "paper", "pamjax", "diff"], rows)
    v = d["table_v"]
    lines += ["", "Table V, total error (eq 21, rad):", ""]
    rows = [
        [
            fmt(r["k"], 0),
            fmt(r["paper"], 3),
            fmt(r["pamjax"], 3),
            signed(r["diff"]),
            f"{100 * r['rel_diff']:+.1f} %",
            fmt(r["prototype"], 3),
        ]
        for r in v["rows"]
    ]
    header = ["K (N/m)", "paper (simulation)", "pamjax", "diff", "rel. diff", "paper (prototype)"]
    lines += md_table(header, rows)
    lines += [
        "",
        f"Best of the five springs: paper {v['best_k_paper']:g} N/m, pamjax "
        f"{v['best_k_pamjax']:g} N/m; RMS relative difference {100 * v['rms_rel_diff']:.1f} %.",
    ]
    return lines


def _fig5(d: dict[str, Any]) -> list[str]:
    pairs = ", ".join(
        f"K = {k:g}: {e:.3f} rad" for k, e in zip(d["ks"], d["total_error_rad"], strict=True)
    )
    return [f"Total error of each response: {pairs}."]


def _grad_check(d: dict[str, Any]) -> list[str]:
    lines = [d["note"]] if d.get("note") else []
    summary = d.get("summary", {})
    if summary:
        rows = [[k, _short(v)] for k, v in summary.items()]
        lines += ["", *md_table(["summary", "value"], rows)]
    return lines


def _sensitivity(d: dict[str, Any]) -> list[str]:
    modes = list(d["modes"])
    header = ["parameter", "paper S", *[f"pamjax S ({m})" for m in modes]]
    header += [f"diff ({m})" for m in modes]
    rows = []
    for r in d["table_vii"]:
        row = [r["param"], fmt(r["paper"], 3)]
        row += [fmt(r["pamjax"][m], 3) for m in modes]
        row += [signed(r["diff"][m]) for m in modes]
        rows.append(row)
    lines = ["Table VII (S = mean |dK*/d theta|, eq 23):", "", *md_table(header, rows)]
    t6 = d.get("table_vi")
    if t6:
        lines += [
            "",
            "Table VI: shifts of K* (N/m) when B0 is perturbed by "
            f"{', '.join(f'{x:+g}' for x in t6['deltas'])} N s/m:",
            "",
        ]
        rows = [["paper", *[fmt(v, 0) for v in t6["paper"]]]]
        rows += [[f"pamjax ({m})", *[fmt(v, 1) for v in t6["pamjax"][m]]] for m in modes]
        lines += md_table(["", *[f"dB0 = {x:+g}" for x in t6["deltas"]]], rows)
    if d.get("note"):
        lines += ["", d["note"]]
    return lines


def _additional(d: dict[str, Any]) -> list[str]:
    best = d["experiments"][0]["best_k_paper"]
    lines = [
        f"The paper ran these on the prototype only (Figs 7-8) and found K = {best:g} N/m best in"
        " each;",
        "here they are simulated with the same scenario.",
    ]
    for e in d["experiments"]:
        header = ["K (N/m)", "total error (rad)", "overshoot (rad)", "settling (ms)"]
        header += ["steady-state error (rad)", "saturated"]
        rows = [
            [
                fmt(r["k"], 0),
                fmt(r["total_error_rad"], 3),
                fmt(r["overshoot_rad"], 3),
                fmt(r["settling_time_ms"], 0, never="never"),
                fmt(r["steady_state_error_rad"], 3),
                f"{100 * r['saturated_fraction']:.0f} %",
            ]
            for r in e["rows"]
        ]
        lines += [
            "",
            f"**{e['label']}**: best K = {e['best_k_pamjax']:g} N/m in simulation "
            f"(paper, prototype: {e['best_k_paper']:g}; "
            f"{'agrees' if e['agrees'] else 'differs'}).",
            "",
        ]
        lines += md_table(header, rows)
    return lines


def _cost(value: float) -> str:
    """A cost in rad; diverged rollouts (astronomical sums) in scientific notation."""
    return f"{value:.3f}" if abs(value) < 1e6 else f"{value:.2e} (diverged)"


def _percent(value: float) -> str:
    return f"{100 * value:.0f} %"


def _units(d: dict[str, Any]) -> list[str]:
    p, s = d["readings"]["paper"], d["readings"]["si"]

    def row(label: str, key: str, show=fmt) -> list[str]:
        return [label, show(p[key]), show(s[key])]

    below = "K < 9000 N/m: "
    rows = [
        row("m (as used)", "m"),
        row("r (as used)", "r"),
        row("u_max (as used)", "u_max"),
        row("grid optimum K* (N/m)", "k_opt", lambda v: fmt(v, 1)),
        row("cost at K* (rad)", "cost", _cost),
        row(below + "share of K whose rollout diverged", "diverged_fraction", _percent),
        row(below + "share of K with the same cost as K = 10 N/m", "flat_fraction", _percent),
        row(below + "cost spread where it did not diverge (rad)", "flat_spread_rad"),
    ]
    for i, k in enumerate(d["table_ks"]):
        label = f"cost at K = {k:g} (paper: {d['paper_table_v'][i]:g})"
        rows.append([label, _cost(p["table_v_costs"][i]), _cost(s["table_v_costs"][i])])
    return md_table(["", "paper preset", "si preset"], rows)


_RENDER = {
    "calibration": _calibration,
    "table_iii": _table_iii,
    "grid": _grid,
    "tables_iv_v": _tables_iv_v,
    "fig5": _fig5,
    "grad_check": _grad_check,
    "sensitivity": _sensitivity,
    "additional": _additional,
    "units": _units,
    "readings": _readings.render,
}


def render_report(report: dict[str, Any], summary: str) -> str:
    """REPORT.md: the `summary` table (`readme_table(report, footer=False)`), then every section
    with its tables and figures, or why it is missing."""
    lines = [
        "# pamjax: the paper, reproduced",
        "",
        'Zhou et al., "Optimization of Spring Constant of a Pneumatic Artificial Muscle-Spring',
        "Driven Antagonistic Structure\", IEEE RA-L 2022. The paper's numbers are quoted from",
        "`pamjax/_paper_values.py`; diff = pamjax - paper.",
        "",
        f"Generated by `{report['command']}` (pamjax {report['pamjax_version']}, preset "
        f"`{report['preset']}`) in {report['total_s']:.1f} s.",
    ]
    if report["quick"]:
        lines += ["", QUICK_NOTE]
    if report["failed"]:
        lines += ["", f"**Sections that failed:** {', '.join(report['failed'])}."]
    if report.get("interrupted"):
        lines += ["", f"**Interrupted ({report['interrupted']}):** later sections were not run."]
    lines += ["", "## Summary", "", summary]
    for name, data in report["sections"].items():
        lines += ["", f"## {TITLES[name]}", ""]
        if name == "calibration":
            lines += _calibration(data)
            continue
        lines += _RENDER[name](data) if data["available"] else _unavailable(data)
        if data["available"]:
            lines += ["", *_figures(data)]
    lines += ["", "## Timings", ""]
    lines += md_table(
        ["section", "seconds"], [[k, f"{v:.1f}"] for k, v in report["timings_s"].items()]
    )
    return "\n".join(lines) + "\n"
