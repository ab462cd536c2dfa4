"""First contact: what a user waits for in fresh processes, as a shell runs them.

Each case is a new `python -m pamjax ...` process (the console script's code path), timed wall
and CPU (user + system of the child, which other programs on the machine inflate less): the
interpreter alone, `pamjax --help`, `pamjax params`, a mistyped option (one line, exit 2), the
import of pamjax's whole API (JAX included: what every computing command loads), a repeated
`pamjax cost --k 300` (its second call in one compile-cache directory) and, unless
`--skip-reproduce`, `pamjax reproduce` (once: it takes minutes). Best of `cfg.cold_runs` calls for
the short cases; the targets are <= 0.3 s for help, params and the bad option, and the repeated
command within 0.3 s of the API import.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any

from ._timing import Config, child_env, load_average

#: The import a computing command pays before its own work: every public name but the report's.
API_IMPORT = (
    "import pamjax\n"
    "for name, module in pamjax._WHERE.items():\n"
    "    if module != 'report':\n"
    "        getattr(pamjax, name)\n"
)
PAMJAX = [sys.executable, "-m", "pamjax"]
#: name -> (argv, expected exit code)
CASES: dict[str, tuple[list[str], int]] = {
    "python -c pass": ([sys.executable, "-c", "pass"], 0),
    "pamjax --help": ([*PAMJAX, "--help"], 0),
    "pamjax params": ([*PAMJAX, "params"], 0),
    "pamjax cost --kk 300 (bad option)": ([*PAMJAX, "cost", "--kk", "300"], 2),
    "import pamjax's API (JAX included)": ([sys.executable, "-c", API_IMPORT], 0),
}
REPEATED = [*PAMJAX, "cost", "--k", "300"]


def _time(cmd: list[str], env: dict[str, str], code: int = 0, timeout: float = 600) -> dict:
    """Wall and child CPU seconds of one fresh process that must exit with `code`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, timeout=timeout)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != code:
        tail = done.stderr.decode(errors="replace").strip().splitlines()[-1:]
        raise RuntimeError(f"{' '.join(cmd[2:])}: exit {done.returncode}, {tail}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu}


def _best(cmd: list[str], env: dict[str, str], runs: int, code: int = 0) -> dict:
    times = [_time(cmd, env, code) for _ in range(runs)]
    return {
        "wall_s": min(t["wall_s"] for t in times),
        "cpu_s": min(t["cpu_s"] for t in times),
        "runs": runs,
    }


def run(cfg: Config, reproduce: bool = True) -> dict[str, Any]:
    runs = max(cfg.cold_runs, 2)
    out: dict[str, Any] = {"load_before": load_average(), "cases": {}}
    with tempfile.TemporaryDirectory(prefix="pamjax-bench-first-") as tmp:
        env = child_env(PAMJAX_COMPILE_CACHE=os.path.join(tmp, "cache"))
        for name, (cmd, code) in CASES.items():
            out["cases"][name] = _best(cmd, env, runs, code)
        first = _time(REPEATED, env)  # fills the compile cache
        second = _best(REPEATED, env, runs)
        api = out["cases"]["import pamjax's API (JAX included)"]
        out["repeated"] = {
            "command": "pamjax cost --k 300",
            "first": first,
            "second": second,
            "second_minus_api_import_s": second["wall_s"] - api["wall_s"],
        }
        if reproduce:
            cmd = [*PAMJAX, "reproduce", "--out", os.path.join(tmp, "report")]
            out["reproduce"] = {"command": "pamjax reproduce --out DIR", **_time(cmd, env)}
        else:
            out["reproduce"] = {"skipped": "--skip-reproduce"}
    out["load_after"] = load_average()
    return out
