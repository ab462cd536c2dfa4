"""Gradients of eq 21: jvp = grad, FDM agrees off kinks, events are flagged, field gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax.model._gradients import fdm_step


@pytest.fixture(scope="module")
def short(paper):
    # A short horizon keeps the tests fast; nothing here depends on the calibrated gains.
    return paper.replace(horizon=1.0)


def test_forward_and_reverse_mode_agree(short):
    for k in (30.0, 320.0, 4000.0):
        g = pamjax.cost_gradient(k, short, method="grad")
        j = pamjax.cost_gradient(k, short, method="jvp")
        np.testing.assert_allclose(float(j), float(g), rtol=1e-12, atol=1e-15)


def test_fdm_is_eq_22_central_difference(short):
    k, h = 300.0, 0.5
    expected = (pamjax.total_cost(k + h / 2, short) - pamjax.total_cost(k - h / 2, short)) / h
    got = pamjax.cost_gradient(k, short, method="fdm", dk=h)
    assert float(got) == pytest.approx(float(expected), rel=1e-14)


def test_default_fdm_step_is_relative():
    assert float(fdm_step(1000.0)) == pytest.approx(1e-3)
    assert float(fdm_step(0.1)) == pytest.approx(1e-6)  # max(|K|, 1)


def test_grad_check_summary_and_flags(short):
    result = pamjax.grad_check(short, n=41)
    s = result.summary
    assert s["n_points"] == 41 == len(result.points) == result.k.size
    assert s["n_flagged"] == sum(p["kink"] for p in result.points) == int(result.kink.sum())
    # Off the flagged points autodiff and FDM agree to float64 precision (issue 3: median < 1e-6).
    assert s["median_rel_diff_unflagged"] < 1e-6
    for p in result.points:
        assert p["kink"] == (bool(p["events"]) or p["plateau"])
        assert set(p) >= {"k", "autodiff", "fdm", "kink", "rel_diff", "events", "plateau"}


def test_grad_check_flags_an_event_inside_a_wide_stencil(short):
    # With a 5 % stencil some event (a sign flip, saturation, ...) lies inside it at most K, and
    # there FDM and autodiff disagree; the check must say so rather than report agreement.
    result = pamjax.grad_check(short, ks=[50.0, 300.0, 2000.0], rel_step=0.05)
    flagged = [p for p in result.points if p["events"]]
    assert flagged, "no event found in a 5 % stencil"
    assert all(isinstance(e, str) for p in flagged for e in p["events"])


def test_kink_flag_is_honest(short):
    # Unflagged points must truly agree, with the default step, over a dense grid.
    result = pamjax.grad_check(short, n=81)
    for p in result.points:
        if not p["kink"]:
            assert p["rel_diff"] < 1e-4, p


def test_gradient_wrt_a_field_matches_fdm(short):
    # cost_gradient(wrt=field); every field at once: test_field_gradients_reverse_forward_and_fdm
    g = float(pamjax.cost_gradient(320.0, short, method="grad", wrt="K0"))
    f = float(pamjax.cost_gradient(320.0, short, method="fdm", wrt="K0"))
    assert abs(g) > 1e-6 and g == pytest.approx(f, rel=1e-5)


def test_field_gradients_reverse_forward_and_fdm(short):
    rev = pamjax.field_gradients(300.0, short, method="grad")
    fwd = pamjax.field_gradients(300.0, short, method="jvp")
    fdm = pamjax.field_gradients(300.0, short, method="fdm")
    assert set(rev) == set(fwd) == set(fdm)
    for name in rev:
        assert rev[name] == pytest.approx(fwd[name], rel=1e-10, abs=1e-12), name
    agree = [name for name in rev if fdm[name] == pytest.approx(rev[name], rel=1e-4, abs=1e-8)]
    assert len(agree) >= len(rev) - 2, (rev, fdm)  # a field may put an event in its stencil


def test_field_gradients_compile_once_per_method(short):
    from pamjax.model._gradients import _FIELD_DERIVATIVES

    pamjax.field_gradients(300.0, short)
    compiled = _FIELD_DERIVATIVES["grad"]._cache_size()
    again = pamjax.field_gradients(450.0, short.replace(B0=21.0))
    assert _FIELD_DERIVATIVES["grad"]._cache_size() == compiled
    assert again != pamjax.field_gradients(300.0, short)  # a new point, the same program


def test_gradient_is_vmappable_and_jittable(short):
    ks = jnp.asarray([20.0, 200.0, 2000.0])
    batched = jax.vmap(lambda k: pamjax.cost_gradient(k, short, method="fdm"))(ks)
    jitted = jax.jit(lambda k: pamjax.cost_gradient(k, short, method="fdm"))
    for k, b in zip(ks, batched, strict=True):
        # FDM divides round-off differences between batched and unbatched rollouts by dK.
        assert float(b) == pytest.approx(float(jitted(k)), rel=1e-6)


def test_bad_method_and_field(short):
    with pytest.raises(ValueError, match="method"):
        pamjax.cost_gradient(1.0, short, method="nope")
    with pytest.raises(ValueError, match="wrt"):
        pamjax.cost_gradient(1.0, short, wrt="T")
    with pytest.raises(ValueError):
        pamjax.grad_check(short, ks=[-1.0])


def test_penalty_gradient_is_that_of_abs_k(short):
    # Eq 21 for K <= 0: 10e10 + |K|, so df/dK = -1 there.
    assert float(pamjax.cost_gradient(-5.0, short, method="grad")) == pytest.approx(-1.0)
