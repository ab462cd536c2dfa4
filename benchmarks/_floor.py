"""What the hardware allows: a floor on the time per rollout, from the equations and the chip.

Three estimates, each a rollouts/s ceiling for a batch of B float64 rollouts of S steps:

1. **Peak-FLOP ceiling** (the headline one). The work per element-step is counted from
   the compiled program itself: the XLA HLO of the loop body of `vmap(total_cost)` is parsed and
   its element-wise ops on the batch axis are counted by kind (it is eqs 8-9 twice, eq 14, eq 19
   and eq 20, after XLA's simplification). Each arithmetic op counts 1 flop, `sine` counts
   `SIN_FLOPS`. Peak double-precision flop rate = cores x clock x f64 SIMD lanes x 2 (an FMA is
   2 flops) x FMA units per core; lanes come from lscpu's flags (avx512f: 8, avx2: 4, sse2: 2),
   the clock from lscpu (a KVM guest shows only BogoMIPS = 2 x TSC MHz), FMA units are assumed
   (`FMA_UNITS`, 2 on Xeon Scalable server parts). Ceiling = peak / (flops per step x S).
2. **Measured-op ceiling**: the same op census, each kind charged what XLA's code for it costs
   on this CPU, measured in cache (a `fori_loop` over a 4096-element array: a multiply-add, a
   divide, a sine, a sign), summed per step and spread over all cores. This is the floor for the
   program as XLA writes it, op by op; it shows which op dominates.
3. **Memory ceiling**: XLA's own count of bytes accessed per element (loop body counted once)
   over the copy bandwidth measured at the working-set size of one batch array (B x 8 bytes,
   copied by as many threads as cores). XLA's count assumes every op streams its operands
   from memory, so where the batch stays in cache the measured rate can beat this "ceiling".

These are estimates to judge "how far from the hardware", not guarantees; README.md explains.
"""

from __future__ import annotations

import itertools
import os
import re
import time
from collections import Counter
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import pamjax

#: Flops charged for one `sine` (range reduction + a degree ~10-15 polynomial in XLA's CPU
#: lowering); an assumption, stated in the README.
SIN_FLOPS = 20
#: 512-bit FMA units per core assumed for AVX-512 Xeon server cores (1 on some client parts).
FMA_UNITS = 2

_ARITH = {"add", "subtract", "multiply", "negate", "abs", "maximum", "minimum", "sign", "divide"}
_OTHER_VECTOR = {"compare", "select", "and", "or", "not", "clamp", "convert"}
_FREE = {"parameter", "broadcast", "constant", "bitcast", "tuple", "get-tuple-element", "iota"}


def _blocks(hlo: str) -> dict[str, str]:
    """Computation name -> its text, for every computation in an HLO module dump."""
    blocks, name, lines = {}, None, []
    for line in hlo.splitlines():
        head = re.match(r"^(?:ENTRY )?%([\w.\-]+) ", line)
        if head and line.rstrip().endswith("{"):
            name, lines = head.group(1), []
        elif line.startswith("}") and name is not None:
            blocks[name] = "\n".join(lines)
            name = None
        elif name is not None:
            lines.append(line)
    return blocks


def loop_body_census(hlo: str, batch: int) -> dict[str, Any]:
    """Count the element-wise ops on the batch axis done once per scan step.

    Follows the `while` op's body and every fusion it calls; returns op counts by kind and the
    number of fusions and whole-batch copies per step (each one streams the batch through memory).
    """
    blocks = _blocks(hlo)
    body = re.search(r"while\(.*?body=%([\w.\-]+)", hlo)
    if body is None:
        return {"error": "no while loop in the compiled program"}
    text = blocks[body.group(1)]
    called = re.findall(r"calls=%([\w.\-]+)", text)
    shape = re.compile(rf"= (?:f64|f32|pred)\[{batch}\]\{{0\}} ([a-z\-]+)\(")
    ops: Counter[str] = Counter()
    for name in called:
        for op in shape.findall(blocks.get(name, "")):
            if op not in _FREE:
                ops[op] += 1
    copies = sum(1 for op in shape.findall(text) if op == "copy")
    return {"ops": dict(ops), "fusions_per_step": len(called), "batch_copies_per_step": copies}


def flops_per_step(ops: dict[str, int]) -> dict[str, float]:
    """Flops (sine = SIN_FLOPS), divides and sines per element-step from a `loop_body_census`."""
    arith = sum(n for op, n in ops.items() if op in _ARITH)
    sines = ops.get("sine", 0)
    other = sum(n for op, n in ops.items() if op in _OTHER_VECTOR)
    unknown = sorted(op for op in ops if op not in _ARITH | _OTHER_VECTOR | {"sine"})
    return {
        "flops": arith + SIN_FLOPS * sines,
        "divides": ops.get("divide", 0),
        "sines": sines,
        "compares_and_selects": other,
        "uncounted_ops": unknown,
    }


def peak_flops(cpu: dict[str, Any]) -> dict[str, Any]:
    """Peak f64 flop rate from cores x clock x lanes x 2 (FMA) x FMA_UNITS (CPU only)."""
    lanes = 8 if "avx512f" in cpu["simd"] else 4 if "avx2" in cpu["simd"] else 2
    fma = 2 if "fma" in cpu["simd"] or "avx512f" in cpu["simd"] else 1
    cores, clock = cpu["logical_cores"], cpu["clock_ghz"]
    if not clock:
        return {"error": "no clock rate known"}
    return {
        "f64_lanes": lanes,
        "fma": fma == 2,
        "fma_units_assumed": FMA_UNITS,
        "clock_ghz": clock,
        "clock_source": cpu["clock_source"],
        "cores": cores,
        "f64_gflops": cores * clock * lanes * fma * FMA_UNITS,
        "f32_gflops": 2 * cores * clock * lanes * fma * FMA_UNITS,
    }


def copy_bandwidth_gbs(n_elements: int, min_bytes: float = 2e9) -> float:
    """Streamed bytes (read + write) per second copying `n_elements` float64, one slice per core.

    Each thread copies its slice over and over (at least `min_bytes` in all), so small, cached
    working sets are measured as fairly as big ones; best of 3. NumPy's copy releases the GIL.
    """
    from concurrent.futures import ThreadPoolExecutor

    threads = os.cpu_count() or 1
    a = np.ones(n_elements)
    b = np.empty_like(a)
    reps = max(1, int(min_bytes / (2 * a.nbytes)))
    cuts = np.linspace(0, n_elements, threads + 1).astype(int)
    parts = [(b[i:j], a[i:j]) for i, j in itertools.pairwise(cuts)]

    def work(part):
        for _ in range(reps):
            np.copyto(*part)

    best = float("inf")
    with ThreadPoolExecutor(threads) as pool:
        for _ in range(3):
            t0 = time.perf_counter()
            list(pool.map(work, parts))
            best = min(best, time.perf_counter() - t0)
    return 2 * a.nbytes * reps / best / 1e9


_OP_PROBES = {
    "fma": lambda x: x * 0.999 + 0.001,
    "divide": lambda x: 0.5 / (x + 0.5) * 0.999 + 0.001,
    "sine": lambda x: jnp.sin(x) * 0.999 + 0.001,
    "sign": lambda x: jnp.sign(x - 0.5) * 0.001 + x * 0.999,
}


def op_costs_ns(n: int = 4096, iterations: int = 2000) -> dict[str, float]:
    """Nanoseconds per element of each probed op as XLA compiles it (float64, in cache, 1 core).

    Each probe is the op followed by a multiply-add, iterated in a `fori_loop` so the array stays
    in L1/L2; the multiply-add's own time is subtracted, so "fma" is one multiply-add and the
    others are the op alone. Best of 5.
    """
    x0 = jnp.linspace(0.1, 1.0, n, dtype=jnp.float64)
    raw = {}
    for name, op in _OP_PROBES.items():
        fn = jax.jit(lambda x, op=op: jax.lax.fori_loop(0, iterations, lambda i, x: op(x), x))
        fn(x0).block_until_ready()
        best = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            fn(x0).block_until_ready()
            best = min(best, time.perf_counter() - t0)
        raw[name] = best / (n * iterations) * 1e9
    fma = raw["fma"]
    return {"fma": fma, **{k: max(v - fma, 0.0) for k, v in raw.items() if k != "fma"}}


def measured_step_ns(ops: dict[str, int], costs: dict[str, float]) -> dict[str, float]:
    """Per element-step time (ns, one core) of a census, by op class, from `op_costs_ns`."""
    half_fma = costs["fma"] / 2  # one add or multiply
    by_class = {"divide": ops.get("divide", 0) * costs["divide"]}
    by_class["sine"] = ops.get("sine", 0) * costs["sine"]
    by_class["sign"] = ops.get("sign", 0) * costs["sign"]
    rest = sum(n for op, n in ops.items() if op not in ("divide", "sine", "sign"))
    by_class["other element-wise"] = rest * half_fma
    by_class["total"] = sum(by_class.values())
    return by_class


def estimate(scenario: pamjax.Scenario, cpu: dict[str, Any], batch: int) -> dict[str, Any]:
    """The three ceilings (rollouts/s) for `batch` float64 rollouts of `scenario`."""
    fn = jax.jit(jax.vmap(pamjax.total_cost, in_axes=(0, None)))
    compiled = fn.lower(jnp.ones(batch), scenario).compile()
    census = loop_body_census(compiled.as_text(), batch)
    if "error" in census:
        return census
    work = flops_per_step(census["ops"])
    analysis = compiled.cost_analysis()
    if isinstance(analysis, list):  # older jax returns one dict per device
        analysis = analysis[0]
    bytes_per_elem = float(analysis.get("bytes accessed", float("nan"))) / batch
    steps = scenario.n_steps
    out: dict[str, Any] = {
        "batch": batch,
        "n_steps": steps,
        "census": census,
        "per_step": work,
        "xla_cost_analysis_per_element": {
            "flops": float(analysis.get("flops", float("nan"))) / batch,
            "transcendentals": float(analysis.get("transcendentals", float("nan"))) / batch,
            "bytes_accessed": bytes_per_elem,
            "note": "XLA counts the while body once, plus the ops outside the loop",
        },
    }
    if jax.default_backend() != "cpu":
        out["note"] = "peak estimates are for CPUs only; see the device's data sheet"
        return out
    peak = peak_flops(cpu)
    out["peak"] = peak
    if "error" in peak:
        return out
    out["flop_ceiling_rollouts_per_s"] = peak["f64_gflops"] * 1e9 / (work["flops"] * steps)
    costs = op_costs_ns()
    step = measured_step_ns(census["ops"], costs)
    out["op_costs_ns"] = costs
    out["measured_step_ns_one_core"] = step
    out["op_ceiling_rollouts_per_s"] = peak["cores"] / (step["total"] * 1e-9 * steps)
    bandwidth = copy_bandwidth_gbs(batch)
    out["copy_bandwidth_gbs"] = bandwidth
    out["memory_ceiling_rollouts_per_s"] = bandwidth * 1e9 / (bytes_per_elem * steps)
    return out
