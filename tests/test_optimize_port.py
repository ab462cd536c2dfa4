"""The plain-Python GDM port (benchmarks/baselines/python_gdm.py) runs the same algorithm."""

import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from pamjax.optimize import GdmConfig, gdm_multistart, start_keys, walk_signs_at

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repo root holds benchmarks/
from benchmarks.baselines import python_gdm


@pytest.fixture(scope="module")
def short(paper):
    return paper.replace(horizon=1.0)


def test_defaults_match():
    config = GdmConfig()
    for name, value in python_gdm.DEFAULTS.items():
        assert getattr(config, name) == value, name


def test_table_i_matches():
    from pamjax.optimize import table_steps

    for k in (-3.0, 0.0, 7.0, 10.0, 10.5, 50.0, 120.0, 200.0, 333.0, 5000.0, 9000.0):
        v1, v2 = table_steps(k)
        assert python_gdm.table_steps(k) == (float(v1), float(v2)), k


def test_same_k_star_without_randomness(short):
    starts = [150.0, 4000.0]
    ours = gdm_multistart(short, starts, random_walk=False, max_iter=300)
    port = python_gdm.gdm_multistart(short, starts, random_walk=False, max_iter=300)
    np.testing.assert_allclose(port["k_opt"], ours.k_opt, rtol=1e-9)
    assert port["iterations"] == ours.iterations.tolist()


def test_same_k_star_with_the_same_walk_signs(short):
    starts, seed, max_iter = [10.0, 2000.0], 5, 250
    keys = start_keys(seed, len(starts))
    signs_at = jax.jit(walk_signs_at, static_argnums=2)

    def replay(i, it):
        return np.asarray(signs_at(keys[i], it, GdmConfig().max_walk_length)).tolist()

    ours = gdm_multistart(short, starts, seed=seed, max_iter=max_iter)
    port = python_gdm.gdm_multistart(short, starts, sign_source=replay, max_iter=max_iter)
    np.testing.assert_allclose(port["k_opt"], ours.k_opt, rtol=1e-9)
    np.testing.assert_allclose(port["cost"], ours.cost, rtol=1e-9)
    assert port["iterations"] == ours.iterations.tolist()
    assert port["walks"] == ours.walks.tolist()


def test_own_rng_is_deterministic(short):
    a = python_gdm.gdm_multistart(short, [300.0], seed=1, max_iter=40)
    b = python_gdm.gdm_multistart(short, [300.0], seed=1, max_iter=40)
    assert a == b
