"""CLI latency: a bare `import pamjax`, and each hot command's first and second call.

Every call is a fresh process, as a user's shell runs it. Each command gets a fresh compile-cache
directory (`PAMJAX_COMPILE_CACHE`, see `pamjax/_compile_cache.py`): its first call compiles and
fills the cache, the later ones load from it. The headline figure is the second call
minus the bare import (the target: within 0.6 s). Best of `cfg.cold_runs` calls for each figure.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from typing import Any

from ._timing import Config, child_env, load_average

COMMANDS = {
    "optimize --method gdm": ["optimize", "--method", "gdm", "--json"],
    "sensitivity": ["sensitivity", "--json"],
}


def _time(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, capture_output=True, check=True, timeout=600)
    return time.perf_counter() - t0


def run(cfg: Config) -> dict[str, Any]:
    """Wall seconds of the import and of each command's first and second call."""
    env = child_env()
    runs = max(cfg.cold_runs, 2)
    imports = [_time([sys.executable, "-c", "import pamjax"], env) for _ in range(runs)]
    out: dict[str, Any] = {"load_before": load_average(), "import_s": min(imports), "commands": {}}
    for name, args in COMMANDS.items():
        with tempfile.TemporaryDirectory(prefix="pamjax-bench-cache-") as cache:
            cmd_env = {**env, "PAMJAX_COMPILE_CACHE": cache}
            cmd = [sys.executable, "-m", "pamjax", *args]
            first = _time(cmd, cmd_env)
            second = min(_time(cmd, cmd_env) for _ in range(runs))
        out["commands"][name] = {
            "first_s": first,
            "second_s": second,
            "second_minus_import_s": second - out["import_s"],
        }
    out["load_after"] = load_average()
    return out
