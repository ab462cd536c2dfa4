"""`pamjax sensitivity`: Tables VI-VII (eq 23), optionally with the implicit-function result."""

from __future__ import annotations

import sys

from .. import _limits as limits
from .._defaults import SENSITIVITY_METHODS
from .._errors import InputError
from .._paper_values import TABLE_VI_DELTAS, TABLE_VII
from ..model._scenario import Scenario
from ._common import (
    add_mode_option,
    add_seed_option,
    add_values_option,
    emit,
    finite_float,
    positive_int,
)


def register(sub, common) -> None:
    what = "eq 23 / Tables VI-VII: shift of the optimal K per PAM coefficient"
    p = sub.add_parser("sensitivity", parents=[common], help=what)
    add_mode_option(p, "matched", "eq 23 asks how K* moves with the muscle it is designed for")
    p.add_argument(
        "--method", choices=SENSITIVITY_METHODS, default="grid", help="how K* is re-found"
    )
    names = tuple(TABLE_VII)  # the coefficients of Table VII, in its order
    params = f"coefficients to perturb (default {' '.join(names)})"
    add_values_option(p, "--params", str, names, "NAME", params)
    deltas = "perturbations in the coefficient's unit (default 20 10 -10 -20)"
    add_values_option(p, "--deltas", finite_float, TABLE_VI_DELTAS, "D", deltas)
    p.add_argument("--relative", action="store_true", help="read --deltas as %% of nominal")
    p.add_argument(
        "--grid-points",
        type=positive_int,
        default=limits.GRID_POINTS,
        metavar="N",
        help=f"log grid over 10..10000 N/m for method grid (default {limits.GRID_POINTS})",
    )
    p.add_argument(
        "--implicit",
        action="store_true",
        help="add dK*/dtheta by the implicit function theorem (smoothed cost)",
    )
    p.add_argument(
        "--smoothing",
        type=finite_float,
        default=None,
        metavar="EPS",
        help="smoothing width for --implicit (default: scenario's, else 0.01)",
    )
    add_seed_option(p, "the random walk of --method gdm")
    p.set_defaults(handler=run_sensitivity)


def run_sensitivity(args, scenario: Scenario):
    if args.grid_points < 3:
        raise InputError(f"--grid-points must be >= 3, got {args.grid_points}")
    from ..analysis._implicit import implicit_sensitivity
    from ..analysis._sensitivity import sensitivity_table
    from ..optimize._grid import k_grid

    if scenario.model is not None and args.mode == "matched":
        emit(
            "pamjax: note: matched mode redesigns the controller for the plant's own muscle, so"
            " its nominal K* is not that of the scenario's [model]; --mode mismatch keeps it",
            sys.stderr,
        )
    result = sensitivity_table(
        scenario,
        mode=args.mode,
        method=args.method,
        deltas=args.deltas,
        params=args.params,
        relative=args.relative,
        ks=k_grid(args.grid_points),
        gdm_options={"seed": args.seed},
    )
    if result.notes:
        emit("pamjax: warning: perturbations: " + "; ".join(result.notes), sys.stderr)
    data, text = result.to_dict(), result.text()
    if args.implicit:
        imp = implicit_sensitivity(
            scenario, result.k_opt, args.params, mode=args.mode, smoothing=args.smoothing
        )
        data["implicit"] = imp.to_dict()
        lines = [
            f"implicit function theorem (smoothing {imp.smoothing:g}): K* = {imp.k_opt:.2f}"
            f" N/m on the smoothed cost{'' if imp.minimum else ' (NOT a minimum)'}",
        ]
        for row in result.rows:
            d = imp.dk_dtheta[row.param]
            lines.append(
                f"{row.param:>6} dK*/dtheta {d:+10.3f}   |.| {abs(d):8.3f}"
                f"   eq 23 S {row.sensitivity:8.3f}"
            )
        text += "\n" + "\n".join(lines)
    return data, text
