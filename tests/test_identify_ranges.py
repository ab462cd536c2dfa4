"""`pamjax._ranges`: hard physical ranges rejected, effective values outside the nominal range
warned about with what they stand for."""

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

import pamjax
from pamjax._ranges import RANGES, check_ranges, hard_lower_bound, hard_violations, warning_line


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
