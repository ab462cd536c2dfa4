"""`python -m pamjax.hardware.valve`: the valve map from a bench calibration, and loading it.

    python -m pamjax.hardware.valve fit BENCH.csv --u-max 200 --out valve.json [--json]
    python -m pamjax.hardware.valve load --port P --map valve.json [--preset/--config/--set]

`fit` reads bench points (a CSV with columns `pwm` and `pressure_kpa`: the PWM count applied and
the pressure a gauge showed once it settled), fits the cubic Y(P) of the rig's valve map, checks
it as the rig will (monotonic over [0, u_max], within the PWM range) and writes
`{"coeffs": [c0, c1, c2, c3], ...}` with the fit's residuals in counts. `load` sends the map to
the rig in a CONFIG of the scenario, without arming, and reads back the PWM the rig now drives at
0 kPa (a gauge on the regulator's output must show 0). Pass the file to `validate --valve-map`.

Exit codes: 0 done; 1 the rig did not take the map; 2 bad input (a bench file that is not one,
too few points, a map the rig would refuse), one line on stderr.
"""

from __future__ import annotations

import csv
from pathlib import Path

from .._errors import InputError
from .._output import to_json, write_whole
from ..hardware import _bringup, _valve
from ..hardware._link import open_link
from ._common import (
    Parser,
    add_scenario_options,
    emit,
    exit_code,
    positive_float,
    scenario_from_args,
)

MAX_BENCH_BYTES = 1 << 20


def build_parser() -> Parser:
    p = Parser(prog="python -m pamjax.hardware.valve", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    fit = sub.add_parser("fit", help="fit the map to bench points")
    fit.add_argument("bench", metavar="BENCH.csv", help="columns pwm, pressure_kpa")
    fit.add_argument("--u-max", type=positive_float, required=True, help="valve limit (kPa)")
    fit.add_argument("--out", required=True, metavar="MAP.json", help="where the map goes")
    fit.add_argument("--json", action="store_true", help="print the fit as JSON")
    load = sub.add_parser("load", help="send the map to the rig (not armed) and check it")
    load.add_argument("--port", required=True, help="serial port or pyserial URL")
    load.add_argument("--map", required=True, metavar="MAP", help="linear, paper or a JSON file")
    add_scenario_options(load)
    return p


def _bench(path: Path) -> tuple[list[float], list[float]]:
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    if path.stat().st_size > MAX_BENCH_BYTES:
        raise InputError(f"{path}: larger than 1 MiB, not a bench log")
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.DictReader(fh))
        pwm = [float(r["pwm"]) for r in rows]
        pressure = [float(r["pressure_kpa"]) for r in rows]
    except (KeyError, TypeError) as exc:
        raise InputError(f"{path}: needs columns pwm and pressure_kpa ({exc})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a CSV of numbers ({exc})") from None
    return pwm, pressure


def _fit(args) -> int:
    pwm, pressure = _bench(Path(args.bench))
    result = _valve.fit(pwm, pressure, args.u_max)
    result["pwm_at_zero"] = _valve.valve_pwm(result["coeffs"], 0.0)
    try:
        text = to_json(result, indent=2) + "\n"
        write_whole(args.out, lambda tmp: tmp.write_text(text))
    except OSError as exc:
        raise InputError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    if args.json:
        emit(to_json(result))
    else:
        emit(
            f"valve map from {result['points']} points: rms {result['rms_counts']:.3g} counts, "
            f"max {result['max_counts']:.3g}; PWM {result['pwm_at_zero']} at 0 kPa; "
            f"written to {args.out}"
        )
    return 0


def _load(args) -> int:
    scenario = scenario_from_args(args)
    coeffs = _valve.load(args.map, float(scenario.u_max))
    link = open_link(args.port)
    try:
        info = _bringup.load_valve_map(link, scenario, coeffs)
    finally:
        link.close()
    emit(f"the rig took valve map {args.map}: it drives PWM {info.pwm_at_zero:g} at 0 kPa")
    return 0


def main(argv=None) -> int:
    def run() -> int:
        args = build_parser().parse_args(argv)
        return _fit(args) if args.command == "fit" else _load(args)

    return exit_code("valve", run)
