"""`pamjax optimize`: gdm | grid | adam | sgd, multi-variable `--design`, and `--robust`.

Every method prints the same JSON: `method`, `runs` (one per start: `k_start`, `k_opt`, `cost`,
`iterations`, plus the method's own fields) and `best`. `--robust` minimises the mean (or
`--quantile`) of eq 21 over muscle tolerances instead (`pamjax.robust_optimum`); its `cost` is
that objective, and the whole result is under `robust`. `--springs K1 K2 ...` chooses among
catalogue springs instead (`cli._springs`); a continuous optimum on a cliff's edge of the landscape
gets one warning line on stderr.
"""

from __future__ import annotations

import sys
import time

from .. import _limits as limits
from .._errors import InputError
from .._paper_values import (
    TABLE_III_COST,
    TABLE_III_K_OPT,
    TABLE_III_MAX_ITERATIONS,
    TABLE_III_STARTS,
)
from ..model._ranges import check_spring
from ..model._scenario import Scenario
from ._common import (
    add_plot_option,
    add_seed_option,
    add_values_option,
    finite_float,
    positive_float,
    positive_int,
    write_output,
)
from ._sweep import add_dist_arguments, dist_options

METHODS = ("gdm", "grid", "adam", "sgd")


def register(sub, common) -> None:
    p = sub.add_parser("optimize", parents=[common], help="find the optimal spring constant K*")
    p.add_argument("--method", choices=METHODS, default="gdm", help="default: gdm (the paper's)")
    starts = "initial K in N/m (default: Table III's 10 100 2000 5000 10000)"
    add_values_option(p, "--starts", finite_float, TABLE_III_STARTS, "K", starts)
    p.add_argument("--grad", choices=("fdm", "autodiff"), default="fdm", help="gdm's gradient")
    add_seed_option(p, "the random walk (and of --robust's samples)")
    p.add_argument("--max-iter", type=positive_int, default=3000, help="gdm iteration budget")
    p.add_argument(
        "--walk",
        choices=("vns", "literal"),
        default="vns",
        help="gdm's random walk: pamjax's schedule (default) or the paper's read literally",
    )
    p.add_argument("--steps", type=positive_int, default=300, help="adam/sgd iterations")
    p.add_argument(
        "--grid-points", type=positive_int, default=limits.GRID_POINTS, help="grid size (log K)"
    )
    p.add_argument(
        "--design",
        default="k",
        metavar="k[,FIELD...]",
        help="optimise K with other fields, e.g. k,FL (adam/sgd only)",
    )
    add_plot_option(p, "optimize.png", "convergence + landscape with run paths (or J(K))")
    springs = "choose among these catalogue springs (N/m), each with its band (--samples draws)"
    p.add_argument("--springs", nargs="+", type=positive_float, metavar="K", help=springs)
    add_robust_arguments(p)
    p.set_defaults(handler=run_optimize)


def _progress(message: str) -> None:
    print(f"pamjax optimize: {message}", file=sys.stderr, flush=True)


def run_optimize(args, scenario: Scenario):
    if args.springs:
        from ._springs import run_springs

        return run_springs(args, scenario)
    if args.robust:
        return run_robust(args, scenario)
    from ..model._cost import is_penalty
    from ..optimize._design import parse_design

    try:
        design = parse_design(args.design)
    except ValueError as exc:
        raise InputError(f"--design: {exc}") from None
    if design != ("k",) and args.method not in ("adam", "sgd"):
        raise InputError(f"--design {args.design} needs --method adam or sgd")
    if args.method in ("adam", "sgd") and not all(k > 0 for k in args.starts):
        raise InputError(f"--method {args.method} needs every start K > 0 (it works on log K)")
    _check_request(args, scenario, design)
    t0 = time.perf_counter()
    what = f"{len(args.starts)} start(s)" if args.method != "grid" else f"{args.grid_points} K"
    _progress(f"{args.method} over {what}: compiling and running (one jitted call)...")
    if args.method == "grid":
        data, paths, landscape = _run_grid(args, scenario)
    elif args.method == "gdm":
        data, paths, landscape = _run_gdm(args, scenario)
    else:
        data, paths, landscape = _run_optax(args, scenario, design)
    _progress(f"done in {time.perf_counter() - t0:.2f} s")
    runs = data["runs"]
    for r in runs:
        if is_penalty(r["cost"]):
            raise InputError(
                f"the run from K = {r['k_start']} N/m ended at K = {r['k_opt']:g} N/m, where eq 21"
                " has its penalty, not a cost (K0 + K <= 0)"
            )
    best = min(runs, key=lambda r: r["cost"])
    data["best"] = {"k_opt": best["k_opt"], "cost": best["cost"]}
    if "opt" in best:
        data["best"]["opt"] = best["opt"]
    if design == ("k",):
        from ._springs import warn_if_on_cliff

        warn_if_on_cliff(best["k_opt"], scenario)
    if args.plot:
        from ..plots import plot_optimization

        if landscape is None:
            from ..optimize import grid_search

            g = grid_search(scenario, n=2001)
            landscape = (g.ks, g.costs)
        title = f"pamjax optimize --method {args.method}"

        def plot():
            return plot_optimization(paths, landscape, args.plot, title=title)

        data["plot"] = str(write_output("the plot", plot))
    return data, _text(data, args)


def _check_request(args, scenario: Scenario, design) -> None:
    """Before the run: the work fits the budget, and every start is a feasible spring (K > 0,
    K0 + K > 0: `model._ranges.check_spring`) with a stable rollout (a start past the
    forward-Euler bound would be returned as K* with no cost)."""
    import jax.numpy as jnp

    from ..model._cost import costs_at
    from ..model._stability import check_stable

    n = scenario.n_steps
    if args.method == "grid":
        limits.check(limits.grid_work(args.grid_points, n))
        return
    if args.method == "gdm":
        limits.check(limits.gdm_work(len(args.starts), args.max_iter, n))
    else:
        limits.check(limits.optax_work(len(args.starts), args.steps, n, len(design)))
    for k in args.starts:
        check_spring(k, scenario, "--starts: K")
    starts = jnp.asarray(args.starts, float)
    check_stable(starts, costs_at(starts, scenario), scenario, "--starts: ")


def _run_grid(args, scenario):
    from ..optimize import grid_search

    g = grid_search(scenario, n=args.grid_points)
    run = {"k_start": None, "k_opt": g.k_opt, "cost": g.cost, "iterations": int(g.ks.size)}
    data = {"method": "grid", "runs": [run], "grid": {"n": int(g.ks.size), "k_min": float(g.ks[0]),
            "k_max": float(g.ks[-1]), "spacing": "log"}}  # fmt: skip
    return data, [], (g.ks, g.costs)


def _runs(r, **extra) -> list[dict]:
    """One `runs[]` row per start of a batched result `r`: the JSON contract's four fields, then
    `extra` (name -> per-start array) as plain Python numbers."""
    rows = []
    for i in range(r.k_start.size):
        row = {
            "k_start": float(r.k_start[i]),
            "k_opt": float(r.k_opt[i]),
            "cost": float(r.cost[i]),
            "iterations": int(r.iterations[i]),
        }
        row.update({name: values[i].item() for name, values in extra.items()})
        rows.append(row)
    return rows


def _paths(r) -> list[tuple]:
    """(label, K history, cost history) per start, for `plots.plot_optimization`."""
    return [
        (f"start {r.k_start[i]:g}", r.k_history[i], r.cost_history[i])
        for i in range(r.k_start.size)
    ]


def _run_gdm(args, scenario):
    from ..optimize._gdm import LITERAL_WALK, gdm_multistart

    walk = LITERAL_WALK if args.walk == "literal" else {}
    r = gdm_multistart(
        scenario, args.starts, grad=args.grad, seed=args.seed, max_iter=args.max_iter, **walk
    )
    runs, paths = _runs(r, walks=r.walks), _paths(r)
    data = {
        "method": "gdm",
        "grad": args.grad,
        "seed": args.seed,
        "max_iter": args.max_iter,
        "walk": args.walk,
        "runs": runs,
        "paper": {
            "iterations": f"within {TABLE_III_MAX_ITERATIONS}",
            "k_opt": list(TABLE_III_K_OPT),
            "cost": TABLE_III_COST,
        },
    }
    return data, paths, None


def _run_optax(args, scenario, design):
    if design == ("k",):
        from ..optimize._optax import optax_optimize

        r = optax_optimize(scenario, args.starts, optimizer=args.method, steps=args.steps)
        runs, paths = _runs(r, smoothed_cost=r.smoothed_cost), _paths(r)
    else:
        from ..optimize._design import design_optimize

        d = design_optimize(scenario, design, args.starts, optimizer=args.method, steps=args.steps)
        runs = [
            {
                "k_start": float(d.start["k"][i]),
                "k_opt": float(d.opt["k"][i]),
                "cost": float(d.cost[i]),
                "iterations": int(d.iterations[i]),
                "start": {n: float(d.start[n][i]) for n in d.names},
                "opt": {n: float(d.opt[n][i]) for n in d.names},
            }
            for i in range(d.cost.size)
        ]
        paths = []
    from ..optimize._optax import DEFAULT_SMOOTHING

    smoothing = scenario.smoothing or DEFAULT_SMOOTHING
    data = {"method": args.method, "design": list(design), "steps": args.steps,
            "smoothing": smoothing, "runs": runs}  # fmt: skip
    return data, paths, None


def _text(data, args) -> str:
    lines = [f"method {data['method']}" + (f" (grad {data['grad']})" if "grad" in data else "")]
    for r in data["runs"]:
        start = "grid" if r["k_start"] is None else f"{r['k_start']:g}"
        extra = ""
        if "opt" in r:
            extra = "  " + " ".join(f"{n}={v:.4g}" for n, v in r["opt"].items())
        lines.append(
            f"  start {start:>8}  K* = {r['k_opt']:10.4f} N/m  cost = {r['cost']:.6g} rad"
            f"  iterations {r['iterations']}{extra}"
        )
    b = data["best"]
    lines.append(f"best: K* = {b['k_opt']:.4f} N/m, cost = {b['cost']:.6g} rad")
    if data["method"] == "gdm":
        lines.append(
            f"paper (Table III): K* {min(TABLE_III_K_OPT):g}-{max(TABLE_III_K_OPT):g} N/m, cost"
            f" {TABLE_III_COST:g} rad, within {TABLE_III_MAX_ITERATIONS} iterations"
        )
    if args.plot:
        lines.append(f"plot written to {data['plot']}")
    return "\n".join(lines)


def add_robust_arguments(parser) -> None:
    """`--robust`, `--samples`, `--quantile`, `--dist` and `--mode` (the parser's
    `--seed` seeds the tolerance samples)."""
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
        help="tolerance samples for --robust, draws for --springs (default 1000)",
    )
    group.add_argument(
        "--quantile",
        type=finite_float,
        default=None,
        metavar="Q",
        help="minimise this quantile (0 < Q < 1) instead of the mean",
    )
    add_dist_arguments(group)


def run_robust(args, scenario: Scenario):
    """`(json_dict, text)` shaped like `optimize --json` (`method`, `runs`, `best`) plus `robust`;
    `cost` there is the objective (mean or quantile of eq 21 over the samples, rad)."""
    if args.quantile is not None and not 0 < args.quantile < 1:
        raise InputError(f"--quantile must be in (0, 1), got {args.quantile}")
    from ..analysis._robust import robust_optimum

    options = dist_options(args)
    result = robust_optimum(scenario, args.samples, args.seed, args.quantile, **options)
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
        "robust": result.to_dict(),
    }
    text = result.text()
    if args.plot:
        from ..plots import plot_robust

        data["plot"] = str(write_output("the plot", lambda: plot_robust(result, args.plot)))
        text += f"\nplot written to {data['plot']}"
    return data, text
