"""The GDM's speculative driver (`pamjax.optimize._lookahead`) changes the speed, never the run.

Several iterations per batched rollout must give the run one evaluation per iteration gives: the
same K and cost at every iteration, the same K*, iterations and walks (the walk draws are keyed by
the iteration, so a wrong iteration count would also change the draws). Checked against the driver
with `lookahead=1`, against a plain Python loop over `init`/`update`, and against the plain-Python
port replaying pamjax's draws.
"""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pamjax import InputError
from pamjax.optimize import GdmConfig, _gdm, gdm_multistart, start_keys, walk_signs_at
from pamjax.optimize._gdm import LITERAL_WALK

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repo root holds benchmarks/
from benchmarks.baselines import python_gdm

STARTS = [10.0, 2000.0, 9000.0]


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(horizon=1.0)


def _assert_same(a, b):
    for name, x, y in zip(a._fields, a, b, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize(
    "options",
    [{}, {"seed": 5, "max_iter": 120}, LITERAL_WALK, {"random_walk": False, "max_iter": 200}],
    ids=["default", "budget", "literal", "no-walk"],
)
def test_lookahead_gives_the_same_run_bit_for_bit(short, options):
    options = dict(options)
    seed = options.pop("seed", 0)
    one = gdm_multistart(short, STARTS, seed=seed, lookahead=1, **options)
    for lookahead in (2, 5):
        _assert_same(one, gdm_multistart(short, STARTS, seed=seed, lookahead=lookahead, **options))


def test_lookahead_with_autodiff_takes_the_same_path(short):
    # Forward-mode gradients are computed in the same kernels as the cost; XLA may contract their
    # multiply-adds differently in programs of other batch sizes, so the costs can differ in the
    # last bits. The path (every K, hence every decision and draw) must not.
    one = gdm_multistart(short, STARTS, grad="autodiff", lookahead=1)
    four = gdm_multistart(short, STARTS, grad="autodiff", lookahead=4)
    for name in ("k_start", "k_opt", "iterations", "walks", "k_history"):
        np.testing.assert_array_equal(getattr(one, name), getattr(four, name), err_msg=name)
    np.testing.assert_allclose(four.cost, one.cost, rtol=1e-12)
    np.testing.assert_allclose(four.cost_history, one.cost_history, rtol=1e-12)


def test_driver_equals_a_plain_loop_over_init_and_update(short):
    """The reference: one jitted evaluation per iteration, the iterations in a Python loop."""
    config = GdmConfig(max_iter=150)
    key = start_keys(3, 1)[0]
    value_grad = jax.jit(lambda k: _gdm.value_and_gradient(_cost(short), k[None], config))
    step = jax.jit(lambda state, f, g, it: _gdm.update(state, f, g, _signs(key, it), config))
    state, ks, costs = _gdm.init(jnp.asarray(700.0)), [], []
    while not bool(state.done):
        f, g = (x[0] for x in value_grad(state.k))
        ks.append(float(state.k))
        costs.append(float(f) if np.isfinite(float(f)) else np.inf)
        state = step(state, f, g, state.it)
    run = gdm_multistart(short, [700.0], seed=3, max_iter=150, lookahead=4)
    n = int(run.iterations[0])
    assert n == int(state.it) == len(ks)
    np.testing.assert_array_equal(run.k_history[0, :n], ks)
    np.testing.assert_array_equal(run.cost_history[0, :n], costs)
    assert run.k_opt[0] == float(state.best_k) and run.walks[0] == int(state.walks)


def _cost(scenario):
    import pamjax

    return lambda k: pamjax.total_cost(k, scenario)


def _signs(key, it):
    return walk_signs_at(key, it, GdmConfig().max_walk_length)


def test_lookahead_matches_the_python_port(short):
    keys = start_keys(2, len(STARTS))
    signs_at = jax.jit(walk_signs_at, static_argnums=2)

    def replay(i, it):
        return np.asarray(signs_at(keys[i], it, GdmConfig().max_walk_length)).tolist()

    ours = gdm_multistart(short, STARTS, seed=2, max_iter=200, lookahead=3)
    port = python_gdm.gdm_multistart(short, STARTS, sign_source=replay, max_iter=200)
    np.testing.assert_allclose(port["k_opt"], ours.k_opt, rtol=1e-9)
    np.testing.assert_allclose(port["cost"], ours.cost, rtol=1e-9)
    assert port["iterations"] == ours.iterations.tolist()
    assert port["walks"] == ours.walks.tolist()


@pytest.mark.parametrize("bad", [0, -2, 1.5, True])
def test_lookahead_must_be_a_positive_integer(short, bad):
    with pytest.raises(InputError, match="lookahead"):
        gdm_multistart(short, [300.0], lookahead=bad, max_iter=5)
