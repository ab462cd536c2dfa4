"""`reproduce`: every section of the report run in turn, its files written; `load_report` reads
the report.json back.

`reproduce(out_dir, scenario)` runs the sections (`SECTIONS`: Tables III-VII, Figs 4-5, the cost
landscape, autodiff vs FDM, the calibration, the additional experiments, the unit reading:
`_sections`; the model readings: `_readings`), records a section that raises with its error and
goes on, writes `REPORT.md` (`_markdown`), `report.json` (every number of the report) and the
PNGs into `out_dir`, and returns the report as a dict. Progress goes to stderr, one line per
section.
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .._errors import InputError
from .._output import RunDir, jsonable, to_json
from .._version import __version__
from ..model._config import preset
from ..model._scenario import Scenario
from . import _markdown as markdown
from . import _readings
from . import _sections as sections_
from ._readme import readme_table

#: Section names, in the order they run and appear in REPORT.md.
SECTIONS = (
    "calibration",
    "table_iii",
    "grid",
    "tables_iv_v",
    "fig5",
    "grad_check",
    "sensitivity",
    "additional",
    "units",
    "readings",
)

#: Every file a report writes (the sections' figures included): `--out` holds one report's.
RUN_FILES = (
    "REPORT.md",
    "report.json",
    "fig4_convergence.png",
    "landscape.png",
    "fig5_step_responses.png",
    "grad_check.png",
    "sensitivity.png",
    "additional_experiments.png",
    "units_landscape.png",
    _readings.FIGURE,
)


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _run_section(name: str, scenario: Scenario, preset_name, opts, out: Path, sections: dict):
    s = sections_
    if name == "calibration":
        return s.section_calibration(scenario, preset_name)
    if name == "table_iii":
        return s.section_gdm(scenario, opts, out)
    if name == "grid":
        runs = sections.get("table_iii", {}).get("_paths")
        return s.section_grid(scenario, opts, out, paths=runs)
    if name == "tables_iv_v":
        return s.section_tables_iv_v(scenario, out)
    if name == "fig5":
        return s.section_fig5(scenario, out)
    if name == "grad_check":
        return s.section_grad_check(scenario, opts, out)
    if name == "sensitivity":
        return s.section_sensitivity(scenario, opts, out)
    if name == "additional":
        return s.section_additional(scenario, out)
    if name == "units":
        return s.section_units(opts, out)
    if name == "readings":
        live = opts.live_readings
        return _readings.section_readings(scenario, preset_name, opts.quick, out, live)
    raise ValueError(f"unknown section {name!r}")


def reproduce(
    out_dir: str | Path,
    scenario: Scenario | None = None,
    *,
    preset_name: str | None = "paper",
    quick: bool = False,
    log: Callable[[str], None] | None = _stderr,
    command: str | None = None,
    overwrite: bool = False,
    live_readings: bool = False,
) -> dict[str, Any]:
    """Run every section of the report and write REPORT.md, report.json and the PNGs to `out_dir`.

    `scenario` defaults to the preset `preset_name`; `preset_name` (None for a custom scenario)
    also names the calibration record to quote. `quick` coarsens the grids (for tests; the numbers
    are then close to, not equal to, the full run's). `log` receives one progress line per section
    (default: stderr; None for silence). A section that raises is recorded with its error and the
    rest still runs; the returned report's `"failed"` lists such sections. `live_readings`
    evaluates every model reading instead of quoting the stored evaluation that a live subset
    checks (`report._readings`).

    `out_dir` holds one report: one that already holds a report's files (`RUN_FILES`) is refused
    (`InputError`) unless `overwrite`, which deletes them first. Ctrl-C (or a signal the CLI turns
    into KeyboardInterrupt) stops after the current section's work: REPORT.md and report.json are
    still written, `"interrupted"` naming the signal and the sections not run, and the
    KeyboardInterrupt is raised again.
    """
    if scenario is None:
        if preset_name is None:
            raise InputError("reproduce needs a scenario or a preset name")
        scenario = preset(preset_name)
    out = Path(out_dir)
    run_dir = RunDir(str(out_dir), RUN_FILES, overwrite).check()
    run_dir.clear()
    opts = sections_.ReportOptions.make(quick, live_readings)
    flags = (" --quick" if quick else "") + (" --live-readings" if live_readings else "")
    say = log or (lambda _msg: None)
    sections: dict[str, dict[str, Any]] = {}
    timings: dict[str, float] = {}
    failed = []
    interrupted: KeyboardInterrupt | None = None
    why = ""
    start = time.perf_counter()
    try:
        for i, name in enumerate(SECTIONS, start=1):
            say(f"reproduce [{i}/{len(SECTIONS)}] {markdown.TITLES[name]} ...")
            t0 = time.perf_counter()
            try:
                data = _run_section(name, scenario, preset_name, opts, out, sections)
            except KeyboardInterrupt as exc:  # keep what is done; the caller still sees it
                interrupted, why = exc, str(exc) or "Ctrl-C"
                data = {"available": False, "reason": f"interrupted ({why}) during this section"}
            except Exception as exc:  # recorded in the report, and reported as a failed run
                data = {
                    "available": False,
                    "error": f"{type(exc).__name__}: {exc}",
                    "traceback": traceback.format_exc(),
                }
                failed.append(name)
            data.setdefault("available", True)
            sections[name] = data
            timings[name] = time.perf_counter() - t0
            if interrupted is not None:
                break
            status = "FAILED" if name in failed else "not available"
            status = "done" if data["available"] else status
            say(f"reproduce [{i}/{len(SECTIONS)}] {status} in {timings[name]:.1f} s")
    except KeyboardInterrupt as exc:  # between two sections (while printing progress)
        interrupted, why = exc, str(exc) or "Ctrl-C"
    for name in SECTIONS:
        sections.setdefault(name, {"available": False, "reason": f"not run: interrupted ({why})"})
    report = {
        "pamjax_version": __version__,
        "preset": preset_name,
        "quick": quick,
        "command": command or f"pamjax reproduce --out {out}{flags}",
        "scenario": scenario.to_dict(),
        "sections": {
            k: {n: v for n, v in d.items() if not n.startswith("_")} for k, d in sections.items()
        },
        "failed": failed,
        "interrupted": None if interrupted is None else why,
        "timings_s": timings,
        "total_s": time.perf_counter() - start,
    }
    report["figures"] = figures(report)
    report = jsonable(report)
    run_dir.write("report.json", to_json(report, indent=2) + "\n")
    summary = readme_table(report, footer=False)
    run_dir.write("REPORT.md", markdown.render_report(report, summary))
    say(f"reproduce: wrote {out / 'REPORT.md'} in {report['total_s']:.1f} s")
    run_dir.release()
    if interrupted is not None:
        raise interrupted
    return report


def figures(report: dict[str, Any]) -> list[str]:
    """Every figure file the report names (relative to its directory), in section order."""
    names = []
    for data in report["sections"].values():
        names.extend(data.get("figures", []) if data.get("available") else [])
    return names


def load_report(path: str | Path) -> dict[str, Any]:
    """Read a `report.json` written by `reproduce`."""
    try:
        report = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"report not found: {path}") from None
    except (OSError, ValueError) as exc:  # JSONDecodeError, UnicodeDecodeError
        raise InputError(f"cannot read report {path}: {exc}") from None
    if not isinstance(report, dict) or not isinstance(report.get("sections"), dict):
        raise InputError(f"{path} is not a report.json written by pamjax reproduce")
    return report
