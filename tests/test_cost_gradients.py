"""Autodiff of the cost (grad and jvp) against central differences where the cost is smooth."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pamjax import total_cost

from helpers import central_difference


@pytest.fixture(scope="module")
def smooth(paper):
    # A settled, non-chattering controller with the smoothed sign, clip and eq-20 branch: the cost
    # is then a smooth function of K and of every numeric field.
    return dataclasses.replace(paper, C1=3.0, C2=0.5, C3=5.0, smoothing=0.02, horizon=2.0)


@pytest.mark.parametrize("k", [40.0, 300.0, 2500.0, 8000.0])
def test_grad_and_jvp_in_k(smooth, k):
    fd = central_difference(lambda v: float(total_cost(v, smooth)), k)
    grad = float(jax.grad(total_cost)(k, smooth))
    _, tangent = jax.jvp(lambda v: total_cost(v, smooth), (jnp.asarray(k),), (jnp.asarray(1.0),))
    assert grad == pytest.approx(fd, rel=1e-5, abs=1e-9)
    assert float(tangent) == pytest.approx(grad, rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("field", ["K1", "B0", "B1", "F1", "C3", "xd", "alpha"])
def test_grad_in_scenario_fields(smooth, field):
    k = 300.0
    x0 = float(getattr(smooth, field))

    def f(v):
        return total_cost(k, dataclasses.replace(smooth, **{field: v}))

    fd = central_difference(lambda v: float(f(v)), x0)
    grad = float(jax.grad(f)(x0))
    assert grad == pytest.approx(fd, rel=1e-5, abs=1e-8)


def test_exact_cost_grad_matches_fd_on_a_smooth_piece(paper):
    # Without smoothing the cost is piecewise smooth: between switches the two agree too. A
    # gentle controller that never saturates and never lets D change sign is one such piece.
    s = dataclasses.replace(paper, C1=3.0, C2=0.0, C3=5.0, horizon=2.0, xd=0.3)
    f = lambda v: total_cost(300.0, dataclasses.replace(s, C3=v))  # noqa: E731
    fd = central_difference(lambda v: float(f(v)), 5.0)
    assert float(jax.grad(f)(5.0)) == pytest.approx(fd, rel=1e-5)
    assert abs(fd) > 1e-3  # a real slope, not a flat piece


@pytest.mark.parametrize("m_load", [0.0, 0.25])
def test_load_derivative_is_exact_at_zero_load(smooth, m_load):
    # The load term skips its sine when M = 0 (a custom JVP keeps d/dM); check grad and jvp in M
    # against a central difference, at M = 0 and away from it, and under a batch of loads.
    s = dataclasses.replace(smooth, L=50.0)  # a lever long enough that the load matters

    def f(m):
        return total_cost(300.0, dataclasses.replace(s, M=m))

    fd = central_difference(lambda v: float(f(v)), m_load)
    assert abs(fd) > 1e-6
    assert float(jax.grad(f)(m_load)) == pytest.approx(fd, rel=1e-5)
    _, tangent = jax.jvp(f, (jnp.asarray(m_load),), (jnp.asarray(1.0),))
    assert float(tangent) == pytest.approx(fd, rel=1e-5)
    loads = jnp.asarray([0.0, m_load, 0.5])
    batched = jax.vmap(f)(loads)
    assert np.allclose(np.asarray(batched), [float(f(v)) for v in loads], rtol=1e-12)
