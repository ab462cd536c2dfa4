"""pamjax's XLA:CPU small-loop threshold (`pamjax._xla_flags`): set as documented, same results."""

import json
import os
import subprocess
import sys

import pytest

from pamjax import _xla_flags

OPTION = f"--xla_backend_extra_options={_xla_flags.OPTION}={_xla_flags.THRESHOLD_BYTES}"


@pytest.mark.parametrize(
    ("environ", "expected"),
    [
        ({}, OPTION),
        ({"XLA_FLAGS": "--xla_cpu_ftz=false"}, f"--xla_cpu_ftz=false {OPTION}"),
        ({"PAMJAX_XLA_TUNING": "0"}, ""),
        ({"PAMJAX_XLA_TUNING": " 0 ", "XLA_FLAGS": "--a=1"}, "--a=1"),
        ({"XLA_FLAGS": "--xla_backend_extra_options=mine=1"}, "--xla_backend_extra_options=mine=1"),
        ({"PAMJAX_XLA_TUNING": "1"}, OPTION),
    ],
)
def test_flags(environ, expected):
    assert _xla_flags.flags(environ) == expected


def test_import_sets_the_option():
    assert OPTION in os.environ["XLA_FLAGS"] or os.environ.get("PAMJAX_XLA_TUNING") == "0"


_RUN = """
import json, jax, numpy as np, pamjax
from pamjax.optimize import gdm_multistart
s = pamjax.paper_scenario().replace(horizon=1.0)
r = gdm_multistart(s, [10.0, 2000.0], seed=1, max_iter=150)
costs = jax.jit(jax.vmap(pamjax.total_cost, (0, None)))(np.geomspace(10, 1e4, 200), s)
print(json.dumps({"k_history": np.nan_to_num(r.k_history).tolist(),
                  "cost_history": np.nan_to_num(r.cost_history).tolist(),
                  "iterations": r.iterations.tolist(), "costs": np.asarray(costs).tolist()}))
"""


def _run(tuning: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["PAMJAX_XLA_TUNING"] = tuning
    out = subprocess.run(
        [sys.executable, "-c", _RUN], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


def test_same_gdm_run_with_and_without_the_tuning():
    # The threshold only decides which loops are compiled as one native function; the paper's
    # optimiser (FDM gradients) must take the same path and see the same costs, bit for bit.
    assert _run("1") == _run("0")
