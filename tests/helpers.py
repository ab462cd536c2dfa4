"""What several test files share: the fixed-gain scenario, central differences, stacking, busy
processes beside a real-time test, a stream that says it is a terminal.

Imported as `from helpers import ...` (pytest puts tests/ on sys.path through conftest.py).
"""

import contextlib
import dataclasses
import io
import signal
import subprocess

import jax
import jax.numpy as jnp

#: Gains and horizon fixed here, not the preset's calibrated ones (which may be re-fitted): Table
#: II's muscle with a gentle SMC over 1.5 s, whose optimum K* (~115 N/m) lies well inside the
#: design range.
FIXED = {"C1": 2.5, "C2": 16.0, "C3": 36.0, "horizon": 1.5}


def fixed_gain(scenario, **changes):
    """`scenario` with the `FIXED` gains and horizon, then `changes` (e.g. horizon, smoothing)."""
    return dataclasses.replace(scenario, **{**FIXED, **changes})


def central_difference(f, x, rel=1e-6):
    """(f(x + h) - f(x - h)) / 2h with the scaled step h = rel * max(1, |x|)."""
    h = rel * max(1.0, abs(x))
    return (f(x + h) - f(x - h)) / (2 * h)


def stack(scenarios):
    """A batch of scenarios (one pytree, every leaf stacked along a leading axis) for vmap."""
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, float) for x in xs]), *scenarios)


@contextlib.contextmanager
def busy_processes(n: int = 2):
    """`n` processes that keep a core busy each (`yes`), for the body of the `with`: a loaded
    host, as a user's desktop is."""
    busy = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(n)]
    try:
        yield
    finally:
        for proc in busy:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=10)


class Terminal(io.StringIO):
    """A text stream that says it is a terminal, so that a progress bar draws on it."""

    def isatty(self):
        return True
