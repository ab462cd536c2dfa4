"""`pamjax optimize` and `pamjax grad-check`: JSON contract, exit codes, plots."""

import json

import pytest

from pamjax.cli import main

SHORT = ["--set", "horizon=1.0"]


def _json(capsys, argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_optimize_gdm_json(capsys, tmp_path):
    plot = tmp_path / "opt.png"
    data = _json(capsys, ["optimize", *SHORT, "--starts", "10", "3000", "--plot", str(plot)])
    assert data["method"] == "gdm"
    assert [r["k_start"] for r in data["runs"]] == [10.0, 3000.0]
    for r in data["runs"]:
        assert set(r) >= {"k_start", "k_opt", "cost", "iterations"}
    best = min(data["runs"], key=lambda r: r["cost"])
    assert data["best"] == {"k_opt": best["k_opt"], "cost": best["cost"]}
    assert plot.stat().st_size > 10_000


def test_optimize_literal_walk(capsys):
    data = _json(capsys, ["optimize", *SHORT, "--starts", "300", "--walk", "literal"])
    assert data["walk"] == "literal"
    # The literal reading stops after 10 walks in a row without an improvement.
    assert data["runs"][0]["walks"] >= 10


def test_optimize_grid_and_adam(capsys):
    grid = _json(capsys, ["optimize", *SHORT, "--method", "grid", "--grid-points", "301"])
    assert grid["runs"][0]["k_start"] is None and grid["runs"][0]["iterations"] == 301
    adam = _json(
        capsys, ["optimize", *SHORT, "--method", "adam", "--starts", "300", "--steps", "20"]
    )
    assert adam["method"] == "adam" and len(adam["runs"]) == 1
    # The grid is the reference: nothing beats it by more than its resolution allows.
    assert adam["best"]["cost"] >= grid["best"]["cost"] * 0.95


def test_optimize_design(capsys):
    data = _json(
        capsys,
        ["optimize", *SHORT, "--method", "adam", "--design", "k,FL", "--starts", "500", "5000",
         "--steps", "10"],
    )  # fmt: skip
    assert data["design"] == ["k", "FL"]
    assert all(set(run["opt"]) == {"k", "FL"} for run in data["runs"])
    costs = [run["cost"] for run in data["runs"]]
    assert costs[0] != costs[1]  # two different runs, so "best" has a choice to make
    best = data["runs"][costs.index(min(costs))]
    assert data["best"] == {"k_opt": best["k_opt"], "cost": best["cost"], "opt": best["opt"]}


def test_grad_check_json(capsys):
    data = _json(capsys, ["grad-check", *SHORT, "--n", "9"])
    assert len(data["points"]) == 9
    assert set(data["points"][0]) >= {"k", "autodiff", "fdm", "kink"}
    assert data["summary"]["n_points"] == 9


@pytest.mark.parametrize(
    "argv",
    [
        ["optimize", "--method", "newton"],
        ["optimize", "--starts", "abc"],
        ["optimize", "--design", "k,FL"],  # gdm has no multi-variable design
        ["optimize", "--design", "k,nope", "--method", "adam"],
        ["optimize", "--method", "adam", "--starts", "-5"],
        ["optimize", "--seed", "-1"],
        ["grad-check", "--k", "0"],
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pamjax: error:")
