"""What one request may ask for: seeds, counts, and the work budget (Euler steps, memory).

Every entry point (the CLI, `python -m pamjax.validate`, the Python API's host functions) checks
its request here *before* any long work starts, so that the same value gets the same answer
everywhere and a request that cannot fit is refused with its estimate instead of ending in a
C++ abort, an out-of-memory kill or a run of days (docs/limits.md says what each limit is, why,
and how to raise it):

- a seed is an integer in [0, `SEED_MAX`]; a count an integer in [minimum, `COUNT_MAX`];
- at most `PAMJAX_MAX_SERIAL_STEPS` Euler steps one after another (default 1e7): a rollout's
  length, times an optimiser's iterations; nothing parallelises them, so they are wall time
  (2e7 steps/s for a cost-only rollout, about 1e6 for an optimiser's value-and-gradient);
- at most `PAMJAX_MAX_STEPS` Euler step evaluations in all (default 1e12, about 40 minutes of a
  2-core CPU batched) and `PAMJAX_MAX_MEMORY` bytes (default half the physical memory).

`Work` is an estimate (steps in all, steps in sequence, bytes, with how they were counted); the
`*_work` functions give it for each analysis from its request alone, and `check` refuses it
beyond the budget.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from typing import Any

from ._errors import InputError

SEED_MAX = 2**32 - 1  # the emulator's, numpy's legacy seeds', and what JAX's keys take in x32
COUNT_MAX = 2**63 - 1  # a count is a 64-bit integer everywhere it goes
#: The K grid's size, by default everywhere a grid finds K*: 4001 log-spaced points over the
#: design range 10 ... 10000 N/m, 0.17 % apart.
GRID_POINTS = 4001

#: Samples one validation may ask for, all runs together, unless --max-samples says otherwise:
#: 2e6 samples are 19 h of rig time at 35 ms, a 200 MB CSV, and what the host keeps in memory.
MAX_SAMPLES = 2_000_000

ENV_SERIAL = "PAMJAX_MAX_SERIAL_STEPS"
ENV_STEPS = "PAMJAX_MAX_STEPS"
ENV_MEMORY = "PAMJAX_MAX_MEMORY"
DEFAULT_SERIAL = 1e7
DEFAULT_STEPS = 1e12

#: Bytes per unit of work, from `jax.jit(...).lower(...).compile().memory_analysis()` on the
#: paper preset (docs/limits.md), rounded up: one cost-only rollout in a batch (its carry and
#: temporaries; the scan stacks nothing), one sample of a stacked trajectory (device arrays, the
#: numpy copy, the JSON lists and text of `simulate --json`), one step of a reverse-mode
#: gradient (the residuals the backward pass keeps), and one stored float64.
COST_LANE_BYTES = 64
STACKED_SAMPLE_BYTES = 256
GRAD_STEP_BYTES = 192
FLOAT_BYTES = 8


def _env_number(name: str, default: float) -> float:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise InputError(f"environment variable {name} must be a number > 0, got {text!r}")
    return value


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # not POSIX: assume a small machine
        return 8.0 * 2**30


def budget() -> dict[str, float]:
    """The limits in force: {"serial_steps", "steps", "memory"}, each from its environment
    variable or its default (read at every call, so a test or a session can change them)."""
    return {
        "serial_steps": _env_number(ENV_SERIAL, DEFAULT_SERIAL),
        "steps": _env_number(ENV_STEPS, DEFAULT_STEPS),
        "memory": _env_number(ENV_MEMORY, 0.5 * _physical_memory()),
    }


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.3g} B"


def rollout_steps(horizon: float, T: float) -> int:
    """round(horizon / T) (at least 1): the Euler steps of one rollout, refused (`InputError`)
    when it is not finite or beyond `PAMJAX_MAX_SERIAL_STEPS` (one rollout is serial)."""
    ratio = horizon / T
    limit = budget()["serial_steps"]
    if not ratio <= limit:  # also inf and NaN
        raise InputError(
            f"horizon {horizon:g} s / T {T:g} s is {ratio:.3g} Euler steps per rollout; the limit "
            f"is {limit:.3g} steps in sequence ({ENV_SERIAL} raises it)"
        )
    return max(1, round(ratio))


@dataclasses.dataclass(frozen=True)
class Work:
    """An estimate of one request: Euler step evaluations in all (`steps`), in sequence
    (`serial`: what no batch can shorten), peak bytes, and how they were counted (`detail`,
    e.g. "1e+06 samples x 223 rollouts x 143 steps"; `serial_detail`)."""

    what: str
    steps: float
    bytes: float
    detail: str
    serial: float = 0.0
    serial_detail: str = ""


def check(work: Work) -> Work:
    """Refuse `work` (`InputError`, naming the estimate, the limit and its variable) when it
    exceeds the budget; return it otherwise."""
    b = budget()
    if not work.steps <= b["steps"]:
        raise InputError(
            f"{work.what} asks for {work.steps:.3g} Euler steps ({work.detail}); the limit is "
            f"{b['steps']:.3g} ({ENV_STEPS} raises it)"
        )
    if not work.serial <= b["serial_steps"]:
        raise InputError(
            f"{work.what} asks for {work.serial:.3g} Euler steps one after another "
            f"({work.serial_detail}); the limit is {b['serial_steps']:.3g} ({ENV_SERIAL} raises it)"
        )
    if not work.bytes <= b["memory"]:
        raise InputError(
            f"{work.what} needs about {_bytes(work.bytes)} of memory ({work.detail}); the limit "
            f"is {_bytes(b['memory'])} ({ENV_MEMORY}, in bytes, raises it)"
        )
    return work


def rollouts(what: str, n: float, n_steps: int, bytes_per: float = COST_LANE_BYTES, extra=0.0):
    """`n` cost-only rollouts of `n_steps` each, batched (`bytes_per` each, plus `extra` bytes)."""
    n = float(n)
    detail = f"{n:.3g} rollouts x {n_steps} steps"
    return Work(what, n * n_steps, n * bytes_per + extra, detail, n_steps, "one rollout")


def check_rollouts(what: str, n: float, n_steps: int, bytes_per=COST_LANE_BYTES, extra=0.0):
    """`check(rollouts(...))`: the estimate of most analyses, which batch cost-only rollouts."""
    return check(rollouts(what, n, n_steps, bytes_per, extra))


def check_seed(seed: Any, what: str = "seed") -> int:
    """`seed` as an int in [0, SEED_MAX], or `InputError` naming it."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise InputError(f"{what} must be an integer in [0, {SEED_MAX}], got {seed!r}")
    if not 0 <= seed <= SEED_MAX:
        raise InputError(f"{what} must be in [0, {SEED_MAX}] (2^32 - 1), got {seed}")
    return int(seed)


def check_count(value: Any, what: str, minimum: int = 1) -> int:
    """`value` as an int in [minimum, COUNT_MAX], or `InputError` naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{what} must be an integer >= {minimum}, got {value!r}")
    if not minimum <= value <= COUNT_MAX:
        raise InputError(f"{what} must be in [{minimum}, {COUNT_MAX:.3g}], got {value}")
    return int(value)


def parse_integer(text: str, minimum: int = 0, maximum: int = COUNT_MAX) -> int:
    """A count or seed from text: ASCII digits, or an integral number in any float notation
    ("1e6" is 1000000; "1.5" and "1e-3" are not integers); in [minimum, maximum]. `ValueError`
    with a short reason (argparse shows it)."""
    t = text.strip()
    if not t.isascii():
        raise ValueError(f"not an integer (ASCII digits only): {text!r}")
    try:
        value = int(t) if t.lstrip("+-").isdigit() and len(t) < 40 else _integral(t)
    except (ValueError, OverflowError):
        raise ValueError(f"not an integer: {text!r}") from None
    if value < minimum:
        raise ValueError(f"must be >= {minimum}: {text!r}")
    if value > maximum:
        raise ValueError(f"must be at most {maximum} ({maximum:.3g}): {text!r}")
    return value


def _integral(text: str) -> int:
    value = float(text)
    if not math.isfinite(value) or value != math.floor(value):
        raise ValueError(text)
    return int(value)


# -- the estimates, one per analysis, from its request alone (plain numbers in) ---------------


def grid_work(n: int, n_steps: int, what: str = "the grid search") -> Work:
    """`costs_at` over `n` K: n cost-only rollouts, the landscape kept."""
    return rollouts(what, n, n_steps, COST_LANE_BYTES + 2 * FLOAT_BYTES)


def _iterated(what, runs, iterations, passes, serial_passes, n_steps, memory, unit) -> Work:
    """`runs` batched runs of `iterations` iterations, each `passes` rollouts in all and
    `serial_passes` of them in sequence (a value-and-gradient is a forward and a backward)."""
    steps = float(runs) * iterations * passes * n_steps
    detail = f"{runs} {unit} x {iterations} iterations x {passes} rollouts x {n_steps} steps"
    serial = float(iterations) * serial_passes * n_steps
    serial_detail = f"{iterations} iterations x {serial_passes} passes x {n_steps} steps"
    return Work(what, steps, memory, detail, serial, serial_detail)


def gdm_work(starts: int, max_iter: int, n_steps: int) -> Work:
    """GDM from each start: up to `max_iter` iterations of three rollouts (eq 22's stencil and K
    itself, batched; autodiff's jvp costs about two in sequence), both histories kept."""
    memory = float(starts) * (2 * max_iter * FLOAT_BYTES + 3 * COST_LANE_BYTES)
    return _iterated("the GDM", starts, max_iter, 3, 2, n_steps, memory, "start(s)")


def optax_work(starts: int, steps: int, n_steps: int, n_params: int = 1) -> Work:
    """An optax run per start: `steps` iterations of a value-and-gradient of the smoothed cost
    (a forward and a backward pass, its residuals kept) and the exact cost (one more)."""
    memory = float(starts) * (steps * (n_params + 1) * FLOAT_BYTES + n_steps * GRAD_STEP_BYTES)
    return _iterated("the optimiser", starts, steps, 4, 3, n_steps, memory, "start(s)")


def grad_check_work(n: int, n_steps: int) -> Work:
    """Per K: a reverse-mode value-and-gradient (about three rollouts), eq 22's two rollouts and
    the two stacked event rollouts; all K at once (vmapped), so the residuals of every K."""
    memory = float(n) * n_steps * (GRAD_STEP_BYTES + 2 * COST_LANE_BYTES)
    return _iterated("grad-check", n, 1, 7, 7, n_steps, memory, "K")


def sweep_work(samples, per_sample, n_steps, chunk, kept, what="the sweep", passes=3) -> Work:
    """A Monte Carlo study: `per_sample` rollouts per sample (the cost at K, plus the optimum's
    grid; `passes` of them in sequence), `chunk` samples on the device at once, `kept` floats
    per sample on the host (three times: the array, its finite part and the quantiles'
    partitioned copy). The chunks are a batch cut in pieces: their time is in `steps`."""
    detail = f"{samples:.3g} samples x {per_sample} rollouts x {n_steps} steps"
    memory = min(chunk, samples) * per_sample * COST_LANE_BYTES + float(samples) * kept * 24
    serial, serial_detail = passes * n_steps, f"{passes} passes x {n_steps} steps"
    return Work(what, float(samples) * per_sample * n_steps, memory, detail, serial, serial_detail)


def calibrate_work(samples, refine, steps, n_k, horizon_steps, chunk) -> Work:
    """Per candidate horizon (its rollouts `horizon_steps` long): `samples` gain draws at `n_k` K
    (`chunk` at a time: a batch cut in pieces), then `refine` Adam runs of `steps`
    value-and-gradient steps (about three rollouts each, two in sequence), all at once."""
    per = sum(float(n) * (samples * n_k + refine * (steps + 1) * 3 * n_k) for n in horizon_steps)
    longest = max(horizon_steps)
    memory = (
        float(samples) * 4 * FLOAT_BYTES
        + min(chunk, samples) * n_k * COST_LANE_BYTES
        + float(refine) * n_k * longest * GRAD_STEP_BYTES
    )
    detail = (
        f"{len(horizon_steps)} horizon(s) x ({samples:.3g} draws + {refine} x {steps} Adam steps)"
        f" x {n_k} K x up to {longest} steps"
    )
    serial = sum(float(n) * (1 + 2 * (steps + 1)) for n in horizon_steps)
    serial_detail = f"{len(horizon_steps)} horizon(s) x (1 + 2 x {steps} Adam steps) x rollouts"
    return Work("the calibration", per, memory, detail, serial, serial_detail)


#: Copies of the identification Jacobian (samples x columns float64) alive at its peak: the
#: forward-mode tangents, the Jacobian, its scaled copy, the normal equations' and the
#: identifiability analysis' work arrays. Measured: 4.7 GB peak for 400 runs of 144 samples
#: (J = 57600 x 806 floats = 371 MB), so 13 copies.
JACOBIAN_COPIES = 13


def identify_work(iterations: int, n_params: int, samples: int, per_run: int, runs: int = 1):
    """Levenberg-Marquardt, up to once per coefficient it may drop (n_params + 1 fits): per
    iteration a forward-mode Jacobian of every logged sample in `n_params` + 2 `runs` columns
    (each run's start angle and speed are fitted too: one replay per column, batched) and up to
    15 trial replays in sequence (the runs batched, `per_run` samples each in sequence). Both
    the time and the memory grow with runs x samples, so a log of thousands of runs is refused
    here, before the first replay."""
    fits, columns = n_params + 1, n_params + 2 * runs
    detail = (
        f"{fits} fits x {iterations} iterations x {columns + 15} replays x {samples} samples"
        f" ({runs} runs)"
    )
    memory = float(JACOBIAN_COPIES) * samples * columns * FLOAT_BYTES
    serial = float(fits) * iterations * 16 * per_run
    serial_detail = f"{fits} fits x {iterations} iterations x 16 replays x {per_run} samples"
    steps = float(fits) * iterations * (columns + 15) * samples
    return Work("identify", steps, memory, detail, serial, serial_detail)
