"""Cost per Euler step of the rollout at the batches an optimiser uses, before and after tuning.

"Before" is XLA:CPU's default (`PAMJAX_XLA_TUNING=0`), "after" is pamjax's small-loop threshold
(`pamjax._xla_flags`); each runs in its own process, since the flag is read once per process.
Two figures per batch of K (1, 10, 1e3):

- in a loop: `reps` rollouts inside one jitted `fori_loop`, as the GDM's iterations run them
  (no Python dispatch), time / (reps x steps);
- per call: one `jit(vmap(total_cost))` call from Python, time / steps (dispatch included).

`python -m benchmarks._steps` prints one JSON object for the process it runs in.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from typing import Any

from ._timing import Config, load_average, run_child

BATCHES = (1, 10, 1000)


def _measure(reps: int, repeats: int) -> dict[str, Any]:
    import jax
    import jax.numpy as jnp
    import numpy as np

    import pamjax

    s = pamjax.paper_scenario()
    steps = s.n_steps
    batched = jax.vmap(lambda k: pamjax.total_cost(k, s))
    call = jax.jit(batched)

    @jax.jit
    def loop(ks):
        # Each rollout's K depends on the last cost (by 0 x it), so none can be skipped or hoisted.
        def body(_, acc):
            return acc + batched(ks + acc * 0.0).sum()

        return jax.lax.fori_loop(0, reps, body, jnp.zeros((), ks.dtype))

    def best(fn, n):
        jax.block_until_ready(fn())
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            jax.block_until_ready(fn())
            times.append(time.perf_counter() - t0)
        return min(times), statistics.median(times)

    out = {"steps": steps, "xla_flags": os.environ.get("XLA_FLAGS", ""), "cases": []}
    for batch in BATCHES:
        ks = jnp.asarray(np.geomspace(10.0, 10000.0, batch))
        loop_min, loop_med = best(lambda ks=ks: loop(ks), repeats)
        call_min, call_med = best(lambda ks=ks: call(ks), repeats * 5)
        out["cases"].append(
            {
                "batch": batch,
                "loop_us_per_step": loop_min / (reps * steps) * 1e6,
                "loop_us_per_step_median": loop_med / (reps * steps) * 1e6,
                "call_us_per_step": call_min / steps * 1e6,
                "call_us_per_step_median": call_med / steps * 1e6,
            }
        )
    return out


def run(cfg: Config) -> dict[str, Any]:
    """The per-step figures with XLA's default and with pamjax's tuning, each in a fresh process."""
    out: dict[str, Any] = {"load_before": load_average(), "batches": list(BATCHES)}
    cmd = [sys.executable, "-m", "benchmarks._steps", str(cfg.repeats)]
    for label, tuning in (("xla_default", "0"), ("pamjax_tuned", "1")):
        out[label] = run_child(cmd, 600, f"steps ({label})", PAMJAX_XLA_TUNING=tuning)
    out["load_after"] = load_average()
    return out


if __name__ == "__main__":
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    print(json.dumps(_measure(reps=20, repeats=repeats)))
