"""`pamjax reproduce` (the README's first command) in a fresh process: wall time per section.

The command runs as `make reproduce` runs it, with a fresh compile-cache directory
(`PAMJAX_COMPILE_CACHE`), so every program compiles as on a fresh clone. The sections' times
come from the report.json it writes (`timings_s`); the readings section's `evaluation` says
which readings ran live. A full benchmark run also times `--live-readings` (every reading
evaluated, the stored evaluation not quoted); `--quick` times `pamjax reproduce --quick`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from ._timing import Config, child_env, load_average, skipped


def _reproduce(*flags: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="pamjax-bench-reproduce-") as tmp:
        out, env = Path(tmp) / "report", {**child_env(), "PAMJAX_COMPILE_CACHE": f"{tmp}/cache"}
        cmd = [sys.executable, "-m", "pamjax", "reproduce", "--out", str(out), *flags]
        load = load_average()
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
        except subprocess.TimeoutExpired:
            return skipped(f"pamjax reproduce {' '.join(flags)} took over 1800 s")
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
            return skipped(f"pamjax reproduce failed (exit {proc.returncode}): {tail[0]}")
        report = json.loads((out / "report.json").read_text())
    readings = report["sections"]["readings"]
    return {
        "flags": list(flags),
        "wall_s": wall,
        "total_s": report["total_s"],
        "sections_s": report["timings_s"],
        "readings": readings.get("evaluation"),
        "load_before": load,
        "load_after": load_average(),
    }


def run(cfg: Config) -> dict[str, Any]:
    """The default report, and (full run) the one with every reading live."""
    if cfg.quick:
        return {"default": _reproduce("--quick")}
    return {"default": _reproduce(), "live_readings": _reproduce("--live-readings")}
