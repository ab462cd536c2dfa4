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

The workflow is `pamjax.hardware._validate`'s; this module reads the options into its `Request`.
`pamjax/validate.py` is the shim that keeps the module path.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .._errors import InputError, RunFailed
from .._output import to_json
from .._signals import Signals
from ..hardware._experiment import Timeouts
from ..hardware._validate import MAX_SAMPLES, NotStarted, Request, validate
from ._common import (
    Parser,
    add_scenario_options,
    finite_float,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    scenario_from_args,
    timeout_seconds,
)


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
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    add_scenario_options(p)
    p.add_argument("--baud", type=positive_int, default=115200)
    p.add_argument("--handshake-timeout", type=timeout_seconds, default=3.0, metavar="S")
    p.add_argument("--sample-timeout", type=timeout_seconds, default=1.0, metavar="S")
    p.add_argument("--rest-timeout", type=timeout_seconds, default=20.0, metavar="S")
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


def run(args, signals: Signals | None = None) -> tuple[int, dict]:
    """The validation the parsed options `args` ask for (`hardware._validate.validate`); returns
    (exit code, the validate.json object)."""
    load = None if args.load_kg is None else {"M": args.load_kg}
    scenario = scenario_from_args(args, load, spring_k=args.spring_k)
    request = Request(
        port=args.port,
        k=args.spring_k,
        out=args.out,
        targets=tuple(args.xd or ()),
        repeats=args.repeats,
        mode=args.mode,
        overwrite=args.overwrite,
        baud=args.baud,
        timeouts=Timeouts(args.handshake_timeout, 1.0, args.sample_timeout, args.rest_timeout),
        max_lost=args.max_lost,
        max_samples=args.max_samples,
    )
    return validate(scenario, request, signals)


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
