"""Timing and machine description shared by every benchmark section.

Every timed case is `warmup` calls (which compile, for jitted code) then `repeats` timed calls;
we report the median (the headline number) and the minimum (the least disturbed run: this
machine may be shared with other work, so the load average is recorded beside each section).
JAX dispatch is asynchronous, so every timed call blocks on its result.
"""

from __future__ import annotations

import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np


def block(value: Any) -> Any:
    """Wait for every array in `value` (a pytree) to be computed."""
    return jax.block_until_ready(value)


def time_call(fn: Callable[[], Any], repeats: int = 5, warmup: int = 1) -> dict[str, Any]:
    """Median and min wall time (s) of `fn()` over `repeats` calls after `warmup` calls.

    The first warm-up call's time is returned too (`first_s`): for a freshly jitted function it is
    trace + compile + one run. `warmup` must be >= 1 for jitted code.
    """
    first = None
    for i in range(warmup):
        t0 = time.perf_counter()
        block(fn())
        if i == 0:
            first = time.perf_counter() - t0
    times, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        block(fn())
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    # CPU seconds of this process (all its threads): less sensitive than wall time to other
    # programs sharing the cores, so a reader can tell a slow run from a contended one.
    return {
        "median_s": statistics.median(times),
        "min_s": min(times),
        "cpu_median_s": statistics.median(cpu),
        "repeats": repeats,
        "first_s": first,
    }


def time_compile(jitted, *args, **kwargs) -> dict[str, float]:
    """Seconds to trace+lower and to compile `jitted` (a `jax.jit` function) for these arguments.

    Uses the AOT API, so nothing is cached between sections: every call compiles afresh.
    """
    t0 = time.perf_counter()
    lowered = jitted.lower(*args, **kwargs)
    t1 = time.perf_counter()
    lowered.compile()
    t2 = time.perf_counter()
    return {"trace_lower_s": t1 - t0, "compile_s": t2 - t1, "total_s": t2 - t0}


def load_average() -> list[float] | None:
    """1-, 5-, 15-minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _lscpu() -> dict[str, str]:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {}
    info = {}
    for line in out.splitlines():
        key, sep, value = line.partition(":")
        if sep:
            info[key.strip()] = value.strip()
    return info


def cpu_info() -> dict[str, Any]:
    """CPU model, logical cores, SIMD flags and clock, from lscpu (Linux) or platform."""
    info = _lscpu()
    flags = set(info.get("Flags", "").split())
    mhz = info.get("CPU max MHz") or info.get("CPU MHz")
    bogomips = info.get("BogoMIPS")
    clock_ghz = None
    clock_source = None
    if mhz:
        clock_ghz, clock_source = float(mhz) / 1000.0, "lscpu MHz"
    elif bogomips:
        # On x86 Linux BogoMIPS is 2x the TSC clock in MHz; the only clock a KVM guest may expose.
        clock_ghz, clock_source = float(bogomips) / 2000.0, "lscpu BogoMIPS / 2 (TSC clock)"
    return {
        "model": info.get("Model name") or platform.processor() or platform.machine(),
        "logical_cores": os.cpu_count(),
        "sockets": info.get("Socket(s)"),
        "threads_per_core": info.get("Thread(s) per core"),
        "hypervisor": info.get("Hypervisor vendor"),
        "clock_ghz": clock_ghz,
        "clock_source": clock_source,
        "simd": [f for f in ("avx512f", "avx2", "fma", "sse2", "asimd", "sve") if f in flags],
        "l2": info.get("L2 cache"),
        "l3": info.get("L3 cache"),
    }


def device_info() -> dict[str, Any]:
    """The JAX backend and its devices (kind, count), e.g. cpu x1 or gpu 'NVIDIA H100' x1."""
    devices = jax.devices()
    return {
        "backend": jax.default_backend(),
        "count": len(devices),
        "kind": devices[0].device_kind,
        "platform": devices[0].platform,
    }


def machine_info() -> dict[str, Any]:
    """Everything needed to read the numbers: CPU, cores, memory, device, library versions."""
    import pamjax

    try:
        mem_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        mem_gib = None
    return {
        "cpu": cpu_info(),
        "memory_gib": round(mem_gib, 1) if mem_gib else None,
        "device": device_info(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": _version("jaxlib"),
        "numpy": np.__version__,
        "pamjax": pamjax.__version__,
        "x64": bool(jax.config.jax_enable_x64),
        "os": platform.platform(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "argv": sys.argv,
    }


def _version(package: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return None


def machine_name(info: dict[str, Any]) -> str:
    """A stable file name for this machine: cpu model + cores + backend (+ device kind)."""
    cpu = re.sub(r"\(r\)|\(tm\)|processor|cpu", "", info["cpu"]["model"].lower())
    parts = [cpu, f"{info['cpu']['logical_cores']}c", info["device"]["backend"]]
    if info["device"]["backend"] != "cpu":
        parts.append(info["device"]["kind"])
    return re.sub(r"[^a-z0-9]+", "-", "-".join(parts).lower()).strip("-")


class Config:
    """Sizes and repeat counts of one benchmark run (`--quick` shrinks everything)."""

    def __init__(self, quick: bool = False, repeats: int | None = None):
        self.quick = quick
        self.repeats = repeats if repeats is not None else (3 if quick else 7)
        # Few repeats for cases that take seconds each (NumPy and pamjax at batch 1e6).
        self.slow_repeats = min(self.repeats, 2 if quick else 3)
        # Fresh processes per cold figure (min and median kept).
        self.cold_runs = 1 if quick else 3
        # On a GPU (or any accelerator) the big batches go on to 1e8, where its throughput is.
        self.accelerator = jax.default_backend() != "cpu"
        big = (10_000_000, 100_000_000) if self.accelerator and not quick else ()
        self.batches = (1, 1_000, 10_000) if quick else (1, 1_000, 1_000_000, *big)
        self.python_batches = (1, 100) if quick else (1, 1_000)
        self.sweep_samples = 20_000 if quick else 1_000_000
        # An accelerator also sweeps 1e8 samples, in chunks of 2^20 (a CPU: 1e6 in 8192s).
        self.sweep_big = 100_000_000 if self.accelerator and not quick else None
        self.sweep_chunk = 1 << 20 if self.accelerator else 8192
        # Imported here, not at the top: the cold-start children import this module and must
        # import pamjax themselves, inside the timing.
        from pamjax._limits import GRID_POINTS

        self.grid_n = 501 if quick else GRID_POINTS


def skipped(reason: str) -> dict[str, str]:
    """The record of a section (or case) that could not run, with the reason."""
    return {"skipped": reason}


def child_env(**env_vars: str) -> dict[str, str]:
    """The environment of a fresh child process, as a user's shell would give it: without the
    XLA option `import pamjax` added to XLA_FLAGS here (the child's import adds it again, unless
    `PAMJAX_XLA_TUNING=0` is among `env_vars`) and without a JAX compilation-cache directory."""
    from pamjax import _xla_flags

    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    added = _xla_flags.flags({}).strip()
    env["XLA_FLAGS"] = env.get("XLA_FLAGS", "").replace(added, "").strip()
    env.update(env_vars)
    return env


def run_child(cmd: list[str], timeout: float, what: str, **env_vars: str) -> dict[str, Any]:
    """Run `cmd` in a fresh process (`child_env`); its last line on stdout is a JSON object."""
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout, env=child_env(**env_vars)
        )
    except subprocess.TimeoutExpired:
        return skipped(f"{what} took over {timeout:.0f} s")
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        return skipped(f"{what} failed (exit {proc.returncode}): {tail[0]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])
