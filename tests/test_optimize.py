"""The paper's GDM + random walk: quadratic, batching, determinism, eq 21, the landscape."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pamjax import InputError
from pamjax.optimize import (
    GdmConfig,
    gdm_minimize,
    gdm_multistart,
    gdm_optimum,
    grid_search,
    start_keys,
    table_steps,
)
from pamjax.optimize import _random_walk as rw

KEY = jax.random.PRNGKey(0)


def _quadratic(k):
    # Convex, minimum 3.0 at K = 321; curvature small enough for GDM with epsilon = 1.
    return 0.01 * (k - 321.0) ** 2 + 3.0


@pytest.mark.parametrize("grad", ["fdm", "autodiff"])
def test_plain_gdm_converges_on_a_quadratic(grad):
    config = GdmConfig(grad=grad, random_walk=False, max_iter=5000)
    run = gdm_minimize(_quadratic, 8000.0, KEY, config)
    assert int(run.iterations) < 5000  # stopped by delta, not by the budget
    assert float(run.k_opt) == pytest.approx(321.0, abs=0.05)
    assert float(run.cost) == pytest.approx(3.0, abs=1e-4)


def test_gdm_with_random_walk_converges_on_a_quadratic():
    run = gdm_minimize(_quadratic, 20.0, KEY, GdmConfig(grad="autodiff"))
    # The walk's refinement ends when its halved step is below epsilon = 1 N/m.
    assert float(run.k_opt) == pytest.approx(321.0, abs=1.0)


def test_table_i_steps():
    ks = jnp.asarray([-5.0, 5.0, 10.0, 11.0, 50.0, 51.0, 200.0, 201.0, 5000.0, 5001.0])
    v1, v2 = jax.vmap(table_steps)(ks)
    np.testing.assert_array_equal(v1, [30, 30, 30, 60, 60, 100, 100, 200, 200, 1000])
    np.testing.assert_array_equal(v2, [1, 1, 1, 1, 1, 30, 30, 50, 50, 100])


def test_walk_schedule():
    stages = [rw.stage_walk(jnp.asarray(s), 64) for s in range(10)]
    pairs = [int(p) for p, _ in stages]
    scales = [float(c) for _, c in stages]
    assert pairs == [1, 2, 4, 8, 16, 32, 64, 1, 1, 1]
    assert scales == [1, 1, 1, 1, 1, 1, 1, 0.5, 0.25, 0.125]
    # At K = 300 (v1 = 200) the refinement ends once 200 * scale < 1.
    assert not bool(rw.schedule_exhausted(jnp.asarray(7 + 6), 300.0, 1.0, 64))
    assert bool(rw.schedule_exhausted(jnp.asarray(7 + 7), 300.0, 1.0, 64))


def test_one_walk_is_two_table_i_steps():
    signs = jnp.asarray([[1.0, -1.0], [1.0, 1.0]])
    assert float(rw.random_walk(300.0, signs, 1, 1.0)) == 300.0 + 200.0 - 50.0
    # Two pairs: the second re-reads Table I at 450 (still 200 / 50).
    assert float(rw.random_walk(300.0, signs, 2, 1.0)) == 300.0 + 150.0 + 250.0
    assert float(rw.random_walk(300.0, signs, 1, 0.5)) == 300.0 + 75.0


@pytest.fixture(scope="module")
def landscape(paper):
    return grid_search(paper, n=4001)


@pytest.fixture(scope="module")
def spread(paper):
    # A spread of starts over the whole design range, not just Table III's five.
    starts = np.geomspace(10.0, 10000.0, 16)
    return starts, gdm_multistart(paper, starts, seed=0)


def test_every_start_reaches_the_grid_minimum(spread, landscape):
    starts, result = spread
    gap = result.cost / landscape.cost - 1.0
    assert np.all(gap <= 0.01), list(zip(starts, result.k_opt, gap, strict=True))
    assert np.all(result.iterations < GdmConfig().max_iter)  # stopped by the schedule


def test_multistart_equals_starts_one_by_one(paper, spread):
    starts, result = spread
    keys = start_keys(0, starts.size)
    one = jax.jit(lambda k0, key: gdm_optimum(paper, k0, key))
    for i in (0, 7, 15):
        run = one(starts[i], keys[i])
        assert float(run.k_opt) == pytest.approx(result.k_opt[i], rel=1e-12)
        assert float(run.cost) == pytest.approx(result.cost[i], rel=1e-12)
        assert int(run.iterations) == result.iterations[i]


def test_same_seed_same_result_other_seed_other_path(paper):
    a = gdm_multistart(paper, [100.0, 5000.0], seed=3)
    b = gdm_multistart(paper, [100.0, 5000.0], seed=3)
    c = gdm_multistart(paper, [100.0, 5000.0], seed=4)
    np.testing.assert_array_equal(a.k_history, b.k_history)
    np.testing.assert_array_equal(a.k_opt, b.k_opt)
    assert not np.array_equal(a.k_history, c.k_history, equal_nan=True)


def test_histories_are_padded_and_consistent(spread):
    _starts, r = spread
    for i in range(r.k_start.size):
        n = r.iterations[i]
        assert np.all(np.isfinite(r.k_history[i, :n])) and np.all(np.isnan(r.k_history[i, n:]))
        assert r.k_history[i, 0] == r.k_start[i]
        assert np.nanmin(r.cost_history[i]) == r.cost[i]


def test_walk_never_returns_an_infeasible_k(paper):
    # From K = 5 the walk's +-30 steps often land at K <= 0; eq 21 prices those at 10e10 + |K|,
    # so they are never kept, and the result is feasible with a finite, realistic cost.
    r = gdm_multistart(paper, [5.0, 12.0], seed=1)
    assert np.all(r.k_opt > 0)
    assert np.all(r.cost < 1e3)
    feasible = r.k_history > 0
    visited = r.cost_history[np.isfinite(r.cost_history)]
    assert np.any(~feasible[np.isfinite(r.k_history)])  # the walk did try K <= 0 ...
    assert np.any(visited >= 1e11)  # ... and paid eq 21's penalty there


def test_start_at_or_below_zero_is_handled_by_eq_21(paper):
    # The penalty 10e10 + |K| slopes towards K = 0, so the run climbs out of the infeasible side.
    r = gdm_multistart(paper, [-40.0, 0.0], seed=0)
    assert np.all(r.k_opt > 0)
    assert np.all(r.cost < 1e3)


def test_gdm_optimum_vmaps_over_traced_scenarios(paper):
    # The sensitivity helper vmaps the pure core over perturbed scenarios.
    import dataclasses

    scenarios = jax.tree.map(lambda *x: jnp.stack(x), paper, dataclasses.replace(paper, K0=44.0))
    runs = jax.jit(jax.vmap(lambda s: gdm_optimum(s, 2000.0, KEY, max_iter=400)))(scenarios)
    assert runs.k_opt.shape == (2,)
    assert np.all(np.isfinite(np.asarray(runs.cost)))
    single = gdm_optimum(paper, 2000.0, KEY, max_iter=400)
    assert float(runs.k_opt[0]) == pytest.approx(float(single.k_opt), rel=1e-9)


def test_bad_options():
    with pytest.raises(InputError, match="grad"):
        gdm_minimize(_quadratic, 1.0, KEY, GdmConfig(grad="bfgs"))
    with pytest.raises(InputError, match="unknown"):
        gdm_optimum(None, 1.0, KEY, stepsize=2)


def test_new_starts_seed_and_coefficients_reuse_the_compiled_program(paper):
    from pamjax.optimize._gdm import _multistart

    short = paper.replace(horizon=0.5)
    gdm_multistart(short, [100.0, 200.0], seed=0, max_iter=50)
    size = _multistart._cache_size()
    gdm_multistart(short, [300.0, 4000.0], seed=7, max_iter=50)
    gdm_multistart(short.replace(K0=50.0, C2=20.0), [30.0, 60.0], seed=1, max_iter=50)
    assert _multistart._cache_size() == size
