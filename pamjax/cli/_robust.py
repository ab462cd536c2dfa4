"""`pamjax optimize --robust`: the options and the handler, for the `optimize` subcommand to use.

`add_robust_arguments(parser)` adds `--robust`, `--samples`, `--quantile`, `--dist`,
`--tolerance-mode` (and `--seed` if the parser has none); `run_robust(args, scenario)` returns
`(json_dict, text)` shaped like `optimize --json` (`method`, `runs`, `best`) plus `robust`; `cost`
there is the objective (mean or quantile of eq 21 over the samples, rad).
"""

from __future__ import annotations

import sys

from .._distributions import parse_spec
from .._errors import InputError
from .._robust import robust_optimum
from .._scenario import Scenario
from ._args import finite_float, positive_int
from ._sweep import add_dist_arguments


def add_robust_arguments(parser) -> None:
    group = parser.add_argument_group("robust design (--robust)")
    group.add_argument(
        "--robust",
        action="store_true",
        help="minimise the expected cost (or --quantile) over muscle tolerances",
    )
    group.add_argument(
        "--samples",
        type=positive_int,
        default=1000,
        metavar="N",
        help="tolerance samples for --robust (default 1000)",
    )
    group.add_argument(
        "--quantile",
        type=finite_float,
        default=None,
        metavar="Q",
        help="minimise this quantile (0 < Q < 1) instead of the mean",
    )
    add_dist_arguments(group)
    if "--seed" not in parser._option_string_actions:
        group.add_argument("--seed", type=int, default=0, metavar="S", help="PRNG seed")


def run_robust(args, scenario: Scenario):
    seed = getattr(args, "seed", 0) or 0
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    if args.quantile is not None and not 0 < args.quantile < 1:
        raise InputError(f"--quantile must be in (0, 1), got {args.quantile}")
    result = robust_optimum(
        scenario,
        args.samples,
        seed,
        quantile=args.quantile,
        spec=parse_spec(args.dist),
        mode=args.tolerance_mode,
        progress=sys.stderr.isatty(),
    )
    robust = result.to_dict()
    run = {
        "k_start": None,
        "k_opt": result.k_robust,
        "cost": result.objective,
        "iterations": int(result.ks.size),  # K values judged over all samples
    }
    data = {
        "method": "robust-grid",
        "runs": [run],
        "best": {"k_opt": result.k_robust, "cost": result.objective},
        "robust": robust,
    }
    return data, result.text()
