"""Smoothing (issue 3): eps -> 0 recovers the exact cost; smoothed autodiff = smoothed FDM."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax.model import _smooth


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(horizon=1.0)


def test_pieces_converge_to_exact():
    x = jnp.linspace(-2.0, 2.0, 40)  # no exact zero
    eps = (0.1, 0.01, 0.001)
    sign_err = [float(jnp.max(jnp.abs(_smooth.sign(x, e) - jnp.sign(x)))) for e in eps]
    assert sign_err[0] > sign_err[1] > sign_err[2]
    assert sign_err[2] < 1e-12  # |x| >= 0.05 here: tanh(50) is 1 to round-off
    for eps in (1e-2, 1e-4, 1e-6):
        # eps softplus(x/eps) - max(x, 0) lies in (0, eps log 2].
        assert float(jnp.max(jnp.abs(_smooth.relu(x, eps) - jnp.maximum(x, 0)))) <= eps * np.log(2)
    u = jnp.linspace(-50.0, 250.0, 31)
    exact = jnp.clip(u, 0.0, 200.0)
    err = [float(jnp.max(jnp.abs(_smooth.clip(u, 200.0, e) - exact))) for e in (1e-2, 1e-4, 1e-6)]
    assert err[0] > err[1] > err[2] and err[2] < 1e-3


def test_smoothed_cost_converges_to_exact(short):
    ks = (60.0, 320.0, 2000.0)
    exact = np.array([float(pamjax.total_cost(k, short)) for k in ks])
    errors = []
    for eps in (1e-2, 1e-4, 1e-6, 1e-8):
        smooth = short.replace(smoothing=eps)
        approx = np.array([float(pamjax.total_cost(k, smooth)) for k in ks])
        errors.append(np.max(np.abs(approx - exact) / exact))
    assert errors[-1] < 1e-4, errors
    assert errors[-1] <= errors[0]


@pytest.mark.parametrize("eps", [1e-1, 1e-2])
def test_smoothed_autodiff_equals_smoothed_fdm_everywhere(short, eps):
    smooth = short.replace(smoothing=eps)
    ks = jnp.geomspace(10.0, 10000.0, 25)
    grad = jax.vmap(lambda k: pamjax.cost_gradient(k, smooth, method="grad"))(ks)
    # The default relative step (1e-6 K): the smoothed cost still varies on scales ~1e-4 K at
    # eps = 0.01 (tanh(Delta / eps) is steep), so a wider stencil would measure curvature.
    fdm = jax.vmap(lambda k: pamjax.cost_gradient(k, smooth, method="fdm"))(ks)
    # Where the slope is ~0 (plateaus) the FDM's own round-off, ~eps64 |f| / dK per evaluation,
    # is all that is left of its value: allow 10x that bound on top of the relative tolerance.
    costs = jax.vmap(pamjax.total_cost, (0, None))(ks, smooth)
    roundoff = (
        10 * jnp.finfo(jnp.float64).eps * jnp.abs(costs) / pamjax.model._gradients.fdm_step(ks)
    )
    excess = np.asarray(jnp.abs(grad - fdm) / (1e-4 * jnp.abs(grad) + roundoff))
    # No kinks any more: every point agrees, not only the median.
    assert excess.max() < 1.0, (np.asarray(ks)[excess.argmax()], excess.max())
