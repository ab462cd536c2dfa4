"""`pamjax reproduce --out DIR` (the paper's tables and figures, recomputed: `pamjax.report`) and
`pamjax readme-table REPORT.json [--update README.md]` (the README's comparison table from it)."""

from __future__ import annotations

import os

from .._errors import InputError, RunFailed
from .._signals import Interrupted
from ._common import add_json_option


def register(sub, common) -> None:
    p = sub.add_parser(
        "reproduce",
        parents=[common],
        help="recompute the paper's tables and figures: REPORT.md, report.json, PNGs",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="delete the report already in --out first (without it, a used --out is refused)",
    )
    p.add_argument(
        "--quick", action="store_true", help="coarse grids (seconds faster; for tests and previews)"
    )
    p.set_defaults(handler=run_reproduce)

    p = sub.add_parser(
        "readme-table",
        help="the README's paper-vs-pamjax table from a reproduce report.json",
        description="Print the comparison table, or rewrite README.md's generated block with it, so"
        " that no number of the README's comparison is typed by hand.",
    )
    p.add_argument("report", metavar="REPORT.json", help="written by pamjax reproduce")
    p.add_argument("--update", metavar="README.md", help="rewrite its generated block in place")
    add_json_option(p)
    p.set_defaults(handler=run_readme_table)


def run_reproduce(args, scenario):
    from ..report import reproduce

    # The calibration record belongs to the preset; once --config/--set change it, it is custom.
    custom = bool(args.config or args.assignments)
    command = f"pamjax reproduce --out {args.out}" + (" --quick" if args.quick else "")
    if args.preset != "paper":
        command += f" --preset {args.preset}"
    if custom:
        command += " (with --config/--set)"
    try:
        report = reproduce(
            args.out,
            scenario,
            preset_name=None if custom else args.preset,
            quick=args.quick,
            command=command,
            overwrite=args.overwrite,
        )
    except KeyboardInterrupt as exc:
        written = os.path.exists(os.path.join(args.out, "report.json"))  # --out held no report
        where = f"the partial report is in {args.out}" if written else "no report was written"
        raise Interrupted(f"{exc or 'Ctrl-C'}; {where}") from None
    except OSError as exc:  # writing report.json or REPORT.md (a section's own is recorded)
        raise RunFailed(f"could not write the report into {args.out}: {exc}") from None
    if report["failed"]:
        raise RunFailed(
            f"sections failed: {', '.join(report['failed'])} (partial report in {args.out})"
        )
    data = {
        "out": str(args.out),
        "report_md": f"{args.out}/REPORT.md",
        "report_json": f"{args.out}/report.json",
        "figures": report["figures"],
        "available": {k: v["available"] for k, v in report["sections"].items()},
        "total_s": report["total_s"],
    }
    missing = [k for k, v in data["available"].items() if not v]
    text = f"wrote {data['report_md']}, report.json and {len(data['figures'])} figures"
    if missing:
        text += f"\nwithout data (see REPORT.md): {', '.join(missing)}"
    return data, text


def run_readme_table(args, _scenario):
    from ..report import load_report, readme_table, update_readme

    report = load_report(args.report)
    try:
        table = readme_table(report)
    except (KeyError, TypeError, AttributeError, ValueError, IndexError) as exc:
        raise InputError(
            f"{args.report} is not a report.json that pamjax reproduce wrote (at {exc!r})"
        ) from None
    if args.update:
        update_readme(args.update, table)
    text = f"updated {args.update}" if args.update else table
    return {"table": table, "updated": args.update}, text
