"""`pamjax reproduce --out DIR`: the paper's tables and figures, recomputed (`pamjax._report`)."""

from __future__ import annotations

from .._errors import RunFailed


def register(sub, common) -> None:
    p = sub.add_parser(
        "reproduce",
        parents=[common],
        help="recompute the paper's tables and figures: REPORT.md, report.json, PNGs",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument(
        "--quick", action="store_true", help="coarse grids (seconds faster; for tests and previews)"
    )
    p.set_defaults(handler=run_reproduce)


def run_reproduce(args, scenario):
    from .._report import reproduce

    # The calibration record belongs to the preset; once --config/--set change it, it is custom.
    custom = bool(args.config or args.assignments)
    command = f"pamjax reproduce --out {args.out}" + (" --quick" if args.quick else "")
    if args.preset != "paper":
        command += f" --preset {args.preset}"
    if custom:
        command += " (with --config/--set)"
    report = reproduce(
        args.out,
        scenario,
        preset_name=None if custom else args.preset,
        quick=args.quick,
        command=command,
    )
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
        text += f"\nnot available in this build: {', '.join(missing)}"
    return data, text
