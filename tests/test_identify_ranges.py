"""`pamjax.model._ranges`: hard physical ranges rejected, effective values outside the nominal range
warned about with what they stand for."""

import dataclasses
import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

import pamjax
from pamjax.model._ranges import (
    RANGES,
    check_ranges,
    hard_lower_bound,
    hard_violations,
    warning_line,
)
from pamjax.model._scenario import MUSCLE_FIELDS


@pytest.fixture(scope="module")
def paper():
    return pamjax.paper_scenario()


def test_presets_are_in_range(paper):
    for name in ("paper", "si"):
        assert check_ranges(pamjax.preset(name), k=300.0) == []


@pytest.mark.parametrize(
    "changes, words",
    [
        (dict(F1=0.0), "F1 must be > 0"),
        (dict(F1=-5.0), "F1 must be > 0"),
        (dict(B0=-0.1), "B0 must be >= 0"),
        (dict(B1=-1e-9), "B1 must be >= 0"),
        (dict(B2=1.0), "B2 must be <= 0"),
        (dict(B3=0.5), "B3 must be <= 0"),
    ],
)
def test_hard_range_rejected(paper, changes, words):
    with pytest.raises(pamjax.InputError, match=words):
        check_ranges(dataclasses.replace(paper, **changes))


def test_controller_model_checked_too(paper):
    bad = paper.with_mismatched_model()
    bad = dataclasses.replace(bad, model=dataclasses.replace(bad.model, F1=-1.0))
    with pytest.raises(pamjax.InputError, match=r"model\.F1 must be > 0"):
        check_ranges(bad)


def test_k0_plus_k(paper):
    s = dataclasses.replace(paper, K0=-44.0)
    with pytest.raises(pamjax.InputError, match="K0 \\+ K must be > 0"):
        check_ranges(s, k=40.0)
    warnings = check_ranges(s, k=300.0)
    assert len(warnings) == 1 and "44 N/m softer than its spring" in warnings[0]
    assert hard_lower_bound("K0", 300.0) == (-300.0, True)
    assert hard_lower_bound("K0") == (-math.inf, False)


def test_negative_f0_is_a_dead_zone_or_friction(paper):
    # F0 = -200 N with F1 = 200 N/kPa: a 1 kPa dead zone, or 200 * 2 / (m r) rad/s^2 friction.
    (text,) = check_ranges(dataclasses.replace(paper, F0=-200.0))
    assert "dead zone of 1 kPa" in text
    assert f"Coulomb friction of {200 * 2 / (15 * 5):.3g} rad/s^2" in text
    si = pamjax.preset("si")
    (text,) = check_ranges(dataclasses.replace(si, F0=-float(si.F1) * 0.002))
    assert "dead zone of 0.002 MPa" in text


def test_warning_line_is_one_line(paper):
    s = dataclasses.replace(paper, F0=-10.0, K0=-5.0, K1=-0.1)
    line = warning_line(check_ranges(s, k=300.0))
    assert "\n" not in line and line.count(";") == 2 and line.startswith("warning:")
    assert warning_line([]) == ""


def test_traced_values_skipped(paper):
    import jax

    jax.jit(lambda f1: check_ranges(dataclasses.replace(paper, F1=f1)) and 0.0)(-1.0)


VALUES = st.floats(-1e4, 1e4, allow_nan=False)


@given(st.dictionaries(st.sampled_from(sorted(RANGES)), VALUES, min_size=1))
def test_check_agrees_with_the_table(changes):
    s = dataclasses.replace(pamjax.paper_scenario(), **changes)
    values = {n: float(getattr(s, n)) for n in RANGES}
    expected = hard_violations(values, 300.0)
    try:
        warnings = check_ranges(s, k=300.0)
    except pamjax.InputError as exc:
        assert expected and str(exc) == expected[0]
        return
    assert not expected
    outside = [n for n in ("F0", "K0", "K1") if not values[n] >= RANGES[n].nominal[0]]
    assert len(warnings) == len(outside)
    assert all(w.startswith(n + " = ") for n, w in zip(outside, warnings, strict=True))


# The hook: every scenario is validated against the hard ranges (Scenario.validate), and every
# scenario assembled from user input says what an effective value stands for (one stderr line).

#: The issue's first identification (one step, no bounds): a muscle that does not exist.
UNPHYSICAL = "F0 = -3271.0\nK0 = -239.0\nB0 = -292.0\nK1 = -6.8\n"
#: What `identify` writes for the paper-rig (two targets, K = 300): effective, in range.
IDENTIFIED = "F0 = -671.0\nF1 = 167.0\nK0 = -35.0\nK1 = 2.5\nB0 = 4.5\nB1 = 8.4\n"


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("F1", 0.0, "F1 must be > 0"),
        ("B0", -292.0, "B0 must be >= 0"),
        ("B1", -1.0, "B1 must be >= 0"),
        ("B3", 2.0, "B3 must be <= 0"),
    ],
)
def test_scenario_validation_rejects_the_hard_range(paper, tmp_path, field, value, words):
    with pytest.raises(pamjax.InputError, match=words):
        paper.replace(**{field: value})
    model = {**{n: getattr(paper, n) for n in MUSCLE_FIELDS}, field: value}
    path = tmp_path / "bad.toml"
    path.write_text("[model]\n" + "".join(f"{n} = {v!r}\n" for n, v in model.items()))
    with pytest.raises(pamjax.InputError, match=f"model\\.{words}"):
        pamjax.load_toml(path, base=paper)


def _cli(capsys, *argv):
    from pamjax.cli import main

    code = main([*map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_optimize_refuses_an_unphysical_scenario(tmp_path, capsys):
    (tmp_path / "mine.toml").write_text(UNPHYSICAL)
    code, out, err = _cli(capsys, "optimize", "--config", tmp_path / "mine.toml", "--json")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "B0 must be >= 0 (damping cannot feed energy in), got -292" in err


def test_optimize_warns_about_effective_values_in_one_line(tmp_path, capsys):
    (tmp_path / "mine.toml").write_text(IDENTIFIED)
    argv = ("optimize", "--config", tmp_path / "mine.toml", "--method", "grid", "--json")
    code, out, err = _cli(capsys, *argv)
    assert code == 0 and json.loads(out)["best"]["k_opt"] > 0
    (line,) = [t for t in err.splitlines() if "warning" in t]  # the rest is progress
    assert line.startswith("pamjax: warning: effective values"), err
    assert "dead zone of 4.02 kPa" in line and "K0 + K > 0 needs a spring K > 35 N/m" in line


def test_nominal_scenarios_say_nothing(capsys):
    code, _, err = _cli(capsys, "params", "--set", "F0=0", "--set", "K1=0.5")
    assert code == 0 and err == ""


@pytest.mark.parametrize("assignment", ["F1=-1", "B0=-0.5", "B1=-3", "B2=1e-9"])
def test_a_bad_set_is_one_line(capsys, assignment):
    code, out, err = _cli(capsys, "params", "--set", assignment)
    assert code == 2 and out == "" and err.count("\n") == 1 and "must be" in err, err


def test_validate_knows_the_spring(tmp_path, capsys):
    """K0 + K > 0 is hard where K is known: validate refuses before it opens the port."""
    from pamjax import validate

    (tmp_path / "mine.toml").write_text(IDENTIFIED)
    base = ["--port", str(tmp_path / "no-port"), "--config", str(tmp_path / "mine.toml")]
    code = validate.main([*base, "--spring-k", "30", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "K0 + K must be > 0" in err and "K = 30 N/m" in err
    code = validate.main([*base, "--spring-k", "300", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.splitlines()
    # Past the ranges (one warning line), it fails on the missing port: bad input, exit 2.
    assert code == 2 and len(err) == 2 and err[0].startswith("pamjax: warning:"), err
