"""`python -m pamjax.validate`: replay the chosen spring on the rig and compare with the simulation.

    python -m pamjax.validate --port /dev/ttyUSB0 --spring-k 300 [--xd RAD ...] [--load-kg M]
        [--repeats N] [--mode rig|host] [--preset paper] [--config F.toml] [--set NAME=VALUE]
        --out DIR [--overwrite]

For each target xd and repeat it runs one step response on the rig (`pamjax.hardware`), streams
every SAMPLE to `DIR/rig.csv` (flushed per row), and simulates the same scenario. It writes
`DIR/validate.json` (scenario, versions, link and timing statistics, per-run metrics, rig and
simulation side by side), `DIR/report.md` (Table IV / V style) and `DIR/rig_vs_sim.png` (Fig 6
style). `--port` accepts any pyserial URL: `spy:///dev/ttyUSB0` logs the traffic, the emulator's
`PORT` line gives a pty path. A directory holds one run: a `DIR` with an earlier run's files in it
is refused unless `--overwrite` is given, which deletes them before the new run writes its own.

Exit codes: 0 done; 1 the run failed or was aborted (FAULT, lost sample, timeout, lost link,
Ctrl-C, SIGTERM, SIGHUP): the valve is vented, `rig.csv` keeps every sample that arrived and
`validate.json` and `report.md` say why; 2 bad input (missing/busy/forbidden port, version mismatch,
bad value, a used `--out`), one line on stderr, before the rig is touched.

`pamjax/validate.py` is the shim that keeps the module path; `rig_vs_sim.png` is drawn by
`pamjax.plots.plot_step_responses` (the rig's runs against their simulations).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from .._errors import InputError, RunFailed
from .._output import jsonable, to_json
from ..hardware import _protocol as P
from ..hardware import _valve
from ..hardware import _wire as W
from ..hardware._compare import markdown, run_entry, summary
from ..hardware._experiment import WATCHDOG_S, Experiment, Interrupted, Signals, Timeouts
from ..hardware._link import open_link
from ..hardware._log import RunDir, timing_stats
from ..model._simulate import simulate
from ._common import (
    Parser,
    add_scenario_options,
    check_rig_reading,
    finite_float,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    scenario_from_args,
)

#: Samples one validation may ask for, all runs together, unless --max-samples says otherwise:
#: 2e6 samples are 19 h of rig time at 35 ms, a 200 MB CSV, and what the host keeps in memory.
MAX_SAMPLES = 2_000_000


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m pamjax.validate", description=__doc__.split("\n")[0])
    p.add_argument("--port", required=True, help="serial port or pyserial URL")
    p.add_argument("--spring-k", type=positive_float, required=True, metavar="K", help="N/m")
    p.add_argument(
        "--xd", type=finite_float, nargs="+", metavar="RAD", help="targets (default: scenario's)"
    )
    p.add_argument("--load-kg", type=non_negative_float, metavar="M", help="load M at arm L (kg)")
    p.add_argument("--repeats", type=positive_int, default=1, metavar="N")
    p.add_argument("--mode", choices=("rig", "host"), default="rig", help="who runs the SMC")
    low, high = W.CONFIG_BOUNDS["watchdog_s"][:2]
    p.add_argument(
        "--watchdog",
        type=positive_float,
        metavar="S",
        help=f"host silence (s, {low:g} to {high:g}) after which the rig faults and vents "
        f"(default {WATCHDOG_S[P.Mode.RIG]:g} in rig mode, {WATCHDOG_S[P.Mode.HOST]:g} in host "
        "mode)",
    )
    p.add_argument(
        "--valve-map",
        default="linear",
        metavar="MAP",
        help="pressure -> PWM map: linear (0 kPa -> PWM 0), paper (the paper's inverted circuit, "
        "u_max <= 100 kPa) or a JSON file of `python -m pamjax.hardware.valve fit` "
        "(default linear)",
    )
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    add_scenario_options(p)
    p.add_argument("--baud", type=positive_int, default=115200)
    p.add_argument("--handshake-timeout", type=positive_float, default=3.0, metavar="S")
    p.add_argument("--sample-timeout", type=positive_float, default=1.0, metavar="S")
    p.add_argument("--rest-timeout", type=positive_float, default=20.0, metavar="S")
    p.add_argument(
        "--max-lost", type=non_negative_int, default=0, metavar="N", help="lost samples tolerated"
    )
    p.add_argument(
        "--max-samples",
        type=positive_int,
        default=MAX_SAMPLES,
        metavar="N",
        help=f"samples all runs together may take (default {MAX_SAMPLES:.0e})",
    )
    p.add_argument("--json", action="store_true", help="print validate.json to stdout too")
    return p


def _check_work(scenario, xds, repeats: int, limit: int) -> None:
    """Targets the step response can have, and a number of samples that fits the budget."""
    for xd in xds:
        if not xd > 0:
            raise InputError(
                f"target xd = {xd:g} rad: a step response goes up from rest, so xd must be > 0 "
                "(the rig's upper limit is checked after the handshake)"
            )
    steps = scenario.horizon / scenario.T
    per_run = steps + 1 if math.isfinite(steps) else math.inf
    total = per_run * len(xds) * repeats
    if total > limit:
        raise InputError(
            f"the validation asks for {per_run:.4g} samples per run (horizon {scenario.horizon:g}"
            f" s / T = {scenario.T:g} s) x {len(xds) * repeats} run(s) = {total:.3g} samples, "
            f"{_duration(total * scenario.T)} of rig time; the limit is {limit:.3g} samples "
            f"({_duration(limit * scenario.T)}): shorten the horizon or raise --max-samples"
        )


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def _simulate(k: float, scenario):
    """The simulation the rig is compared with; bad input if it has no finite answer."""
    try:
        return simulate(k, scenario)
    except ValueError:
        raise InputError(
            f"the simulation at K = {k:g} N/m, xd = {float(scenario.xd):g} rad is not finite "
            f"(with T = {scenario.T:g} s the forward-Euler rollout is unstable past a certain K, "
            "and extreme gains overflow it): there is nothing to compare the rig with"
        ) from None


def _check_in_range(sim, info) -> None:
    """A simulated response outside the rig's angle range is not one to compare the rig with."""
    low, high = sim.trajectory.angle.min(), sim.trajectory.angle.max()
    if low < info.angle_min or high > info.angle_max:
        raise InputError(
            f"the simulation at K = {sim.k:g} N/m spans [{low:.3g}, {high:.3g}] rad, "
            f"outside the rig's range [{info.angle_min:g}, {info.angle_max:g}] rad, where the rig "
            "would fault (a K past the forward-Euler stability bound for this T does this)"
        )


class NotStarted(RunFailed):
    """Stopped by a signal before the rig was driven: nothing was written."""


def run(args, signals: Signals | None = None) -> tuple[int, dict]:
    """The whole validation; returns (exit code, the validate.json object).

    Raises InputError for bad input (nothing driven, nothing left in --out) and NotStarted for a
    signal before the run started.
    """
    signals = signals or Signals()
    k = float(args.spring_k)
    load = None if args.load_kg is None else {"M": args.load_kg}
    scenario = check_rig_reading(scenario_from_args(args, load, spring_k=k), "the rig's firmware")
    xds = args.xd if args.xd else [float(scenario.xd)]
    _check_work(scenario, xds, args.repeats, args.max_samples)
    out = RunDir(args.out, args.overwrite)
    out.check()
    mode = P.Mode.HOST if args.mode == "host" else P.Mode.RIG
    valve = _valve.load(args.valve_map, float(scenario.u_max))
    bound = W.CONFIG_BOUNDS["watchdog_s"]
    if args.watchdog is not None and not bound.lo <= args.watchdog <= bound.hi:
        raise InputError(
            f"--watchdog {args.watchdog:g} s is outside [{bound.lo:g}, {bound.hi:g}] s"
        )
    # Simulate first: a K with no finite simulation is bad input, and the jit compile must not
    # stall the rig's 35 ms loop later.
    sims = {xd: _simulate(k, scenario.replace(xd=xd)) for xd in xds}
    if signals.first():
        raise NotStarted(f"interrupted ({signals.first()}) before the run started")
    link = open_link(args.port, args.baud)
    timeouts = Timeouts(args.handshake_timeout, 1.0, args.sample_timeout, args.rest_timeout)
    exp = Experiment(
        link,
        timeouts,
        max_lost=args.max_lost,
        interrupted=signals.first,
        watchdog_s=args.watchdog,
        valve=valve,
    )
    try:
        if signals.first():
            raise Interrupted(f"interrupted ({signals.first()})")
        info = exp.handshake()
        if abs(info.period_us * 1e-6 - scenario.T) > 1e-9:
            raise InputError(
                f"the rig samples every {info.period_us} us but the scenario has T = {scenario.T} s"
            )
        for xd, sim in sims.items():  # the rig's limits, for every target, before the first step
            exp.config(scenario.replace(xd=xd), k, 1, mode)
            _check_in_range(sim, info)
        log = out.claim()
    except BaseException as exc:
        if exp.info is not None:
            exp.vent()
        link.close()
        if isinstance(exc, Interrupted):
            raise NotStarted(f"{exc} before the run started") from None
        raise
    report: dict = {
        "status": "running",
        "port": args.port,
        "k": k,
        "mode": args.mode,
        "targets": xds,
        "repeats": args.repeats,
        "scenario": scenario.to_dict(),
        "versions": {
            "pamjax": _pamjax_version(),
            "protocol_host": P.PROTOCOL_VERSION,
            "protocol_rig": exp.rig_version,
            "firmware": f"{info.fw_major}.{info.fw_minor}.{info.fw_patch}",
        },
        "rig": P.describe(info),
        "watchdog_s": exp.config(scenario, k, 1, mode).watchdog_s,
        "valve_map": {"name": args.valve_map, "coeffs": list(valve)},
    }
    code, reason, bad_input = 0, None, None
    started = time.monotonic()
    try:
        for step, xd in enumerate(xds):
            for repeat in range(args.repeats):
                exp.run_step(scenario.replace(xd=xd), k, log.write, step, repeat, mode)
    except (RunFailed, KeyboardInterrupt) as exc:
        code, reason = 1, "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc)
    except InputError as exc:  # the rig rejected a CONFIG
        code, reason, bad_input = 1, f"{exc} (after {log.rows} samples were logged)", exc
    finally:
        exp.vent()  # signals that arrive from here on are recorded, not acted on
        log.close()
        link.close()
    if bad_input is not None and not log.rows:  # nothing happened: leave --out as it was
        log.path.unlink()
        raise bad_input
    runs = [r.log() for r in exp.records]
    if code and runs and not runs[-1].complete:
        last = runs[-1]
        reason += (
            f"; stopped in step {last.step}, repeat {last.repeat}, after {len(last.t)} of "
            f"{last.n_expected} samples"
        )
    report["status"] = "ok" if code == 0 else "aborted"
    report["reason"] = reason
    report["vent"] = {
        "attempted": exp.vent_attempted,
        "sent": exp.vent_sent,
        "acknowledged": exp.vent_acked,
    }
    report["link"] = {
        **link.stats(),
        "lost_samples": exp.lost_samples,
        "last_error": link.last_error,
    }
    report["timing"] = {
        "wall_s": time.monotonic() - started,
        "rig_sample_interval": timing_stats([r.rig_dt_ms for r in runs]),
        "host_arrival_interval": timing_stats([r.host_dt_ms for r in runs]),
        "host_late_samples": int(sum(r.host_late for r in runs)),
    }
    # Each run against the simulation from its own start (the rig is vented: no loop to stall).
    run_sims = [_from_start(k, scenario, r) for r in runs]
    alpha = float(scenario.alpha)
    report["runs"] = [run_entry(r, s, alpha) for r, s in zip(runs, run_sims, strict=True)]
    report["summary"] = summary(report["runs"], xds)
    return code, _write_outputs(out, report, runs, run_sims, k, scenario, signals)


def _from_start(k: float, scenario, r):
    """The simulation of run `r`'s target from its start state; None without one."""
    if r.start is None:
        return None
    x1_0, x2_0 = r.start
    try:
        return simulate(k, scenario.replace(xd=r.xd, x1_0=x1_0, x2_0=x2_0))
    except (ValueError, InputError):
        return None


def _write_outputs(out: RunDir, report: dict, runs, run_sims, k, scenario, signals) -> dict:
    """The plot, then report.md and validate.json, which name every signal received until then
    (one that arrives during these writes is only named on stderr)."""
    try:
        if any(len(r.t) for r in runs):
            _plot(runs, run_sims, k, scenario, out.path / "rig_vs_sim.png")
        report = jsonable({**report, "signals": list(signals.received)})
        out.write("report.md", markdown(report, k))
        out.write("validate.json", to_json(report, indent=2) + "\n")
        return report
    except OSError as exc:
        raise RunFailed(
            f"cannot write the results to {out.path}: {exc.strerror or exc} (rig.csv keeps the "
            "samples)"
        ) from None


def _pamjax_version() -> str:
    from .. import __version__

    return __version__


def _plot(runs, run_sims, k: float, scenario, path) -> None:
    """Fig 6 style: each run (solid) and its simulation from the same start (dashed), one colour
    per target; angle and pressure (the rig's logged command against the simulated one)."""
    from .. import plots

    colors = {xd: f"C{i}" for i, xd in enumerate(dict.fromkeys(r.xd for r in runs))}
    curves = []
    for r, sim in zip(runs, run_sims, strict=True):
        first, color = r.repeat == 0, colors[r.xd]
        if sim is not None:
            label = f"simulation, xd = {r.xd:g}" if first else None
            curves.append((label, sim.trajectory, {"color": color, "ls": "--"}))
        curves.append((f"rig, xd = {r.xd:g}" if first else None, r, {"color": color}))
    title = f"Rig vs simulation, K = {k:g} N/m"
    plots.plot_step_responses(curves, scenario, path, title=title, targets=list(colors))


def _abort_message(report: dict, out: str, signals: Signals) -> str:
    text = f"validate: run aborted: {report['reason']}"
    stopped_by_signal = report["reason"].startswith("interrupted")
    later = signals.received[1:] if stopped_by_signal else signals.received
    if later:
        text += (
            f"; then {', '.join(later)} during the shutdown, held until the valve was vented "
            "and the files were written"
        )
    vent = report["vent"]
    text += f"; valve vented: {vent['sent']} (acknowledged: {vent['acknowledged']})"
    return text + f"; partial log in {Path(out) / 'rig.csv'}, why in validate.json"


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 1 run failed/aborted, 2 bad input)."""
    with Signals() as signals:
        try:
            args = build_parser().parse_args(argv)
            code, report = run(args, signals)
        except InputError as exc:
            print(f"validate: error: {exc}", file=sys.stderr)
            return 2
        except (NotStarted, KeyboardInterrupt) as exc:
            why = str(exc) if isinstance(exc, NotStarted) else "interrupted before the run started"
            print(f"validate: {why}; nothing was written", file=sys.stderr)
            return 1
        except RunFailed as exc:  # the results could not be written
            print(f"validate: run failed: {exc}", file=sys.stderr)
            return 1
        if code:
            print(_abort_message(report, args.out, signals), file=sys.stderr)
        try:
            if args.json:
                print(to_json(report))
            elif code == 0:
                print((Path(args.out) / "report.md").read_text())
        except BrokenPipeError:  # `validate ... | head`: the files are written; nothing to add
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return code


if __name__ == "__main__":
    sys.exit(main())
