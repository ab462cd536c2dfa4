"""XLA:CPU tuning applied at `import pamjax`: compile small loops into single kernels.

XLA's CPU runtime runs a compiled program as a sequence of *thunks* (one per fused kernel, copy,
loop test, ...), each costing tens of nanoseconds to dispatch. A `lax.while_loop` whose body moves
few bytes is instead compiled into one native function (XLA's small-while-loop hoisting), but
only below `xla_cpu_small_while_loop_byte_threshold`, 1 KiB by default: a batch of about one. The
paper's optimiser runs ~400 sequential iterations of a 143-step rollout over 15 K (5 starts x eq
22's 3 points), above 1 KiB, so every Euler step paid ~7 thunk dispatches and the 5-start GDM
took ~25 ms. With the threshold at 256 KiB its whole loop is one native function and it takes
~5 ms, with bit-identical results (tests/test_xla_flags.py). Loops over big batches (the 1e6 cost
path) move far more than 256 KiB per iteration and stay on the thunk runtime, which spreads big
kernels over the cores; a rollout over up to ~1000 K (or one of the sweep's blocks of 1024
samples) is hoisted, which measured as fast or faster (docs/benchmarks.md).

The threshold is an XLA flag, read once when JAX creates its CPU backend, so pamjax appends it to
the `XLA_FLAGS` environment variable at import. It takes effect if pamjax is imported before the
first JAX computation of the process (`import pamjax` at the top of a script is enough), and is
left alone if `XLA_FLAGS` already sets `xla_backend_extra_options` (the user's choice wins).
`PAMJAX_XLA_TUNING=0` turns it off. The option only concerns XLA:CPU; other backends ignore it.
"""

from __future__ import annotations

from collections.abc import Mapping

#: The XLA:CPU option and the value pamjax sets (bytes moved per loop iteration).
OPTION = "xla_cpu_small_while_loop_byte_threshold"
THRESHOLD_BYTES = 256 * 1024
#: Set to "0" to keep XLA's default.
ENV = "PAMJAX_XLA_TUNING"


def flags(environ: Mapping[str, str]) -> str:
    """The XLA_FLAGS value to run with: the user's, plus pamjax's option unless `PAMJAX_XLA_TUNING`
    is "0" or the user's flags already set `xla_backend_extra_options`."""
    current = environ.get("XLA_FLAGS", "")
    if environ.get(ENV, "1").strip() == "0" or "xla_backend_extra_options" in current:
        return current
    return f"{current} --xla_backend_extra_options={OPTION}={THRESHOLD_BYTES}".strip()
