"""Robust K: the minimiser of the expected (or quantile) cost over the tolerance distribution."""

import argparse
import json

import numpy as np
import pytest

import pamjax
from pamjax.analysis._distributions import Dist
from pamjax.cli._optimize import add_robust_arguments, run_robust

from helpers import FIXED, fixed_gain

SPEC = (Dist("B0", "uniform", 10.0), Dist("F1", "uniform", 5.0))
SMALL = {"grid_points": 41, "n_fine": 9, "chunk": 64}


@pytest.fixture(scope="module")
def short(paper):
    return fixed_gain(paper)


@pytest.fixture(scope="module")
def robust(short):
    return pamjax.robust_optimum(short, 48, seed=5, spec=SPEC, **SMALL)


def test_objective_is_the_sweep_mean_at_the_robust_k(short, robust):
    # Same seed, same samples: a sweep at the chosen K must see exactly the objective reported.
    sw = pamjax.sweep(short, 48, 5, k=robust.k_robust, spec=SPEC)
    assert robust.objective == pytest.approx(np.mean(sw.costs), rel=1e-12)
    at_nominal = pamjax.sweep(short, 48, 5, k=robust.k_nominal, spec=SPEC)
    assert robust.objective_at_nominal == pytest.approx(np.mean(at_nominal.costs), rel=1e-12)


def test_landscape_is_the_sweep_mean_at_every_k(short, robust):
    # The objective J(K) on the grid, recomputed independently: a sweep of the same samples at a
    # few of the grid's K (the coarse ends, the nominal K*, the refined neighbourhood).
    picks = [0, robust.ks.size // 3, int(np.searchsorted(robust.ks, robust.k_nominal)), -1]
    picks.append(int(np.argmin(robust.objectives)))
    for i in picks:
        sw = pamjax.sweep(short, 48, 5, k=float(robust.ks[i]), spec=SPEC)
        assert robust.objectives[i] == pytest.approx(np.mean(sw.costs), rel=1e-12), i
    assert robust.ks[picks[2]] == robust.k_nominal


def test_without_tolerance_robust_is_nominal(short):
    # Zero-width distribution: J(K) is the nominal cost, so the robust K is the nominal K*
    # (up to the grids' resolution) and its objective is the nominal cost.
    flat = tuple(d._replace(width=0.0) for d in SPEC)  # same structure: no recompile
    r = pamjax.robust_optimum(short, 4, seed=0, spec=flat, **SMALL)
    assert r.objective == pytest.approx(r.nominal_cost, rel=1e-6)
    assert r.objective_at_nominal == pytest.approx(r.nominal_cost, rel=1e-12)
    assert r.nominal_cost_at_robust == pytest.approx(r.objective, rel=1e-12)


def test_quantile_objective(short):
    q = pamjax.robust_optimum(short, 48, seed=5, spec=SPEC, quantile=0.9, **SMALL)
    sw = pamjax.sweep(short, 48, 5, k=q.k_robust, spec=SPEC)
    assert q.objective == pytest.approx(np.quantile(sw.costs, 0.9), rel=1e-12)
    assert q.objective_name == "q0.9"


@pytest.mark.parametrize(
    "kwargs", [{"samples": 0}, {"quantile": 1.0}, {"quantile": -0.2}, {"seed": -1}]
)
def test_bad_input(short, kwargs):
    args = {"samples": 4, **kwargs}
    with pytest.raises(pamjax.InputError):
        pamjax.robust_optimum(short, args.pop("samples"), spec=SPEC, **args, **SMALL)


def test_cli_hook(short, robust, monkeypatch):
    # The options reach robust_optimum as given (the test's small grids patched in, so the run
    # is the fixture's own and its compiled program is reused).
    import pamjax.analysis._robust as robust_module

    real = robust_module.robust_optimum
    monkeypatch.setattr(
        robust_module, "robust_optimum", lambda *a, **kw: real(*a, **{**kw, **SMALL})
    )
    parser = argparse.ArgumentParser()
    parser.add_argument("--seed", type=int, default=0)  # as `optimize` has its own
    parser.add_argument("--plot")
    add_robust_arguments(parser)
    args = parser.parse_args(
        ["--robust", "--samples", "48", "--seed", "5", "--dist", "B0=uniform:10%",
         "--dist", "F1=uniform:5%"]
    )  # fmt: skip
    data, text = run_robust(args, short)
    data = json.loads(json.dumps(data))
    assert data["best"] == {"k_opt": robust.k_robust, "cost": robust.objective}
    assert data["robust"]["samples"] == 48 and data["robust"]["seed"] == 5
    assert "robust K" in text and "nominal K*" in text


def test_optimize_robust_subcommand(robust, monkeypatch, capsys, tmp_path):
    import pamjax.analysis._robust as robust_module
    from pamjax.cli import main

    real = robust_module.robust_optimum
    monkeypatch.setattr(
        robust_module, "robust_optimum", lambda *a, **kw: real(*a, **{**kw, **SMALL})
    )
    sets = [arg for name, value in FIXED.items() for arg in ("--set", f"{name}={value}")]
    plot = tmp_path / "robust.png"
    code = main(
        ["optimize", "--robust", "--samples", "48", "--seed", "5", "--json", *sets,
         "--dist", "B0=uniform:10%", "--dist", "F1=uniform:5%", "--plot", str(plot)]
    )  # fmt: skip
    assert code == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 10_000
    data = json.loads(capsys.readouterr().out)
    assert data["best"] == {"k_opt": robust.k_robust, "cost": robust.objective}
    assert data["runs"][0]["k_opt"] == robust.k_robust
    assert main(["optimize", "--robust", "--quantile", "1.5"]) == 2
