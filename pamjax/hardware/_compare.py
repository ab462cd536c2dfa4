"""Rig against simulation: each run's metrics beside its simulation's, per target, as markdown.

Input: the `RunLog`s of a validation and the `Simulation` of each target; output: the `runs` and
`summary` entries of `validate.json` and `report.md` (Table IV / V style). Metrics are those of
`pamjax._metrics.step_metrics`; a run without them (cut short, or with samples that give none)
gets `null` and a note saying why.
"""

from __future__ import annotations

import numpy as np

from .._metrics import step_metrics

METRIC_ROWS = (
    ("overshoot_rad", "Overshoot (rad)", 1.0, "{:.3f}"),
    ("settling_time_s", "Settling time (ms)", 1e3, "{:.0f}"),
    ("delay_time_s", "Delay time (ms)", 1e3, "{:.0f}"),
    ("rise_time_s", "Rise time (ms)", 1e3, "{:.0f}"),
    ("steady_state_error_rad", "Steady-state error (rad)", 1.0, "{:.3f}"),
    ("total_error_rad", "Total error (rad)", 1.0, "{:.3f}"),
)


def run_entry(r, sim, alpha: float) -> dict:
    """One run's metrics beside its simulation's; null metrics with a note where there are none."""
    note, metrics = None, None
    if not r.complete:
        note = f"incomplete: {len(r.t)} of {r.n_expected} samples (the run stopped early)"
    else:
        try:
            metrics = step_metrics(r.t, r.angle, r.xd, alpha)
        except ValueError as exc:
            note = f"metrics cannot be computed: {exc}"
    return {
        "step": r.step,
        "xd": r.xd,
        "repeat": r.repeat,
        "samples": len(r.t),
        "complete": r.complete,
        "note": note,
        "rig": metrics,
        "simulation": sim.metrics,
    }


def summary(entries: list[dict], sims) -> list[dict]:
    """Per target: the rig's mean and std over its complete runs, beside the simulation."""
    rows = []
    for xd, sim in sims.items():
        per = [e["rig"] for e in entries if e["xd"] == xd and e["rig"] is not None]
        rig = {}
        for name, *_ in METRIC_ROWS:
            vals = [m[name] for m in per if m[name] is not None]
            rig[name] = {
                "mean": float(np.mean(vals)) if vals else None,
                "std": float(np.std(vals)) if vals else None,
                "never": len(per) - len(vals),
            }
        rows.append({"xd": xd, "repeats": len(per), "rig": rig, "simulation": sim.metrics})
    return rows


def markdown(report, k) -> str:
    lines = [
        f"# Rig vs simulation, K = {k:g} N/m ({report['mode']} mode)",
        "",
        f"Status: **{report['status']}**" + (f" ({report['reason']})" if report["reason"] else ""),
        "",
        "Table IV style: simulation (rig mean ± std over repeats); `inf` = never settles.",
        "",
    ]
    for row in report["summary"]:
        lines += [f"## xd = {row['xd']:g} rad, {row['repeats']} complete run(s)", ""]
        if not row["repeats"]:
            lines += ["No complete run at this target: no rig metrics.", ""]
            continue
        lines += ["| metric | simulation | rig |", "|---|---|---|"]
        for name, label, scale, fmt in METRIC_ROWS:
            s = row["simulation"][name]
            r = row["rig"][name]
            s_txt = "inf" if s is None else fmt.format(s * scale)
            r_txt = "inf" if r["mean"] is None else fmt.format(r["mean"] * scale)
            if r["mean"] is not None and row["repeats"] > 1:
                r_txt += " ± " + fmt.format(r["std"] * scale)
            if r["never"] and r["mean"] is not None:
                r_txt += f" ({r['never']} never)"
            lines.append(f"| {label} | {s_txt} | {r_txt} |")
        lines.append("")
    notes = [e for e in report["runs"] if e["note"]]
    if notes:
        lines += ["## Runs without metrics", ""]
        lines += [
            f"- step {e['step']} (xd = {e['xd']:g} rad), repeat {e['repeat']}: {e['note']}"
            for e in notes
        ]
        lines.append("")
    link, timing, vent = report["link"], report["timing"], report["vent"]
    lines += [
        "## Link and timing",
        "",
        f"- frames in/out: {link['frames_in']}/{link['frames_out']}, "
        f"bad frames: {link['crc_errors']}, "
        f"sequence gaps: {link['seq_gaps']}, lost samples: {link['lost_samples']}, "
        f"garbage bytes: {link['garbage_bytes']}",
        f"- rig sample interval (ms): {_fmt_stats(timing['rig_sample_interval'])}",
        f"- host arrival interval (ms): {_fmt_stats(timing['host_arrival_interval'])}",
        f"- valve vented: {vent['sent']} (acknowledged: {vent['acknowledged']})",
        f"- signals received: {', '.join(report['signals']) or 'none'}",
        f"- versions: {report['versions']}",
        "",
    ]
    return "\n".join(lines)


def _fmt_stats(st) -> str:
    if st["mean_ms"] is None:
        return "n/a"
    return ", ".join(f"{n} {st[n + '_ms']:.3f}" for n in ("mean", "std", "min", "max"))
