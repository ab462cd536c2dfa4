"""The benchmark baselines compute the same eq 21 as pamjax (so timing them is a fair comparison).

`benchmarks/baselines/python_loop.py` (plain Python) and `numpy_vec.py` (vectorised NumPy) are
independent ports of the model; each is checked against `pamjax.total_cost` in float64 over a
spread of K (including K <= 0), for both damping laws, a mismatched controller model, a non-zero
load, the smoothed cost, and batched coefficients (the sweep baseline). The tolerance is loose
(1e-6 relative) only because the discrete sign of eq 14 amplifies round-off differences where the
sliding mode chatters; the typical agreement is ~1e-12.
"""

import dataclasses
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repo root holds benchmarks/
from benchmarks.baselines import numpy_vec, python_loop

KS = np.array([-5.0, 0.0, 10.0, 60.0, 318.0, 600.0, 2000.0, 8000.0])
RTOL = 1e-6


def _pamjax(ks, scenario):
    return np.asarray(jax.vmap(pamjax.total_cost, in_axes=(0, None))(jnp.asarray(ks), scenario))


def _variants(paper):
    mismatch = dataclasses.replace(
        paper.with_mismatched_model(), K0=paper.K0 * 1.2, B1=paper.B1 * 0.9
    )
    return {
        "paper": paper,
        "switching": dataclasses.replace(paper, damping="switching"),
        "mismatch": mismatch,
        "load": dataclasses.replace(paper, M=0.05, L=2.0),
        "smoothed": dataclasses.replace(paper, smoothing=0.01),
    }


@pytest.mark.parametrize("name", ["paper", "switching", "mismatch", "load", "smoothed"])
def test_baselines_match_pamjax(paper, name):
    scenario = _variants(paper)[name]
    # With switching damping the closed loop is chaotic at stiff springs (K >~ 5000 N/m): the
    # three implementations, each correct to round-off per step, end percent apart there.
    ks = KS[KS <= 2000.0] if name == "switching" else KS
    ref = _pamjax(ks, scenario)
    py = np.array(python_loop.total_costs(ks.tolist(), scenario))
    nv = numpy_vec.total_cost(ks, scenario)
    np.testing.assert_allclose(py, ref, rtol=RTOL)
    np.testing.assert_allclose(nv, ref, rtol=RTOL)
    # eq 21's penalty branch exactly, not merely within the tolerance
    assert py[0] == nv[0] == ref[0] == pamjax.INFEASIBLE_COST + 5.0
    assert py[1] == nv[1] == ref[1] == pamjax.INFEASIBLE_COST


def test_numpy_batched_coefficients_match_per_sample_pamjax(paper):
    """The sweep baseline: coefficient arrays broadcast against K, controller model frozen."""
    base = paper.with_mismatched_model()
    rng = np.random.default_rng(0)
    k0 = paper.K0 * (1 + 0.1 * rng.uniform(-1, 1, 6))
    f1 = paper.F1 * (1 + 0.1 * rng.uniform(-1, 1, 6))
    nv = numpy_vec.total_cost(np.full(6, 320.0), base, {"K0": k0, "F1": f1})
    ref = [
        float(pamjax.total_cost(320.0, dataclasses.replace(base, K0=a, F1=b)))
        for a, b in zip(k0, f1, strict=True)
    ]
    np.testing.assert_allclose(nv, ref, rtol=RTOL)


def test_numpy_float32_is_float32_and_close(paper):
    c32 = numpy_vec.total_cost(KS[2:], paper, dtype=np.float32)
    assert c32.dtype == np.float32
    np.testing.assert_allclose(c32, _pamjax(KS[2:], paper), rtol=0.05)


def test_numpy_blocks_change_nothing(paper):
    """Rolling a batch out in cache-sized blocks (the default for big batches) is exact."""
    base = paper.with_mismatched_model()
    ks = np.geomspace(10.0, 10000.0, 1000)
    k0 = paper.K0 * (1 + 0.1 * np.random.default_rng(1).uniform(-1, 1, ks.size))
    for scenario, overrides in ((paper, None), (base, {"K0": k0})):
        whole = numpy_vec.total_cost(ks, scenario, overrides, block=None)
        blocked = numpy_vec.total_cost(ks, scenario, overrides, block=333)
        np.testing.assert_array_equal(blocked, whole)
