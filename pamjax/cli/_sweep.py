"""`pamjax sweep`: Monte Carlo tolerance sweep, sharded over every device JAX sees."""

from __future__ import annotations

from ..model._scenario import Scenario
from ._common import (
    add_mode_option,
    add_plot_option,
    add_seed_option,
    positive_float,
    positive_int,
    write_output,
)


def add_dist_arguments(p) -> None:
    """--dist and --mode (matched or mismatch, default mismatch), shared by `sweep` and
    `optimize --robust`."""
    p.add_argument(
        "--dist",
        action="append",
        default=[],
        metavar="NAME=KIND:W[%]",
        help="vary a field: uniform half-width or normal sigma, in its unit or %% of nominal"
        " (repeatable; default K0 K1 B0 B1 F0 F1 each uniform:10%%)",
    )
    add_mode_option(p, "mismatch", "tolerances of a joint whose controller is tuned once")


def dist_options(args) -> dict:
    """The keywords that `add_dist_arguments`' options give `sweep` and `robust_optimum`."""
    from ..analysis._distributions import parse_spec

    return {"spec": parse_spec(args.dist), "mode": args.mode, "progress": True}


def register(sub, common) -> None:
    p = sub.add_parser(
        "sweep", parents=[common], help="Monte Carlo over muscle tolerances: cost at K, optimal K"
    )
    p.add_argument(
        "--samples", type=positive_int, required=True, metavar="N", help="Monte Carlo samples"
    )
    add_seed_option(p, "the samples (default 0)")
    p.add_argument(
        "--k",
        type=positive_float,
        metavar="K",
        help="spring constant (N/m) to judge; default the nominal optimum",
    )
    add_dist_arguments(p)
    p.add_argument(
        "--optimum",
        action="store_true",
        default=None,
        help="also re-find K* per sample (default only when --k is not given)",
    )
    p.add_argument(
        "--no-optimum", dest="optimum", action="store_false", help="skip the per-sample K*"
    )
    p.add_argument(
        "--chunk",
        type=positive_int,
        default=8192,
        metavar="N",
        help="samples per batch over all devices (bounds memory; default 8192)",
    )
    p.add_argument(
        "--no-keep-samples",
        dest="keep_samples",
        action="store_false",
        help="streaming statistics only (no quantiles; host memory independent of N)",
    )
    add_plot_option(p, "sweep.png", "histograms of the cost and of K*")
    p.set_defaults(handler=run_sweep)


def run_sweep(args, scenario: Scenario):
    from ..analysis._sweep import sweep

    result = sweep(
        scenario,
        args.samples,
        args.seed,
        k=args.k,
        chunk=args.chunk,
        optimum=args.optimum,
        keep_samples=args.keep_samples,
        **dist_options(args),
    )
    text, data = result.text(), result.to_dict()
    if args.plot:
        from ..plots import plot_sweep

        data["plot"] = str(write_output("the plot", lambda: plot_sweep(result, args.plot)))
        text += f"\nplot written to {data['plot']}"
    return data, text
