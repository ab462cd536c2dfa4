"""Calibration: the shipped preset is what its recorded fit says; the fit is reproducible."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax import _paper_values as pv
from pamjax.analysis._calibrate import _batched_loss, calibrate, calibration_record
from pamjax.cli import main


def test_preset_matches_its_record(paper):
    meta = calibration_record("paper")
    assert tuple(meta["ks"]) == pv.TABLE_KS and tuple(meta["targets"]) == pv.TABLE_V_SIM
    costs = jax.vmap(pamjax.total_cost, (0, None))(jnp.asarray(pv.TABLE_KS), paper)
    np.testing.assert_allclose(np.asarray(costs), meta["fitted"], rtol=1e-5)
    assert meta["command"].startswith("pamjax calibrate")


def test_preset_within_five_percent_of_table_v(paper):
    costs = jax.vmap(pamjax.total_cost, (0, None))(jnp.asarray(pv.TABLE_KS), paper)
    rel = np.asarray(costs) / np.asarray(pv.TABLE_V_SIM) - 1
    assert np.all(np.abs(rel) < 0.05), rel


@pytest.fixture(scope="module")
def small_fit(paper):
    kw = dict(horizons=(2.0,), samples=256, refine=4, steps=20, seed=3, show_progress=False)
    return calibrate(paper, **kw), kw


def test_calibration_is_reproducible(paper, small_fit):
    first, kw = small_fit
    again = calibrate(paper, **kw)
    assert again == first


def test_refinement_never_worse_than_global_stage(paper, small_fit):
    result, kw = small_fit
    draws = jax.random.uniform(
        jax.random.PRNGKey(kw["seed"]),
        (kw["samples"], 3),
        minval=np.log(10.0) * np.array([-1.0, -2.0, -2.0]),
        maxval=np.log(10.0) * np.array([2.0, 4.0, 4.0]),
    )
    s = paper.replace(horizon=2.0)
    raw = _batched_loss(draws, s, jnp.asarray(pv.TABLE_KS), jnp.asarray(pv.TABLE_V_SIM))
    assert result.loss <= float(jnp.min(raw)) + 1e-15
    refit = result.apply(paper)
    costs = jax.vmap(pamjax.total_cost, (0, None))(jnp.asarray(pv.TABLE_KS), refit)
    np.testing.assert_allclose(np.asarray(costs), result.fitted, rtol=1e-12)
    assert result.loss == pytest.approx(np.mean(np.square(result.relative_residuals)))


def test_cli_calibrate_writes_a_loadable_preset(capsys, tmp_path):
    out = tmp_path / "mine.toml"
    argv = ["calibrate", "--json", "--horizons", "2", "--samples", "64", "--refine", "2"]
    code = main([*argv, "--steps", "5", "--write", str(out)])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["written"] == str(out)
    loaded = pamjax.load_toml(out)
    assert loaded.C1 == pytest.approx(data["gains"]["C1"])
    assert loaded.horizon == data["horizon_s"] == 2.0
