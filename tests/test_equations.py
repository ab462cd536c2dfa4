"""Single-step values of eqs 8-9, 14 and 19 computed by hand, and the cost of eqs 20-21."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax import State, euler_step, smc, total_cost


@pytest.fixture
def s(paper):
    # Round numbers so every value below can be checked with a pocket calculator.
    return paper.replace(C1=2.0, C2=1.0, C3=3.0, M=0.5, L=2.0, g0=10.0, FL=10.0)


def test_euler_step_by_hand(s):
    x1, x2, u, k = 0.5, 1.0, 100.0, 300.0
    # eq 8: f = 2(F0-FL)/(m r) - 2(K0+K) x1/m - 2 B0 x2/m - 2 M g L sin x1/(m r^2)
    f = 2 * 5 / 75 - 2 * 340 * 0.5 / 15 - 2 * 20 * 1.0 / 15 - 2 * 0.5 * 10 * 2 * np.sin(0.5) / 375
    # eq 9: g = 2 (F1 - K1 x1 r - B1 x2 r) / (m r)
    g = 2 * (200 - 2 * 0.5 * 5 - 9 * 1.0 * 5) / 75
    nxt = euler_step(State(jnp.asarray(x1), jnp.asarray(x2)), u, k, s)
    assert float(nxt.x1) == pytest.approx(x1 + 0.035 * x2, rel=1e-14)
    assert float(nxt.x2) == pytest.approx(x2 + 0.035 * (f + g * u), rel=1e-14)


def test_controller_by_hand(s):
    x1, x2, k = 0.5, 1.0, 300.0
    f = 2 * 5 / 75 - 2 * 340 * 0.5 / 15 - 2 * 20 * 1.0 / 15 - 2 * 0.5 * 10 * 2 * np.sin(0.5) / 375
    g = 2 * (200 - 2 * 0.5 * 5 - 9 * 1.0 * 5) / 75
    e = 0.877 - 0.5
    delta = 2.0 * e - 1.0  # x2d - x2 with x2d = C1 e
    u = (e + 2.0 * (-1.0) - f + 1.0 * np.sign(delta) + 3.0 * delta) / g  # eq 14
    out = smc(State(jnp.asarray(x1), jnp.asarray(x2)), k, s)
    assert float(out.u_raw) == pytest.approx(u, rel=1e-13)
    assert float(out.u) == pytest.approx(np.clip(u, 0, 200), rel=1e-13)
    assert not bool(out.singular)


def test_controller_saturates(s):
    high = smc(State(jnp.asarray(0.0), jnp.asarray(0.0)), 300.0, s.replace(C3=1e4))
    low = smc(State(jnp.asarray(1.5), jnp.asarray(0.0)), 300.0, s.replace(C3=1e4))
    assert float(high.u) == 200.0 and float(high.u_raw) > 200.0
    assert float(low.u) == 0.0 and float(low.u_raw) < 0.0


def test_singular_gain_is_guarded(s):
    # g = 0 exactly when F1 = K1 x1 r + B1 x2 r: here x2 = (200 - 2*0.5*5)/(9*5).
    x2 = (200 - 5.0) / 45.0
    state = State(jnp.asarray(0.5), jnp.asarray(x2))
    out = smc(state, 300.0, s)
    assert bool(out.singular)
    assert float(out.u) in (0.0, 200.0)
    grad = jax.grad(lambda v: smc(State(jnp.asarray(0.5), v), 300.0, s).u)(jnp.asarray(x2))
    assert np.isfinite(float(grad))


def test_cost_is_eq20_summed(paper):
    sim = pamjax.simulate(300.0, paper)
    d = paper.xd - sim.trajectory.angle
    by_hand = np.sum(np.where(d > 0, d, -paper.alpha * d))  # eq 20 over x(0) ... x(S)
    assert len(sim.trajectory.angle) == paper.n_steps + 1
    assert float(total_cost(300.0, paper)) == pytest.approx(by_hand, rel=1e-12)


@pytest.mark.parametrize("k", [0.0, -1.0, -2500.0])
def test_nonpositive_k_penalty(paper, k):
    assert float(total_cost(k, paper)) == 10e10 + abs(k)
    if k < 0:
        assert float(jax.grad(total_cost)(k, paper)) == -1.0


def test_infeasible_penalty_dominates(paper):
    ks = jnp.geomspace(1.0, 1e4, 64)  # the paper's design range (Section III)
    assert float(jnp.max(jax.vmap(total_cost, (0, None))(ks, paper))) < pamjax.INFEASIBLE_COST
