"""The forward-Euler instability: `UNSTABLE_COST` where the rollout diverges, a cost everywhere
else (bit for bit what it was), what optimisers, grids, sweeps and gradients do with it, and the
bound named in words."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax.model._rollout import ESCAPE_ANGLE, escape_radius
from pamjax.model._stability import check_stable, euler_bound, explain_unstable, stable_limit


def test_diverging_rollouts_are_flagged_not_priced(paper):
    # Before: 5.35e77 at 1e5 and NaN at 1e10 (the angle reached 1.6e77 rad, then overflowed).
    for k in (5e4, 1e5, 1e6, 1e10, 1e300):
        assert pamjax.total_cost(k, paper) == pamjax.UNSTABLE_COST == np.inf
    # Past the open-loop rule (2.44e4) yet bounded: a cost, as before (the SMC keeps it in).
    assert pamjax.total_cost(3e4, paper) == pytest.approx(105.189, abs=1e-3)
    si = pamjax.preset("si")  # the rule says every K is unstable in si; most are not
    assert euler_bound(si) < 0
    assert pamjax.total_cost(300.0, si) == pytest.approx(12.2937, abs=1e-4)
    assert pamjax.total_cost(1e4, si) == np.inf


def test_flag_follows_the_final_state(paper):
    """Unstable = final |x1| beyond ESCAPE_ANGLE + |xd| + |x1_0| (or not finite), or the sum of
    eq 20 not finite; the radius moves with the target and the start."""
    assert float(escape_radius(paper)) == pytest.approx(ESCAPE_ANGLE + float(paper.xd))
    tr = pamjax.rollout(jnp.asarray(1e5), paper)
    assert abs(float(tr.angle[-1])) > float(escape_radius(paper))
    # A finite, huge target (every error ~1e307, the sum inf), past the range `replace` checks:
    # the flag must hold for any values a traced program carries.
    far = dataclasses.replace(paper, xd=1e307)
    assert pamjax.total_cost(300.0, far) == np.inf


def test_stable_costs_and_gradients_are_unchanged(paper):
    """The flag is a select on the final state: where it passes, the value and the gradient are
    the plain sum's (compared with the scan written out without it)."""
    from pamjax.model import _smooth
    from pamjax.model._rollout import _advance, _initial

    def plain(k, s):
        carry, _ = jax.lax.scan(lambda c, _: (_advance(c, k, s)[0], None), _initial(s, k), None,
                                length=s.n_steps)  # fmt: skip
        return carry.cost + _smooth.step_error(carry.state.x1, s.xd, s.alpha, s.smoothing)

    ks = jnp.geomspace(10.0, 1e4, 41)
    for s in (paper, pamjax.preset("si").replace(xd=0.5)):
        stable = np.isfinite(np.asarray(pamjax.costs_at(ks, s)))
        got = np.asarray(jax.vmap(jax.value_and_grad(pamjax.cost_rollout), (0, None))(ks, s))
        want = np.asarray(jax.vmap(jax.value_and_grad(plain), (0, None))(ks, s))
        np.testing.assert_array_equal(got[:, stable], want[:, stable])


def test_what_users_of_the_flag_see(paper):
    ks = jnp.asarray([300.0, 1e5, 1e10])
    costs = pamjax.costs_at(ks, paper)
    assert int(jnp.argmin(costs)) == 0  # never the minimum while a stable K exists
    g = jax.grad(pamjax.total_cost)(1e5, paper)  # the flag's gradient: 0 (constant)
    assert float(g) == 0.0
    _, t = jax.jvp(lambda k: pamjax.total_cost(k, paper), (1e5,), (1.0,))
    assert float(t) == 0.0
    # The optimisers treat it as a wall: the GDM from inside the region stays inside.
    r = pamjax.optimize.gdm_multistart(paper, [2e4], max_iter=200)
    assert np.isfinite(r.cost[0]) and r.k_opt[0] < 3.2e4


def test_the_bound_in_words(paper):
    limit = stable_limit(paper, 1e10)
    assert 3.0e4 < limit < 3.2e4
    assert pamjax.total_cost(0.99 * limit, paper) < np.inf
    assert euler_bound(paper) == pytest.approx(2 * 15.0 / 0.035**2 - 40.0)
    text = explain_unstable(1e10, paper)
    assert "unstable" in text and "2.44e+04 N/m" in text
    assert re.search(r"stays bounded for K up to about 3\.1\d?e\+04 N/m", text)
    assert "\n" not in text
    si_text = explain_unstable(1e4, pamjax.preset("si"))
    assert "open-loop rule" not in si_text  # negative in si: not quoted
    assert "stays bounded for K up to about 9" in si_text
    assert "every K from 1 N/m" in explain_unstable(300.0, paper.replace(T=1.0))
    with pytest.raises(pamjax.InputError, match="K = 1e"):
        check_stable([300.0, 1e10], pamjax.costs_at(jnp.asarray([300.0, 1e10]), paper), paper)


def test_grids_and_sweeps_leave_unstable_points_out():
    si = pamjax.preset("si")
    g = pamjax.optimize.grid_search(si, n=201)
    assert np.isfinite(g.cost) and g.k_opt < 9e3 and np.isinf(g.costs[-1])
    # In si a controller whose K0 is off by a few % leaves a stiffness its SMC does not cancel,
    # and with m = 0.015 kg forward Euler diverges on it: about 40 % of these samples.
    r = pamjax.sweep(si, 64, k=300.0, spec=[pamjax.Dist("K0", "uniform", 10.0)], optimum=False)
    assert 0 < r.cost["nonfinite"] < 64
    assert np.isfinite([r.cost["mean"], r.cost["std"], *r.cost["quantiles"].values()]).all()
    with pytest.raises(pamjax.InputError, match="every one of the 16 samples"):
        pamjax.sweep(si, 16, k=2e4, optimum=False)
    with pytest.raises(pamjax.InputError, match=r"no K in 10 \.\.\. 10000 N/m has a stable"):
        pamjax.optimize.grid_search(si.replace(T=1.0), n=11)


def test_grad_check_flags_non_finite_points(paper):
    r = pamjax.grad_check(paper, ks=[300.0, 1e5, 1e300])
    assert r.nonfinite.tolist() == [False, True, True]
    assert r.kink[1:].all() and r.summary["n_nonfinite"] == 2
    assert r.points[1]["rel_diff"] is None and r.points[1]["cost"] is None
    # the summary is over the finite, unflagged point only (before: NaN vs NaN counted as 0.0)
    assert r.summary["max_rel_diff_unflagged"] == r.points[0]["rel_diff"] < 1e-6
