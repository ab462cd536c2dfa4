"""The readings study as text, as a markdown section for the reproduction report, and as a figure.

Everything here reads the plain dict of `pamjax readings --json` (`StudyResult.to_dict()`), so a
stored report.json can be re-rendered without re-running the study.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _paper_values as pv
from .._output import write_whole

_COLUMNS = (  # (distance key, header)
    ("table_v", "V rms"),
    ("table_iii", "III"),
    ("table_iv", "IV"),
    ("table_vi_b0", "VI B0"),
    ("table_vii", "VII"),
)
PARAMS = tuple(pv.TABLE_VII)
LABELS = {"table_iii": "Table III", "table_iv": "Table IV", "table_v": "Table V",
          "table_vi_b0": "Table VI (B0)", "table_vii": "Table VII"}  # fmt: skip


def _gdm_range(entry: dict) -> str:
    ks = [r["k_opt"] for r in entry["table_iii"]]
    return f"{min(ks):.0f}-{max(ks):.0f}"


def _mark(entry: dict, key: str) -> str:
    return "*" if entry["reproduces"].get(key) else ""


def text(data: dict) -> str:
    """The study as a plain-text table (what `pamjax readings` prints)."""
    head = f"{'reading':<24} {'C1':>7} {'C2':>7} {'C3':>7} {'h':>3} {'K*grid':>7} {'K*gdm':>11}"
    head += "".join(f" {h:>7}" for _, h in _COLUMNS) + "  mode"
    lines = [head]
    for e in data["readings"]:
        c, d = e["calibration"], e["distances"]
        row = f"{e['name']:<24} {c['C1']:7.3g} {c['C2']:7.3g} {c['C3']:7.3g} {c['horizon_s']:3g}"
        row += f" {e['k_opt']:7.0f} {_gdm_range(e):>11}"
        for key, _ in _COLUMNS:
            row += f" {d[key]:6.2f}{_mark(e, key) or ' '}"
        lines.append(row + f"  {d['table_vii_mode']}")
    limits = ", ".join(f"{LABELS[k]} {v:g}" for k, v in data["thresholds"].items())
    lines.append(f"(* reproduces the table: distance at most {limits})")
    lines.append("closest: " + ", ".join(f"{LABELS[k]}: {v}" for k, v in data["closest"].items()))
    together = ", ".join(data["together"]) or "none"
    lines.append(f"reproduce Tables III, V and VII together: {together}")
    if "evidence" in data:
        lines += evidence_text(data["evidence"])
    for key in ("written", "recorded", "plot"):
        if key in data:
            lines.append(f"{key}: {data[key]}")
    return "\n".join(lines)


def evidence_text(ev: dict) -> list[str]:
    """The measurements behind docs/readings.md's findings, as text lines."""
    lines = ["euler stability of the plant with the holding pressure (radius of one sample):"]
    for plant, v in ev["euler_stability"].items():
        radii = ", ".join(f"{r['k']:g}: {r['radius']:.2f}" for r in v["rows"])
        crit = (
            "stable to 10000 N/m"
            if v["critical_k"] is None
            else f"unstable above {v['critical_k']:.0f} N/m"
        )
        lines.append(f"  {plant} ({v['reading']}): K -> radius {radii}; {crit}")
    lines.append("settling/delay at K = 300 N/m over gain draws (Table IV: 770/400 = 1.93):")
    for name, r in ev["settling_delay"].items():
        best, near = r["shortest"], r["near_table_iv_best_fit"]
        shortest = "none settle" if best is None else f"shortest {best['ratio']:.2f}"
        fit = "" if near is None else f", best Table V rms among them {near['table_v_rms']:.1%}"
        lines.append(
            f"  {name}: {shortest}; {r['near_table_iv']} of {r['samples']} draws within 10 % "
            f"of Table IV's delay and settling{fit}"
        )
    means = ", ".join(
        f"{m['k']:g}: {m['mean_time_ms']:.0f}/{m['table_iv_delay_ms']:g}" for m in ev["mean_times"]
    )
    lines.append(f"Table V as mean arrival / Table IV delay (ms), K -> {means}")
    return lines


def markdown(data: dict) -> str:
    """The reproduction report's section on the model readings (markdown text, no heading)."""
    out = [
        "Each reading is the `paper` preset plus the fields in *changes*, with C1, C2, C3 and the "
        "horizon fitted to Table V's simulation column only (`pamjax readings`; docs/readings.md). "
        "Distances to the paper, 0 = exact, bold where the table is reproduced: V the fit's rms "
        "relative error; III mean |ln(K*/K*_paper)| over the GDM runs from Table III's starts; "
        "IV mean |ln(t/t_paper)| over the delay and settling times; VI sum |dK* - dK*_paper| / "
        "sum |dK*_paper| for B0; VII mean |ln(S/S_paper)| over the six coefficients (GDM, in "
        "the closer mode).",
        "",
        *_provenance(data.get("evaluation")),
        "| reading | changes | C1 | C2 | C3 | horizon | K* grid | K* GDM "
        "| V | III | IV | VI | VII |",
        "|---|---|" + "---:|" * 11,
    ]
    for e in data["readings"]:
        c = e["calibration"]
        changes = ", ".join(f"{k}={v}" for k, v in e["changes"].items()) or "-"
        cells = [_cell(e, key) for key, _ in _COLUMNS]
        cells[-1] += f" ({e['distances']['table_vii_mode']})"
        gains = f"{c['C1']:.3g} | {c['C2']:.3g} | {c['C3']:.3g} | {c['horizon_s']:g} s"
        optima = f"{e['k_opt']:.0f} | {_gdm_range(e)}"
        out.append(f"| {e['name']} | {changes} | {gains} | {optima} | {' | '.join(cells)} |")
    closest = "; ".join(f"{LABELS[k]}: {v}" for k, v in data["closest"].items())
    out += ["", f"Closest reading per table: {closest}."]
    together = ", ".join(data["together"]) or "none"
    out += [f"Readings that reproduce Tables III, V and VII together: {together}.", ""]
    out += _vii_table(data)
    return "\n".join(out) + "\n"


def _provenance(evaluation: dict | None) -> list[str]:
    """Which rows were evaluated in this run and which are quoted from the stored record."""
    if evaluation is None:
        return []
    live = ", ".join(evaluation["live"])
    if not evaluation["stored"]:
        return [f"Every reading was evaluated in this run ({evaluation['why_all_live']}).", ""]
    rec = evaluation["record"]
    return [
        f"Evaluated in this run: {live}, equal value for value to their stored entries. The "
        f"other {len(evaluation['stored'])} rows are quoted from the stored evaluation "
        f"(`pamjax/presets/readings_record.json`, written by `{rec['command']}` on "
        f"{rec['made_utc']}) made by this code (sha256 {rec['code'][:12]}) on this platform; "
        "`pamjax reproduce --live-readings` evaluates every reading.",
        "",
    ]


def _cell(entry: dict, key: str) -> str:
    """A distance for the markdown table (Table V as a percentage), bold when reproduced."""
    d = entry["distances"][key]
    text = f"{d:.1%}" if key == "table_v" else f"{d:.2f}"
    return f"**{text}**" if entry["reproduces"][key] else text


def _vii_table(data: dict) -> list[str]:
    """Table VII beside the readings closest to it (GDM, the closer mode)."""
    ranked = sorted(data["readings"], key=lambda e: e["distances"]["table_vii"])[:4]
    head = "| coefficient | paper | " + " | ".join(
        f"{e['name']} ({e['distances']['table_vii_mode']})" for e in ranked) + " |"  # fmt: skip
    lines = ["Table VII (S, N/m per unit) for the four closest readings:", "", head,
             "|---|---:|" + "---:|" * len(ranked)]  # fmt: skip
    for p in PARAMS:
        vals = [e["table_vii"][e["distances"]["table_vii_mode"]][p] for e in ranked]
        lines.append(
            f"| {p} | {pv.TABLE_VII[p]:.3f} | " + " | ".join(f"{v:.3f}" for v in vals) + " |"
        )
    return lines


def plot(data: dict, path: str | Path) -> Path:
    """Distances per reading and table (heat map), and Table VII for the closest readings."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    entries = data["readings"]
    names = [e["name"] for e in entries]
    dist = np.array([[e["distances"][k] for k, _ in _COLUMNS] for e in entries])
    fig = Figure(figsize=(12, 0.32 * len(entries) + 2.5), layout="constrained")
    ax_map, ax_vii = fig.subplots(1, 2, width_ratios=(1.1, 1))
    im = ax_map.imshow(np.log10(np.maximum(dist, 1e-3)), aspect="auto", cmap="viridis_r")
    ax_map.set_xticks(range(len(_COLUMNS)), [h for _, h in _COLUMNS])
    ax_map.set_yticks(range(len(names)), names)
    for i, e in enumerate(entries):
        for j, (key, _) in enumerate(_COLUMNS):
            weight = "bold" if e["reproduces"][key] else "normal"
            ax_map.text(j, i, f"{dist[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        color="w" if dist[i, j] > 0.3 else "k", weight=weight)  # fmt: skip
    fig.colorbar(im, ax=ax_map, label="log10 distance to the paper")
    ax_map.set_title("distance to the paper's tables\n(bold: reproduced)", fontsize=10)

    ranked = sorted(entries, key=lambda e: e["distances"]["table_vii"])[:4]
    x = np.arange(len(PARAMS))
    width = 0.8 / (len(ranked) + 1)
    ax_vii.bar(x, [pv.TABLE_VII[p] for p in PARAMS], width, label="paper", color="k")
    for i, e in enumerate(ranked, 1):
        mode = e["distances"]["table_vii_mode"]
        vals = [max(e["table_vii"][mode][p], 1e-3) for p in PARAMS]
        ax_vii.bar(x + i * width, vals, width, label=f"{e['name']} ({mode})")
    ax_vii.set_yscale("log")
    # Labels at 1, 2, 5 x 10^n: the bars span about two decades, where the default gives two.
    ax_vii.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax_vii.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax_vii.yaxis.set_minor_formatter(NullFormatter())
    ax_vii.set_xticks(x + 0.4 - width / 2, PARAMS)
    ax_vii.set_ylabel("S (eq 23), N/m per unit")
    ax_vii.set_title("Table VII: the paper and\nthe closest readings (GDM)", fontsize=10)
    ax_vii.legend(fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_whole(path, lambda tmp: fig.savefig(tmp, dpi=110))
