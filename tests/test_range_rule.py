"""One range check for every scenario a command builds, perturbs, sweeps or searches
(`pamjax.model._ranges`), and no internal sentinel (eq 21's penalty, the unstable +inf) printed
as a result. Generated cases: values drawn across every field's range, springs across K0 + K = 0,
perturbations of every size."""

import dataclasses
import math
import sys

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import pamjax
from pamjax import InputError
from pamjax.analysis._distributions import Dist, check_reach, reach, sample_scenario
from pamjax.analysis._sensitivity import perturbations_in_range, sensitivity_table
from pamjax.cli import main
from pamjax.model._cost import INFEASIBLE_COST, costs_at
from pamjax.model._ranges import FIELD_LIMITS, RANGES, check_spring, clip_to_range
from pamjax.model._scenario import NUMERIC_FIELDS
from pamjax.optimize import grid_search

from helpers import fixed_gain

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
#: Values of every size and sign, the limits themselves included.
VALUES = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False),
    st.sampled_from([0.0, -0.0, math.pi, -math.pi, 1e300, -1e300, 100.0, 100.0001, 1e-300]),
)


def _inside(name, value):
    if name in FIELD_LIMITS:
        lo, hi, strict, _ = FIELD_LIMITS[name]
        return lo < value <= hi if strict else lo <= value <= hi
    hard = RANGES[name].hard if name in RANGES else None
    if hard is None:
        return True
    lo, hi, strict = hard
    return lo < value < hi if strict else lo <= value <= hi


@pytest.fixture(scope="module")
def short(paper):
    return fixed_gain(paper, horizon=0.5)


@SETTINGS
@given(name=st.sampled_from(sorted(NUMERIC_FIELDS)), value=VALUES)
def test_every_field_is_refused_outside_its_meaning(paper, name, value):
    """The Python API and `--set` give one answer: accepted exactly inside the field's range."""
    try:
        paper.replace(**{name: value})
        accepted = True
    except InputError:
        accepted = False
    if name in FIELD_LIMITS or (name in RANGES and RANGES[name].hard is not None):
        assert accepted == _inside(name, value), (name, value)
    if not accepted:
        err = _refused(["params", "--set", f"{name}={value!r}"])
        assert name in err


def _refused(argv):
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    assert code == 2, (argv, out.getvalue(), err.getvalue())
    lines = err.getvalue().splitlines()
    assert out.getvalue() == "" and "Traceback" not in err.getvalue(), err.getvalue()
    assert lines and lines[-1].startswith("pamjax: error: "), lines
    return lines[-1]


def _output(argv):
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(k0=st.floats(-500, 100), k=st.floats(-50, 600))
@example(k0=0.0, k=1.11254e-308)  # a subnormal K: XLA on a CPU reads it as 0 (check_spring)
def test_cost_and_simulate_never_print_the_penalty(k0, k):
    """`cost` and `simulate` at any (K0, K): a cost below the penalty, or exit 2 naming K.
    "> 0" is at least the smallest normal float, as `check_spring` says."""
    setting = ["--set", f"K0={k0!r}", "--set", "horizon=0.5", "--json"]
    for command in ("cost", "simulate"):
        code, out, err = _output([command, "--k", repr(k), *setting])
        if k >= sys.float_info.min and k0 + k >= sys.float_info.min:
            assert code == 0, err
            if command == "cost":
                assert "1e+11" not in out and float(out.split('"cost": ')[1].split("}")[0]) < 1e10
        else:
            assert code == 2 and out == "" and "k" in err.splitlines()[-1].lower(), (k0, k, err)


@SETTINGS
@given(k0=st.floats(-1e4, 1e3), k=st.floats(-1e4, 1e4))
def test_check_spring_is_the_penalty_rule(short, k0, k):
    """The host rule (`check_spring`) and the traced one (eq 21's penalty branch) agree."""
    s = dataclasses.replace(short, K0=k0)
    cost = float(costs_at(np.array([k]), s)[0])
    try:
        check_spring(k, s)
        assert cost < INFEASIBLE_COST or not np.isfinite(cost)
    except InputError:
        assert cost >= INFEASIBLE_COST


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(k0=st.floats(-3000, 50))
def test_searches_stay_feasible(short, k0):
    """The grid (and so the robust and sensitivity grids) returns a feasible K* or refuses."""
    s = dataclasses.replace(short, K0=k0)
    try:
        g = grid_search(s, n=64)
    except InputError as exc:
        assert "feasible" in str(exc) or "stable" in str(exc)
        return
    assert g.k_opt + k0 > 0 and g.cost < INFEASIBLE_COST
    costs = np.asarray(g.costs)
    assert np.all(~np.isfinite(costs) | (costs < INFEASIBLE_COST))  # no penalty shown: no cost


@SETTINGS
@given(
    name=st.sampled_from(["K0", "K1", "B0", "B1", "B2", "B3", "F0", "F1", "m", "r", "FL", "L"]),
    deltas=st.lists(st.floats(-1e3, 1e3).filter(lambda d: d != 0), min_size=1, max_size=4),
)
def test_every_perturbation_is_range_checked(paper, name, deltas):
    """A perturbed scenario is inside every range: clipped onto a non-strict bound (and said),
    or refused; never built outside."""
    try:
        applied, note = perturbations_in_range(paper, name, deltas)
    except InputError as exc:
        assert name in str(exc)
        return
    nominal = float(getattr(paper, name))
    for asked, d in zip(deltas, applied, strict=True):
        paper.replace(**{name: nominal + d})  # inside the ranges: no InputError
        if d != asked:
            assert clip_to_range(name, nominal + asked) == nominal + d
            assert "clipped" in note


def test_sensitivity_clips_the_paper_deltas_with_a_word(short):
    """Table VI's absolute -20 takes B1 = 9 to -11: clipped to 0 and noted; K1 -> -18 noted."""
    ks = np.geomspace(10, 1e4, 41)
    r = sensitivity_table(short, params=("B1", "K1"), ks=ks, n_fine=5)
    b1, k1 = r.rows
    assert b1.applied == (20.0, 10.0, -9.0, -9.0)
    assert k1.applied == (20.0, 10.0, -10.0, -20.0)
    assert any("B1 -10, -20 clipped to B1 = 0" in n for n in r.notes)
    assert any("K1 = -8, -18 is outside its nominal range" in n for n in r.notes)
    err = _output(["sensitivity", "--params", "B1", "--grid-points", "41", "--set", "horizon=0.5"])
    assert "clipped to B1 = 0" in err[2]


@SETTINGS
@given(width=st.floats(0, 400), k=st.floats(1, 100), k0=st.floats(-50, 50))
def test_sweep_samples_are_range_checked(short, width, k, k0):
    """A spec that can draw K0 + K <= 0 at the sweep's K is refused up front; otherwise every
    drawn sample is feasible there."""
    s = dataclasses.replace(short, K0=k0)
    spec = (Dist("K0", "uniform", width, False),)
    try:
        check_spring(k, s)
        check_reach(s, spec, k)
    except InputError:
        lo, _ = reach(s, spec[0])
        assert lo + k <= 0 or k0 + k <= 0
        return
    draws = jax.vmap(lambda i: sample_scenario(s, spec, jax.random.key(3), i).K0)(np.arange(64))
    assert np.all(np.asarray(draws) + k > 0)


@pytest.mark.parametrize(
    "argv",
    [
        ["cost", "--k", "-5"],
        ["cost", "--k", "0"],
        ["cost", "--k", "300", "--set", "alpha=-5"],
        ["cost", "--k", "300", "--set", "x1_0=1e300"],
        ["cost", "--k", "10", "--set", "K0=-22"],
        ["simulate", "--k", "10", "--set", "K0=-22"],
        ["optimize", "--set", "K0=-22"],
        ["optimize", "--method", "grid", "--set", "K0=-20000", "--set", "horizon=0.5"],
        ["sweep", "--samples", "10", "--k", "23", "--set", "K0=-22"],
    ],
)
def test_issue_cases_are_refused(argv):
    _refused(argv)


def test_robust_recommends_a_feasible_spring():
    """An identified muscle with K0 = -22: the robust K keeps K0 + K > 0 for every sample."""
    code, out, err = _output(
        [
            "optimize",
            "--robust",
            "--samples",
            "16",
            "--set",
            "K0=-22",
            "--set",
            "horizon=1.5",
            "--json",
        ]
    )
    assert code == 0, err
    import json

    data = json.loads(out)
    assert data["best"]["k_opt"] > 22 * 1.1  # the reach of K0 = -22 +- 10 %
    assert all(j is None or j < 1e10 for j in data["robust"]["landscape"]["objective"])
    assert pamjax.INFEASIBLE_COST == INFEASIBLE_COST
