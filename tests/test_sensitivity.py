"""Eq 23 / Tables VI-VII: the batched re-optimisation, the K0 structural relation, the CLI."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
from pamjax.analysis._sensitivity import PARAMS
from pamjax.cli import main
from pamjax.optimize import k_grid
from pamjax.optimize._grid import refined_optimum

from helpers import fixed_gain


@pytest.fixture(scope="module")
def short(paper):
    return fixed_gain(paper)


@pytest.mark.parametrize("deltas", [(20.0, 10.0, -10.0, -20.0), (7.0, -3.0)])
def test_k0_matched_sensitivity_is_exactly_one(short, deltas):
    # K0 and K_L enter eq 8 (controller and plant alike, in matched mode) only as K0 + K_L. On an
    # integer grid with integer deltas every sum K0 + d + (k - d) is exact in float64, so the
    # perturbed cost landscape is the nominal one shifted by -d bit for bit: K* moves by exactly
    # -d and eq 23 gives exactly 1.
    ks = jnp.arange(100.0, 3000.0, 1.0)
    result = pamjax.sensitivity_table(
        short, "matched", deltas=deltas, params=("K0",), ks=ks, n_fine=0
    )
    (row,) = result.rows
    assert row.k_shifts == tuple(-d for d in deltas)
    assert row.sensitivity == 1.0
    # and the nominal K* is the grid minimum itself
    costs = np.asarray([pamjax.total_cost(k, short) for k in np.asarray(ks)[::97]])
    assert result.cost <= costs.min()


def test_k0_relation_holds_on_default_refined_grid(short):
    result = pamjax.sensitivity_table(short, "matched", params=("K0",))
    (row,) = result.rows
    np.testing.assert_allclose(row.k_shifts, [-20.0, -10.0, 10.0, 20.0], atol=1e-6)
    assert abs(row.sensitivity - 1.0) < 1e-7


def test_batched_table_equals_one_by_one(short):
    # The single vmapped call must give what a Python loop of independent searches gives.
    ks = k_grid(301)
    deltas = (10.0, -10.0)
    params = ("B0", "F1")
    result = pamjax.sensitivity_table(
        short, "mismatch", deltas=deltas, params=params, ks=ks, n_fine=11
    )
    base = short.with_mismatched_model()
    one_by_one = jax.jit(refined_optimum, static_argnums=2)
    k_nom = float(one_by_one(base, ks, 11)[0])
    assert result.k_opt == pytest.approx(k_nom, rel=0, abs=1e-9)
    for row in result.rows:
        for d, shift in zip(row.deltas, row.k_shifts, strict=True):
            k_one = float(one_by_one(base.perturb(row.param, d), ks, 11)[0])
            assert shift == pytest.approx(k_one - k_nom, abs=1e-9)
        expected = np.mean([abs(s / d) for s, d in zip(row.k_shifts, deltas, strict=True)])
        assert row.sensitivity == pytest.approx(expected)


def test_modes_move_the_right_model(short):
    frozen = short.with_mismatched_model().replace(B1=float(short.B1) + 1.0)
    mismatch = frozen.with_mode("mismatch").perturb("B1", 5.0)
    assert float(mismatch.B1) == float(short.B1) + 6.0
    assert float(mismatch.controller_muscle().B1) == float(short.B1)  # the frozen model stays
    # matched: whatever model the scenario carried is dropped, so the controller follows the plant
    matched = frozen.with_mode("matched").perturb("B1", 5.0)
    assert matched.model is None
    assert float(matched.controller_muscle().B1) == float(short.B1) + 6.0
    with pytest.raises(pamjax.InputError, match="mode"):
        short.with_mode("both")


def test_relative_deltas_scale_with_nominal(short):
    ks = k_grid(201)
    rel = pamjax.sensitivity_table(
        short, deltas=(10.0,), params=("F1",), relative=True, ks=ks, n_fine=0
    )
    absolute = pamjax.sensitivity_table(
        short, deltas=(0.1 * float(short.F1),), params=("F1",), ks=ks, n_fine=0
    )
    assert rel.rows[0].k_shifts == absolute.rows[0].k_shifts
    assert rel.rows[0].sensitivity == pytest.approx(absolute.rows[0].sensitivity)
    assert rel.rows[0].deltas == (10.0,)


def test_to_dict_contract(short):
    result = pamjax.sensitivity_table(short, deltas=(10.0, -10.0), ks=k_grid(101), n_fine=0)
    data = json.loads(json.dumps(result.to_dict()))
    assert {"mode", "k_opt", "rows"} <= set(data)
    assert data["mode"] == "matched"
    assert [r["param"] for r in data["rows"]] == list(PARAMS)
    for r in data["rows"]:
        assert set(r) == {"param", "deltas", "k_shifts", "sensitivity", "applied"}
        assert len(r["k_shifts"]) == 2 and len(r["applied"]) == 2
    assert data["notes"] == [n for n in data["notes"] if isinstance(n, str)]
    assert "K0" in result.text() and "17.062" in result.text()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mode": "both"},
        {"method": "adam"},
        {"deltas": (10.0, 0.0)},
        {"params": ("C1",)},
        {"params": ()},
        {"params": ("M",), "relative": True},  # M = 0: a % of it moves nothing
    ],
)
def test_bad_input(short, kwargs):
    with pytest.raises(pamjax.InputError):
        pamjax.sensitivity_table(short, ks=k_grid(11), **kwargs)


def test_gdm_method_runs_the_paper_optimiser(short):
    # method="gdm" re-finds every K* with pamjax.optimize's GDM + random walk in one batched
    # call; each reported K* must be a point whose cost is the cost reported, and no worse than
    # the starts it began from.
    starts = (100.0, 1000.0)
    result = pamjax.sensitivity_table(
        short, method="gdm", deltas=(10.0,), params=("B0",),
        gdm_options={"starts": starts, "max_iter": 200, "seed": 3},
    )  # fmt: skip
    assert result.method == "gdm"
    assert result.cost == pytest.approx(float(pamjax.total_cost(result.k_opt, short)), rel=1e-12)
    assert result.cost <= min(float(pamjax.total_cost(k, short)) for k in starts)
    assert np.isfinite(result.rows[0].sensitivity)


def test_cli_sensitivity_json(capsys):
    code = main(
        ["sensitivity", "--json", "--params", "K0", "B0", "--deltas", "10", "-10",
         "--grid-points", "201", "--set", "horizon=1.5", "--mode", "mismatch"]
    )  # fmt: skip
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["mode"] == "mismatch"
    assert [r["param"] for r in data["rows"]] == ["K0", "B0"]
    assert data["rows"][0]["deltas"] == [10.0, -10.0]


def test_cli_sensitivity_bad_mode_exits_2(capsys):
    assert main(["sensitivity", "--mode", "sideways"]) == 2
    err = capsys.readouterr().err
    assert "sideways" in err and len(err.strip().splitlines()) == 1
