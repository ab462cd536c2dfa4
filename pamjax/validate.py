"""`python -m pamjax.validate`: replay the chosen spring on the rig and compare with the simulation.

    python -m pamjax.validate --port /dev/ttyUSB0 --spring-k 300 [--xd RAD ...] [--load-kg M]
        [--repeats N] [--mode rig|host] [--preset paper] [--config F.toml] [--set NAME=VALUE]
        --out DIR

For each target xd and repeat it runs one step response on the rig (`pamjax.hardware`), streams
every SAMPLE to `DIR/rig.csv` (flushed per row), and simulates the same scenario. It writes
`DIR/validate.json` (scenario, versions, link and timing statistics, per-run metrics, rig and
simulation side by side), `DIR/report.md` (Table IV / V style) and `DIR/rig_vs_sim.png` (Fig 6
style). `--port` accepts any pyserial URL: `spy:///dev/ttyUSB0` logs the traffic, the emulator's
`PORT` line gives a pty path.

Exit codes: 0 done; 1 the run failed or was aborted (FAULT, lost sample, timeout, lost link,
Ctrl-C): the valve is vented, `rig.csv` keeps every sample that arrived and `validate.json` says
why; 2 bad input (missing/busy/forbidden port, version mismatch, bad value), one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ._config import PRESETS, load_toml, parse_assignment, preset
from ._errors import InputError, RunFailed
from ._metrics import step_metrics
from ._simulate import simulate
from .cli._common import finite_float, positive_float, positive_int
from .hardware import _protocol as P
from .hardware._experiment import Experiment, Timeouts, open_csv, timing_stats
from .hardware._link import open_link

METRIC_ROWS = (
    ("overshoot_rad", "Overshoot (rad)", 1.0, "{:.3f}"),
    ("settling_time_s", "Settling time (ms)", 1e3, "{:.0f}"),
    ("delay_time_s", "Delay time (ms)", 1e3, "{:.0f}"),
    ("rise_time_s", "Rise time (ms)", 1e3, "{:.0f}"),
    ("steady_state_error_rad", "Steady-state error (rad)", 1.0, "{:.3f}"),
    ("total_error_rad", "Total error (rad)", 1.0, "{:.3f}"),
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise InputError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m pamjax.validate", description=__doc__.split("\n")[0])
    p.add_argument("--port", required=True, help="serial port or pyserial URL")
    p.add_argument("--spring-k", type=positive_float, required=True, metavar="K", help="N/m")
    p.add_argument(
        "--xd", type=finite_float, nargs="+", metavar="RAD", help="targets (default: scenario's)"
    )
    p.add_argument("--load-kg", type=finite_float, metavar="M", help="load M at arm L (kg)")
    p.add_argument("--repeats", type=positive_int, default=1, metavar="N")
    p.add_argument("--mode", choices=("rig", "host"), default="rig", help="who runs the SMC")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--preset", default="paper", help=f"scenario preset ({', '.join(PRESETS)})")
    p.add_argument("--config", metavar="FILE.toml")
    p.add_argument("--set", dest="assignments", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--baud", type=positive_int, default=115200)
    p.add_argument("--handshake-timeout", type=positive_float, default=3.0, metavar="S")
    p.add_argument("--sample-timeout", type=positive_float, default=1.0, metavar="S")
    p.add_argument("--rest-timeout", type=positive_float, default=20.0, metavar="S")
    p.add_argument("--max-lost", type=int, default=0, metavar="N", help="lost samples tolerated")
    p.add_argument("--json", action="store_true", help="print validate.json to stdout too")
    return p


def _scenario(args):
    scenario = preset(args.preset)
    if args.config:
        scenario = load_toml(args.config, base=scenario)
    changes = dict(parse_assignment(t) for t in args.assignments)
    if args.load_kg is not None:
        changes["M"] = args.load_kg
    return scenario.replace(**changes) if changes else scenario


def _out_dir(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"cannot write to --out {path}: {exc.strerror or exc}") from None
    return out


def _json_safe(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


def run(args) -> tuple[int, dict]:
    """The whole validation; returns (exit code, the validate.json object). Raises InputError."""
    scenario = _scenario(args)
    k = float(args.spring_k)
    xds = args.xd if args.xd else [float(scenario.xd)]
    out = _out_dir(args.out)
    mode = P.Mode.HOST if args.mode == "host" else P.Mode.RIG
    # Simulate first: the jit compile must not stall the rig's 35 ms loop later.
    sims = {xd: simulate(k, scenario.replace(xd=xd)) for xd in xds}
    report: dict = {
        "status": "running",
        "port": args.port,
        "k": k,
        "mode": args.mode,
        "targets": xds,
        "repeats": args.repeats,
        "scenario": scenario.to_dict(),
        "versions": {"pamjax": _pamjax_version(), "protocol_host": P.PROTOCOL_VERSION},
    }
    link = open_link(args.port, args.baud)
    timeouts = Timeouts(args.handshake_timeout, 1.0, args.sample_timeout, args.rest_timeout)
    exp = Experiment(link, timeouts, max_lost=args.max_lost)
    runs = []
    code, reason = 0, None
    fh, writer = open_csv(out / "rig.csv")
    started = time.monotonic()
    try:
        info = exp.handshake()
        report["versions"].update(
            protocol_rig=exp.rig_version,
            firmware=f"{info.fw_major}.{info.fw_minor}.{info.fw_patch}",
        )
        report["rig"] = P.describe(info)
        if abs(info.period_us * 1e-6 - scenario.T) > 1e-9:
            raise InputError(
                f"the rig samples every {info.period_us} us but the scenario has T = {scenario.T} s"
            )
        for step, xd in enumerate(xds):
            for repeat in range(args.repeats):
                runs.append(
                    exp.run_step(scenario.replace(xd=xd), k, writer, fh, step, repeat, mode)
                )
        exp.vent()
    except (RunFailed, KeyboardInterrupt) as exc:
        reason = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc)
        code = 1
        exp.vent()
    except InputError:
        exp.vent()
        raise
    finally:
        fh.close()
        link.close()
    report["status"] = "ok" if code == 0 else "aborted"
    report["reason"] = reason
    report["vent"] = {
        "attempted": exp.vent_attempted,
        "sent": exp.vent_sent,
        "acknowledged": exp.vent_acked,
    }
    report["link"] = {**link.stats(), "lost_samples": exp.lost_samples}
    report["timing"] = {
        "wall_s": time.monotonic() - started,
        "rig_sample_interval": timing_stats([r.rig_dt_ms for r in runs]),
        "host_arrival_interval": timing_stats([r.host_dt_ms for r in runs]),
        "host_late_samples": int(sum(r.host_late for r in runs)),
    }
    report["runs"] = [_run_entry(r, sims[r.xd], scenario) for r in runs]
    report["summary"] = _summary(runs, sims, float(scenario.alpha))
    report = _json_safe(report)
    (out / "validate.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    if runs:
        (out / "report.md").write_text(_markdown(report, k))
        _plot(runs, sims, scenario, out / "rig_vs_sim.png")
    return code, report


def _pamjax_version() -> str:
    from . import __version__

    return __version__


def _run_entry(r, sim, scenario) -> dict:
    metrics = step_metrics(r.t, r.angle, r.xd, float(scenario.alpha)) if len(r.t) >= 2 else None
    return {
        "step": r.step,
        "xd": r.xd,
        "repeat": r.repeat,
        "samples": len(r.t),
        "rig": metrics,
        "simulation": sim.metrics,
    }


def _summary(runs, sims, alpha) -> list[dict]:
    rows = []
    for xd, sim in sims.items():
        mine = [r for r in runs if r.xd == xd and len(r.t) >= 2]
        if not mine:
            continue
        per = [step_metrics(r.t, r.angle, xd, alpha) for r in mine]
        rig = {}
        for name, *_ in METRIC_ROWS:
            vals = [m[name] for m in per if m[name] is not None]
            rig[name] = {
                "mean": float(np.mean(vals)) if vals else None,
                "std": float(np.std(vals)) if vals else None,
                "never": len(per) - len(vals),
            }
        rows.append({"xd": xd, "repeats": len(mine), "rig": rig, "simulation": sim.metrics})
    return rows


def _markdown(report, k) -> str:
    lines = [
        f"# Rig vs simulation, K = {k:g} N/m ({report['mode']} mode)",
        "",
        f"Status: **{report['status']}**" + (f" ({report['reason']})" if report["reason"] else ""),
        "",
        "Table IV style: simulation (rig mean ± std over repeats); `inf` = never settles.",
        "",
    ]
    for row in report["summary"]:
        lines += [
            f"## xd = {row['xd']:g} rad, {row['repeats']} repeat(s)",
            "",
            "| metric | simulation | rig |",
            "|---|---|---|",
        ]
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
    link, timing = report["link"], report["timing"]
    lines += [
        "## Link and timing",
        "",
        f"- frames in/out: {link['frames_in']}/{link['frames_out']}, "
        f"CRC errors: {link['crc_errors']}, "
        f"sequence gaps: {link['seq_gaps']}, lost samples: {link['lost_samples']}, "
        f"garbage bytes: {link['garbage_bytes']}",
        f"- rig sample interval (ms): {_fmt_stats(timing['rig_sample_interval'])}",
        f"- host arrival interval (ms): {_fmt_stats(timing['host_arrival_interval'])}",
        f"- versions: {report['versions']}",
        "",
    ]
    return "\n".join(lines)


def _fmt_stats(st) -> str:
    if st["mean_ms"] is None:
        return "n/a"
    return ", ".join(f"{n} {st[n + '_ms']:.3f}" for n in ("mean", "std", "min", "max"))


def _plot(runs, sims, scenario, path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for i, (xd, sim) in enumerate(sims.items()):
        color = f"C{i}"
        ax.plot(
            sim.trajectory.t,
            sim.trajectory.angle,
            color=color,
            ls="--",
            label=f"simulation, xd = {xd:g}",
        )
        for r in (r for r in runs if r.xd == xd):
            ax.plot(
                r.t,
                r.angle,
                color=color,
                alpha=0.8,
                label=f"rig, xd = {xd:g}" if r.repeat == 0 else None,
            )
        ax.axhline(xd, color="k", lw=0.8, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (rad)")
    ax.set_title(f"Rig vs simulation, K = {next(iter(sims.values())).k:g} N/m")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 1 run failed/aborted, 2 bad input)."""
    try:
        args = build_parser().parse_args(argv)
        code, report = run(args)
    except InputError as exc:
        print(f"validate: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("validate: interrupted before the run started", file=sys.stderr)
        return 1
    if code:
        print(
            f"validate: run aborted: {report['reason']}; valve vented: {report['vent']['sent']}; "
            f"partial log in {Path(args.out) / 'rig.csv'}",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(report, allow_nan=False))
    elif code == 0:
        print((Path(args.out) / "report.md").read_text())
    return code


if __name__ == "__main__":
    sys.exit(main())
