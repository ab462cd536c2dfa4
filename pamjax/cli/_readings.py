"""`pamjax readings`: which model reading reproduces which of the paper's tables.

See docs/readings.md.
"""

from __future__ import annotations

from pathlib import Path

from .._errors import InputError
from .._output import write_whole
from ..model._scenario import Scenario
from ._common import add_plot_option, command_line, output_file, write_output


def register(sub, common) -> None:
    p = sub.add_parser(
        "readings",
        parents=[common],
        help="fit every model reading to Table V and measure it on Tables III, IV, VI, VII",
    )
    p.add_argument("--refit", action="store_true", help="re-fit every reading to Table V (minutes)")
    p.add_argument(
        "--fits", metavar="FILE.toml", help="stored fits to evaluate (default: the shipped ones)"
    )
    p.add_argument(
        "--write",
        metavar="FILE.toml",
        type=output_file(None, ("toml",)),
        help="save the fits: the stored ones, with those re-fitted by --refit replaced",
    )
    p.add_argument(
        "--only", nargs="+", metavar="NAME", help="evaluate only these readings (default: all)"
    )
    p.add_argument(
        "--record",
        metavar="FILE.json",
        type=output_file(None, ("json",)),
        help="save the evaluation as the record `pamjax reproduce` quotes (every reading, the"
        " stored fits; the shipped one is pamjax/presets/readings_record.json)",
    )
    add_plot_option(p, "readings.png", "draw the distances and Table VII")
    p.add_argument(
        "--evidence",
        action="store_true",
        help="add the measurements behind the findings (Euler stability, settling/delay)",
    )
    p.set_defaults(handler=run_readings)


def run_readings(args, scenario: Scenario):
    from ..readings import _fits, _registry, _report, _study

    if args.config or args.assignments or args.preset != "paper":
        raise InputError(
            "readings are built on the paper preset; --preset/--config/--set do not apply"
        )
    if args.record and (args.refit or args.fits or args.only):
        raise InputError("--record keeps the study of every reading with the shipped fits:"
                         " it does not go with --refit, --fits or --only")  # fmt: skip
    readings = [_registry.get(n) for n in args.only] if args.only else list(_registry.READINGS)
    fits = _fits.load_fits(args.fits)
    command = command_line()
    result = _study.study(readings, fits, refit=args.refit, command=command)
    data = result.to_dict()
    if args.evidence:
        from ..readings import _evidence

        data["evidence"] = _evidence.collect(result)
    if args.write:
        text, path = _fits.dumps(result.fits), Path(args.write)

        def save() -> None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_whole(path, lambda tmp: tmp.write_text(text))

        write_output("the fits", save)
        data["written"] = args.write
    if args.record:
        from ..readings import _record

        write_output("the record", lambda: _record.write_record(result, command, args.record))
        data["recorded"] = args.record
    if args.plot:
        write_output("the plot", lambda: _report.plot(data, args.plot))
        data["plot"] = args.plot
    return data, _report.text(data)
