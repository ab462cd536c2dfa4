"""Implicit-function dK*/dtheta on the smoothed cost, against finite perturbations of it."""

import dataclasses
import json

import jax
import pytest

import pamjax
from pamjax.analysis._implicit import DEFAULT_SMOOTHING, polish_minimum, resolve_smoothing
from pamjax.analysis._sensitivity import PARAMS
from pamjax.cli import main
from pamjax.optimize import grid_search

from helpers import fixed_gain, stack

EPS = 0.05  # smoothing width of these tests


@pytest.fixture(scope="module")
def smooth(paper):
    # The fixed gains over 1 s: the smoothed cost then has a single, well-curved minimum near
    # K = 330 N/m, so a small move of theta moves that minimum smoothly and finite differences
    # can resolve it.
    return fixed_gain(paper, horizon=1.0, smoothing=EPS)


@pytest.fixture(scope="module")
def k_start(smooth):
    return grid_search(smooth, 401).k_opt


@pytest.fixture(scope="module", params=["matched", "mismatch"])
def case(request, smooth, k_start):
    mode = request.param
    return mode, pamjax.implicit_sensitivity(smooth, k_start, PARAMS, mode=mode)


def test_implicit_matches_finite_perturbation_of_smoothed_cost(smooth, case):
    mode, result = case
    assert result.minimum and result.smoothing == EPS
    assert abs(result.grad) < 1e-10
    base = smooth.with_mode(mode)
    # Re-find the smoothed minimum after a small +-h move of each theta (Newton from K*, all 12
    # in one vmapped call) and difference centrally: the IFT derivative is that quotient's limit.
    hs = [1e-3 * max(1.0, abs(float(getattr(smooth, p)))) for p in PARAMS]
    moved = [base.perturb(p, sign * h) for p, h in zip(PARAMS, hs, strict=True)
             for sign in (1.0, -1.0)]  # fmt: skip
    polish = jax.jit(jax.vmap(polish_minimum, in_axes=(0, None)))
    ks = polish(stack(moved), result.k_opt)[0]
    for j, (p, h) in enumerate(zip(PARAMS, hs, strict=True)):
        fd = float(ks[2 * j] - ks[2 * j + 1]) / (2 * h)
        assert result.dk_dtheta[p] == pytest.approx(fd, rel=2e-3, abs=1e-4), p
        assert result.sensitivity[p] == abs(result.dk_dtheta[p])


def test_implicit_k0_matched_is_minus_one(case):
    # K0 + K_L is all the model sees in matched mode: moving K0 up moves the minimum down by as
    # much. In mismatch mode the controller still designs with the nominal K0, so it is not -1.
    mode, result = case
    if mode == "matched":
        assert result.dk_dtheta["K0"] == pytest.approx(-1.0, abs=1e-8)
    else:
        assert abs(result.dk_dtheta["K0"] + 1.0) > 1e-3


def test_smoothing_resolution(paper):
    exact = dataclasses.replace(paper, smoothing=0.0)
    assert resolve_smoothing(exact) == DEFAULT_SMOOTHING
    assert resolve_smoothing(exact, 0.3) == 0.3
    assert resolve_smoothing(dataclasses.replace(paper, smoothing=0.07)) == 0.07
    for bad in (-0.1, 0.0, float("inf"), float("nan")):
        with pytest.raises(pamjax.InputError):
            resolve_smoothing(exact, bad)


@pytest.mark.parametrize("kwargs", [{"k": -1.0}, {"params": ()}, {"params": ("nope",)}])
def test_implicit_bad_input(smooth, kwargs):
    args = {"k": 500.0, "params": ("K0",), **kwargs}
    with pytest.raises(pamjax.InputError):
        pamjax.implicit_sensitivity(smooth, args.pop("k"), **args)


def test_result_to_dict_is_the_cli_json_object(smooth, case, capsys):
    mode, result = case
    data = json.loads(json.dumps(result.to_dict()))
    assert list(data) == [
        "mode", "smoothing", "k_start", "k_opt", "grad", "curvature", "minimum", "dk_dtheta",
        "sensitivity",
    ]  # fmt: skip
    assert data["mode"] == mode and data["dk_dtheta"] == result.dk_dtheta
    assert data["sensitivity"] == {p: abs(v) for p, v in result.dk_dtheta.items()}
    sets = ["--set", "C1=2.5", "--set", "C2=16", "--set", "C3=36", "--set", "horizon=1.0"]
    argv = ["sensitivity", "--implicit", "--json", "--params", "B0", "--deltas", "10", "-10",
            "--grid-points", "201", "--mode", mode, "--smoothing", str(EPS), *sets]  # fmt: skip
    assert main(argv) == 0
    implicit = json.loads(capsys.readouterr().out)["implicit"]
    assert list(implicit) == list(data) and implicit["smoothing"] == EPS
