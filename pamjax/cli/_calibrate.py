"""`pamjax calibrate`: fit C1, C2, C3 and the horizon to Table V's simulation column."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .._defaults import CALIBRATION_HORIZONS
from .._output import write_whole
from ..model._config import dumps_toml
from ..model._scenario import Scenario
from ._common import (
    add_seed_option,
    add_values_option,
    command_line,
    output_file,
    positive_float,
    positive_int,
    write_output,
)

if TYPE_CHECKING:
    from ..analysis._calibrate import CalibrationResult

_HEADER = """\
# The `{name}` preset: Table II read as printed (m = 15 g, r = 5 mm, L = 1 cm, u in kPa) -- see
# docs/model.md. C1, C2, C3 and the horizon are not in the paper: they were
# fitted to Table V's simulation column by the command in [meta] (its residual per K is there too).
"""


def register(sub, common) -> None:
    p = sub.add_parser(
        "calibrate", parents=[common], help="fit the SMC gains and horizon to Table V (simulation)"
    )
    add_values_option(
        p,
        "--horizons",
        positive_float,
        CALIBRATION_HORIZONS,
        "S",
        "candidate horizons, s (default %(default)s)",
    )
    p.add_argument("--samples", type=positive_int, default=20000, help="global-stage draws")
    p.add_argument("--refine", type=positive_int, default=64, help="candidates refined by Adam")
    p.add_argument("--steps", type=positive_int, default=200, help="Adam steps per candidate")
    add_seed_option(p, "the global stage")
    p.add_argument(
        "--write",
        type=output_file(formats=("toml",)),
        metavar="FILE.toml",
        help="save the calibrated scenario as a preset",
    )
    p.set_defaults(handler=run)


def preset_text(scenario: Scenario, result: CalibrationResult, command: str, name: str) -> str:
    """A preset TOML: the calibrated scenario plus a [meta] table recording the fit."""
    meta = [
        "[meta]",
        f"command = {command!r}".replace("'", '"'),
        f"ks = {list(result.ks)}",
        f"targets = {list(result.targets)}",
        f"fitted = {[round(v, 6) for v in result.fitted]}",
        f"relative_residuals = {[round(v, 6) for v in result.relative_residuals]}",
        f"loss = {result.loss!r}",
        f"horizons = {list(result.per_horizon)}",
        f"horizon_losses = {list(result.per_horizon.values())}",
    ]
    return _HEADER.format(name=name) + dumps_toml(scenario) + "\n" + "\n".join(meta) + "\n"


def run(args, scenario: Scenario):
    from ..analysis._calibrate import calibrate

    options = {name: getattr(args, name) for name in ("horizons", "samples", "refine", "steps")}
    result = calibrate(scenario, **options, seed=args.seed, show_progress=not args.json)
    fitted = result.apply(scenario)
    data = result.to_dict()
    lines = [
        f"C1 = {result.C1:.6g}  C2 = {result.C2:.6g}  C3 = {result.C3:.6g}  "
        f"horizon = {result.horizon:g} s  (rms relative error {result.loss**0.5:.2%})",
        f"{'K (N/m)':>8} {'Table V':>9} {'fitted':>9} {'residual':>9}",
    ]
    for p in data["points"]:
        lines.append(
            f"{p['k']:>8g} {p['target']:>9.3f} {p['fitted']:>9.3f} {p['relative_residual']:>9.2%}"
        )
    if args.write:
        command = command_line()
        path = Path(args.write)
        text = preset_text(fitted, result, command, path.stem)
        write_output(str(path), lambda: write_whole(path, lambda tmp: tmp.write_text(text)))
        data["written"] = str(path)
        lines.append(f"preset written to {path}")
    return data, "\n".join(lines)
