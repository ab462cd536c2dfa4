"""Cold figures: each headline case as a fresh process would run it, compile included.

`python -m benchmarks._cold CASE [--n N]` imports what the case needs, then times its first call
(for pamjax: trace + compile + run; JAX's persistent cache is off, as in any library use) and a
second call (warm), and prints one JSON object. `run(cfg)` runs every case `cfg.cold_runs` times,
each in its own process, and keeps the minimum and median of each figure.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

from ._cases import BLOCK, STARTS, replayed_signs
from ._timing import Config, load_average, run_child


def _cases(n: int):
    """name -> (what it times, a function returning a no-argument callable to time)."""

    def cost(block: bool):
        import jax
        import jax.numpy as jnp
        import numpy as np

        import pamjax

        s = pamjax.paper_scenario()
        ks = jnp.asarray(np.geomspace(10.0, 10000.0, n))
        if block:
            fn = jax.jit(
                lambda ks: jax.lax.map(lambda k: pamjax.total_cost(k, s), ks, batch_size=BLOCK)
            )
        else:
            fn = jax.jit(jax.vmap(lambda k: pamjax.total_cost(k, s)))
        return lambda: fn(ks).block_until_ready()

    def numpy_cost(block: bool):
        import numpy as np

        import pamjax

        from .baselines import numpy_vec

        s, ks = pamjax.paper_scenario(), np.geomspace(10.0, 10000.0, n)
        return lambda: numpy_vec.total_cost(ks, s, block=numpy_vec.BLOCK if block else None)

    def gdm():
        import pamjax
        from pamjax.optimize import gdm_multistart

        s = pamjax.paper_scenario()
        return lambda: gdm_multistart(s, STARTS, seed=0)

    def python_gdm():
        import pamjax

        from .baselines import python_gdm

        s, replay = pamjax.paper_scenario(), replayed_signs(0, len(STARTS))
        return lambda: python_gdm.gdm_multistart(s, STARTS, seed=0, sign_source=replay)

    def sensitivity():
        import pamjax

        s = pamjax.paper_scenario()
        return lambda: pamjax.sensitivity_table(s, mode="matched", method="grid")

    return {
        "cost": (f"jit(vmap(total_cost)), {n:,} K", lambda: cost(False)),
        "cost_blocked": (
            f"jit(lax.map(total_cost, batch_size={BLOCK})), {n:,} K",
            lambda: cost(True),
        ),
        "numpy": (f"NumPy, whole batch, {n:,} K", lambda: numpy_cost(False)),
        "numpy_blocked": (f"NumPy, blocks of 16384, {n:,} K", lambda: numpy_cost(True)),
        "gdm": ("gdm_multistart, Table III's 5 starts", gdm),
        "python_gdm": ("plain-Python GDM port, same draws", python_gdm),
        "sensitivity": ("sensitivity_table(matched, grid)", sensitivity),
    }


#: Which cases make each headline: (pamjax case, baseline case).
HEADLINES = {
    "cost path, float64": ("cost", "numpy_blocked"),
    "cost path, lax.map blocks": ("cost_blocked", "numpy_blocked"),
    "5-start GDM (Table III)": ("gdm", "python_gdm"),
}


def child(case: str, n: int, timeout: float, **env_vars: str) -> dict[str, Any]:
    """Run one case in a fresh process (with `env_vars` set) and return its JSON record."""
    cmd = [sys.executable, "-m", "benchmarks._cold", case, "--n", str(n)]
    return run_child(cmd, timeout, case, **env_vars)


def run(cfg: Config) -> dict[str, Any]:
    """Every case in `cfg.cold_runs` fresh processes; min and median of each figure."""
    n = max(b for b in cfg.batches if b <= 1_000_000)
    out: dict[str, Any] = {"load_before": load_average(), "n": n, "runs": cfg.cold_runs}
    cases = {}
    for name, (what, _) in _cases(n).items():
        runs = [child(name, n, 600) for _ in range(cfg.cold_runs)]
        good = [r for r in runs if "skipped" not in r]
        if not good:
            cases[name] = runs[0]
            continue
        summary: dict[str, Any] = {"what": what, "runs": good}
        for key in ("setup_s", "first_s", "second_s"):
            values = [r[key] for r in good]
            summary[key] = {"min": min(values), "median": statistics.median(values)}
        cases[name] = summary
    out["cases"] = cases
    out["headlines"] = HEADLINES
    out["load_after"] = load_average()
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case")
    parser.add_argument("--n", type=int, default=1_000_000)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    what, make = _cases(args.n)[args.case]
    fn = make()
    t1 = time.perf_counter()
    fn()
    t2 = time.perf_counter()
    fn()
    t3 = time.perf_counter()
    out = {"case": args.case, "what": what, "setup_s": t1 - t0, "first_s": t2 - t1}
    out.update(second_s=t3 - t2, load=load_average())
    print(json.dumps(out))


if __name__ == "__main__":
    main()
