"""optax on log K (smoothed gradient, exact score) and the multi-variable design."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax import InputError
from pamjax.optimize import design_optimize, optax_optimize
from pamjax.optimize._design import parse_design
from pamjax.optimize._optax import make_optimizer, optax_minimize


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(horizon=1.0)


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
def test_optax_never_worsens_its_start_and_reports_exact_cost(short, optimizer):
    starts = [100.0, 3000.0]
    r = optax_optimize(short, starts, optimizer=optimizer, steps=60)
    for k0, k, c in zip(starts, r.k_opt, r.cost, strict=True):
        assert c <= float(pamjax.total_cost(k0, short)) + 1e-12  # the start is iterate 0
        assert c == pytest.approx(float(pamjax.total_cost(k, short)), rel=1e-9)
        assert 1.0 <= k <= 1e5  # log K stays in its box
    assert r.k_history.shape == (2, 60)
    data = json.loads(json.dumps(r.to_dict()))
    assert data["k_opt"] == r.k_opt.tolist() and len(data["cost_history"][1]) == 60


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
def test_optax_core_converges_on_a_smooth_bowl(optimizer):
    # A quadratic in log K with its minimum at K = 321 N/m: the core must find it.
    bowl = lambda p: 10.0 * (p["log_k"] - jnp.log(321.0)) ** 2  # noqa: E731
    tx = make_optimizer(optimizer, 0.05 if optimizer == "adam" else 0.02)
    run = optax_minimize(bowl, bowl, {"log_k": jnp.log(20.0)}, tx, 400)
    assert float(jnp.exp(run.params_opt["log_k"])) == pytest.approx(321.0, rel=1e-3)


def test_design_k_and_fl(short):
    d = design_optimize(short, "k,FL", [200.0, 2000.0], steps=40)
    assert d.names == ("k", "FL")
    assert set(d.opt) == {"k", "FL"}
    np.testing.assert_allclose(d.start["FL"], float(short.FL))
    for i in range(2):
        s = short.replace(FL=float(d.opt["FL"][i]))
        assert d.cost[i] == pytest.approx(float(pamjax.total_cost(d.opt["k"][i], s)), rel=1e-9)
        start_cost = float(pamjax.total_cost(d.start["k"][i], short))
        assert d.cost[i] <= start_cost + 1e-12
    data = json.loads(json.dumps(d.to_dict()))
    assert data["names"] == ["k", "FL"] and data["opt"]["FL"] == d.opt["FL"].tolist()


def test_parse_design():
    assert parse_design("k,FL") == ("k", "FL")
    assert parse_design(" k , C2 ") == ("k", "C2")
    for bad in ("FL", "k,nope", "k,k", "k,,FL"):
        with pytest.raises(InputError):
            parse_design(bad)


def test_bad_optax_input(short):
    with pytest.raises(InputError):
        optax_optimize(short, [0.0])
    with pytest.raises(InputError):
        optax_optimize(short, [10.0], optimizer="lbfgs")
    with pytest.raises(ValueError, match="> 0"):
        design_optimize(short.replace(FL=0.0), "k,FL", [10.0])
