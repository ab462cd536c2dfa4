"""`pamjax readings`: which model reading reproduces which of the paper's tables.

See docs/readings.md.
"""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

from .._errors import InputError
from .._scenario import Scenario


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
        help="save the fits: the stored ones, with those re-fitted by --refit replaced",
    )
    p.add_argument(
        "--only", nargs="+", metavar="NAME", help="evaluate only these readings (default: all)"
    )
    p.add_argument("--plot", metavar="FILE.png", help="draw the distances and Table VII")
    p.add_argument(
        "--evidence",
        action="store_true",
        help="add the measurements behind the findings (Euler stability, settling/delay)",
    )
    p.set_defaults(handler=run_readings)


def _writable(path: str | None) -> None:
    """Fail before minutes of work, not after, when an output file cannot be written."""
    if path is None:
        return
    parent = Path(path).parent
    if not parent.is_dir() or not os.access(parent, os.W_OK) or Path(path).is_dir():
        raise InputError(f"cannot write {path}: no such writable directory {str(parent)!r}")


def run_readings(args, scenario: Scenario):
    from ..readings import _fits, _registry, _report, _study

    if args.config or args.assignments or args.preset != "paper":
        raise InputError(
            "readings are built on the paper preset; --preset/--config/--set do not apply"
        )
    _writable(args.write)
    _writable(args.plot)
    readings = [_registry.get(n) for n in args.only] if args.only else list(_registry.READINGS)
    fits = _fits.load_fits(args.fits)
    command = "pamjax " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    result = _study.study(readings, fits, refit=args.refit, command=command)
    data = result.to_dict()
    if args.evidence:
        from ..readings import _evidence

        data["evidence"] = _evidence.collect(result)
    if args.write:
        path = Path(args.write)
        try:
            path.write_text(_fits.dumps(result.fits))
        except OSError as exc:
            raise InputError(f"cannot write {path}: {exc}") from None
        data["written"] = str(path)
    if args.plot:
        try:
            data["plot"] = str(_report.plot(result.to_dict(), args.plot))
        except OSError as exc:
            raise InputError(f"cannot write {args.plot}: {exc}") from None
    return data, _report.text(data)
