"""`pamjax grad-check`: autodiff against eq 22's central FDM over a K grid (`pamjax.grad_check`)."""

from __future__ import annotations

from .._defaults import FDM_REL_STEP
from ..model._scenario import Scenario
from ._common import add_plot_option, positive_float, positive_int, write_output


def register(sub, common) -> None:
    p = sub.add_parser(
        "grad-check", parents=[common], help="autodiff against eq 22's FDM over a K grid"
    )
    p.add_argument("--k", nargs="+", type=positive_float, metavar="K", help="N/m (default: grid)")
    p.add_argument("--n", type=positive_int, default=61, help="log-spaced points in 10 ... 10000")
    p.add_argument(
        "--rel-step", type=positive_float, default=FDM_REL_STEP, help="dK = REL_STEP max(|K|, 1)"
    )
    add_plot_option(p, "grad_check.png", "draw autodiff and FDM over K and their difference")
    p.set_defaults(handler=run_grad_check)


def run_grad_check(args, scenario: Scenario):
    from ..analysis._grad_check import grad_check
    from ..model._stability import check_stable

    result = grad_check(scenario, ks=args.k, n=args.n, rel_step=args.rel_step)
    if result.nonfinite.all():  # nothing to report: say why, with the bound
        check_stable(result.k, result.cost, scenario, "every point is unstable: ")
    lines = [f"{'K (N/m)':>12} {'autodiff':>14} {'FDM':>14} {'rel diff':>10}  flag"]
    for p in result.points:
        if p["nonfinite"]:
            lines.append(f"{p['k']:12.4f} {'':>14} {'':>14} {'':>10}  unstable (not finite)")
            continue
        flag = "plateau" if p["plateau"] else ",".join(p["events"])
        lines.append(
            f"{p['k']:12.4f} {p['autodiff']:14.6g} {p['fdm']:14.6g} {p['rel_diff']:10.2e}  {flag}"
        )
    s = result.summary
    med = s["median_rel_diff_unflagged"]
    lines.append(
        f"{s['n_points']} points, {s['n_flagged']} flagged ({s['n_kink']} with an event inside the "
        f"stencil, {s['n_plateau']} plateaus, {s['n_nonfinite']} not finite); median rel diff "
        "elsewhere " + ("n/a" if med is None else f"{med:.2e}") + f"; {s['fdm_step']}"
    )
    data = result.to_dict()
    if args.plot:
        from ..plots import plot_grad_check

        def plot():
            return plot_grad_check(result.k, result.autodiff, result.fdm, result.kink, args.plot)

        data["plot"] = str(write_output("the plot", plot))
        lines.append(f"plot written to {data['plot']}")
    return data, "\n".join(lines)
