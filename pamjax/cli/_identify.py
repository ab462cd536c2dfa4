"""`pamjax identify LOG.csv`: fit PAM coefficients to a recorded step response (autodiff)."""

from __future__ import annotations

import json
from pathlib import Path

from .._config import dumps_toml
from .._errors import InputError
from .._identify import IDENTIFIABLE, identify
from .._scenario import Scenario
from ._common import output_file, positive_float, positive_int, write_output


def register(sub, common) -> None:
    p = sub.add_parser(
        "identify",
        parents=[common],
        help="fit F0 F1 K0 K1 B0 B1 to a validate log (rig.csv) by autodiff",
    )
    p.add_argument(
        "log", metavar="LOG.csv", help="the rig.csv written by python -m pamjax.validate"
    )
    p.add_argument(
        "--k",
        type=positive_float,
        metavar="K",
        help="spring constant of the log (N/m); default: from validate.json beside the log",
    )
    p.add_argument("--params", default=",".join(IDENTIFIABLE), metavar="P1,P2,...",
                   help=f"coefficients to fit (default {','.join(IDENTIFIABLE)})")  # fmt: skip
    p.add_argument("--iterations", type=positive_int, default=50, help="Levenberg-Marquardt steps")
    p.add_argument("--optimize", action="store_true", help="re-optimise K for the fitted muscle")
    p.add_argument(
        "--toml",
        type=output_file(formats=("toml",)),
        metavar="FILE.toml",
        help="write the fitted scenario (for --config)",
    )
    p.set_defaults(handler=run_identify)


def _spring_k(args) -> float:
    if args.k is not None:
        return args.k
    meta = Path(args.log).with_name("validate.json")
    try:
        return float(json.loads(meta.read_text())["k"])
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"give --k: no readable validate.json with k beside {args.log}") from None


def run_identify(args, scenario: Scenario):
    from ..hardware._log import read_csv, runs_from_log

    try:
        columns = read_csv(args.log)
    except FileNotFoundError:
        raise InputError(f"log not found: {args.log}") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read log {args.log}: {exc}") from None
    names = tuple(n.strip() for n in args.params.split(",") if n.strip())
    k = _spring_k(args)
    runs = runs_from_log(columns)
    result = identify(runs, scenario, k, names, iterations=args.iterations)
    data = {"log": str(args.log), "k": k, "runs": int(runs.angle.shape[0]),
            "samples": int(runs.mask.sum()), **result.to_dict()}  # fmt: skip
    lines = [f"identified from {data['runs']} run(s), {data['samples']} samples, K = {k:g} N/m"]
    for n in names:
        std = result.std[n]
        pm = "" if std is None else f" ± {std:.3g}"
        lines.append(f"  {n:>3} = {result.fitted[n]:.6g}{pm}   (was {result.initial[n]:.6g})")
    lines.append(f"  angle rms {result.rms_initial:.4g} -> {result.rms_fitted:.4g} rad")
    if args.optimize:
        from ..optimize._grid import grid_search

        grid = grid_search(result.scenario)
        data["k_opt"] = {"k_opt": float(grid.k_opt), "cost": float(grid.cost)}
        lines.append(f"  optimal K for the fitted muscle: {float(grid.k_opt):.6g} N/m")
    if args.toml:
        text = dumps_toml(result.scenario)
        write_output(args.toml, lambda: Path(args.toml).write_text(text))
        lines.append(f"  fitted scenario written to {args.toml}")
    return data, "\n".join(lines)
