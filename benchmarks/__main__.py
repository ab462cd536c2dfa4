"""`python -m benchmarks` (`make bench`): every benchmark section in one process, one run.

Writes `benchmarks/results/<machine>.json` and regenerates the tables in `benchmarks/README.md`.
`--quick` is a smoke run (small batches, few repeats) and `--only SECTION ...` a partial one;
both are written to a temporary file unless `--out` is given, and leave README.md alone. The
same command runs unchanged on a GPU: the device is recorded and becomes part of the file name.
Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path

import pamjax

from . import (
    _cli,
    _cold,
    _compile,
    _diagnose,
    _floor,
    _gradients,
    _optimise,
    _rollouts,
    _sensitivity,
    _steps,
    _sweep,
)
from ._timing import Config, load_average, machine_info, machine_name
from .baselines import python_loop
from .report import RESULTS, update_readme


def _python_per_rollout(sections, scenario) -> float:
    rollouts = sections.get("rollouts", {})
    if "python" in rollouts:
        return rollouts["python"]["per_rollout_s"]
    t0 = time.perf_counter()
    python_loop.total_costs([300.0] * 20, scenario)
    return (time.perf_counter() - t0) / 20


#: Every section, in the order a full run runs them: name -> run(cfg, scenario, sections done so
#: far, machine info) -> its record.
SECTIONS = {
    "cold": lambda cfg, scenario, sections, info: _cold.run(cfg),
    "rollouts": lambda cfg, scenario, sections, info: _rollouts.run(cfg, scenario),
    "floor": lambda cfg, scenario, sections, info: _floor.estimate(
        scenario, info["cpu"], max(cfg.batches)
    ),
    "gradients": lambda cfg, scenario, sections, info: _gradients.run(cfg, scenario),
    "optimise": lambda cfg, scenario, sections, info: _optimise.run(
        cfg, scenario, _python_per_rollout(sections, scenario)
    ),
    "sensitivity": lambda cfg, scenario, sections, info: _sensitivity.run(
        cfg, scenario, _python_per_rollout(sections, scenario)
    ),
    "sweep": lambda cfg, scenario, sections, info: _sweep.run(cfg),
    "compile": lambda cfg, scenario, sections, info: _compile.run(cfg, scenario, sections),
    "steps": lambda cfg, scenario, sections, info: _steps.run(cfg),
    "cli": lambda cfg, scenario, sections, info: _cli.run(cfg),
    "diagnose": lambda cfg, scenario, sections, info: _diagnose.run(cfg, scenario, sections),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="small smoke run (< 1-2 min)")
    parser.add_argument(
        "--only", nargs="+", choices=tuple(SECTIONS), help="run these sections only"
    )
    parser.add_argument("--repeats", type=int, help="timed repeats per case (default 7, quick 3)")
    parser.add_argument("--out", type=Path, help="results json (default results/<machine>.json)")
    parser.add_argument("--machine", help="name for the results file (default: from the CPU)")
    parser.add_argument("--no-readme", action="store_true", help="do not regenerate README.md")
    args = parser.parse_args(argv)

    cfg = Config(quick=args.quick, repeats=args.repeats)
    info = machine_info()
    name = args.machine or machine_name(info)
    if args.out is not None:
        out = args.out
    elif args.quick or args.only:  # a smoke run or some sections: never over the full record
        kind = "quick" if args.quick else "partial"
        out = Path(tempfile.gettempdir()) / f"pamjax-bench-{name}-{kind}.json"
    else:
        out = RESULTS / f"{name}.json"
    scenario = pamjax.paper_scenario()
    command = "python -m benchmarks" + ("" if argv is None else " " + " ".join(argv))
    if argv is None:
        command = "python -m benchmarks " + " ".join(sys.argv[1:])
    data = {
        "command": command.strip(),
        "quick": cfg.quick,
        "partial": bool(args.only),
        "started": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
        "load_before": load_average(),
        "machine": info,
        "scenario": {"preset": "paper", **scenario.to_dict()},
        "sections": {},
    }
    t_start = time.perf_counter()
    for section in args.only or tuple(SECTIONS):
        t0 = time.perf_counter()
        print(f"[bench] {section} ...", file=sys.stderr, flush=True)
        try:
            result = SECTIONS[section](cfg, scenario, data["sections"], info)
        except Exception as exc:  # one broken section must not lose the others' numbers
            traceback.print_exc(file=sys.stderr)
            result = {"skipped": f"error: {type(exc).__name__}: {exc}"}
        result["section_s"] = time.perf_counter() - t0
        data["sections"][section] = result
        print(f"[bench] {section} done in {result['section_s']:.1f} s", file=sys.stderr)
    data["wall_s"] = time.perf_counter() - t_start
    data["load_after"] = load_average()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"[bench] results: {out}", file=sys.stderr)
    full = not cfg.quick and not args.only
    if full and not args.no_readme and out.parent.resolve() == RESULTS.resolve():
        update_readme()
        print("[bench] README.md tables regenerated", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
