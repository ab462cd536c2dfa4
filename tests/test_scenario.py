"""Scenario validation, presets, TOML round trip."""

import dataclasses
import math

import jax
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pamjax
from pamjax import InputError
from pamjax.model._config import dumps_toml, from_dict, load_toml, parse_assignment
from pamjax.model._scenario import NUMERIC_FIELDS


def test_presets_load(paper):
    si = pamjax.preset("si")
    assert paper.units == "paper" and si.units == "si"
    assert (paper.m, paper.r, paper.u_max) == (15.0, 5.0, 200.0)
    assert (si.m, si.r, si.u_max) == (0.015, 0.005, 0.2)
    with pytest.raises(InputError, match="unknown preset"):
        pamjax.preset("nope")


def test_toml_round_trip(paper, tmp_path):
    s = paper.replace(C2=12.5, damping="switching", smoothing=0.01).with_mismatched_model()
    path = tmp_path / "s.toml"
    pamjax.save_toml(s, path)
    back = load_toml(path)
    assert back == s
    assert jax.tree.structure(back) == jax.tree.structure(s)


def test_replace_is_immutable_and_validated(paper):
    new = paper.replace(B0=25.0)
    assert paper.B0 == 20.0 and new.B0 == 25.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.B0 = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"m": 0.0}, "m must be > 0"),
        ({"r": -5.0}, "r must be > 0"),
        ({"u_max": 0.0}, "u_max must be > 0"),
        ({"T": 0.0}, "T must be > 0"),
        ({"T": -0.1}, "T must be > 0"),
        ({"horizon": 0.01}, "horizon must cover at least one step"),
        ({"B0": math.nan}, "B0 must be finite"),
        ({"F1": math.inf}, "F1 must be finite"),
        ({"horizon": math.inf}, "horizon must be finite"),
        ({"xd": "high"}, "xd must be a real number"),
        ({"C1": True}, "C1 must be a real number"),
        ({"damping": "viscous"}, "damping must be one of"),
        ({"units": "imperial"}, "units must be one of"),
        ({"T": "0.035"}, "T must be a number"),
        ({"bogus": 1.0}, "unknown scenario field.*bogus"),
    ],
)
def test_bad_values_are_named(paper, changes, message):
    with pytest.raises(InputError, match=message):
        paper.replace(**changes)


def test_static_fields_are_checked_when_a_leaf_is_traced(paper):
    # Inside jit the numeric leaves are tracers and cannot be checked, but the static fields are
    # plain Python values: a bad one must still be caught, not slip through with the tracer.
    @jax.jit
    def bad_horizon(c1):
        return paper.replace(C1=c1, horizon=-1.0).C1

    with pytest.raises(InputError, match="horizon must cover"):
        bad_horizon(2.0)
    # and the traced leaf itself is accepted (no check can be made on it)
    assert float(jax.jit(lambda c1: paper.replace(C1=c1, m=2.0).C1)(3.0)) == 3.0
    with pytest.raises(InputError, match="m must be > 0"):
        jax.jit(lambda c1: paper.replace(C1=c1, m=-2.0).C1)(3.0)


def test_from_dict_reports_unknown_and_missing(paper):
    data = paper.to_dict()
    with pytest.raises(InputError, match=r"unknown scenario field.*Kx"):
        from_dict({**data, "Kx": 1.0})
    data.pop("B1")
    with pytest.raises(InputError, match=r"missing scenario field.*B1"):
        from_dict(data)


def test_bad_toml(tmp_path, paper):
    with pytest.raises(InputError, match="not found"):
        load_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("m = [1, 2\n")
    with pytest.raises(InputError, match="cannot read"):
        load_toml(bad)
    typed = tmp_path / "typed.toml"
    typed.write_text('m = "heavy"\n')
    with pytest.raises(InputError, match="m must be a number"):
        load_toml(typed, base=paper)


def test_parse_assignment():
    assert parse_assignment("C2=3.5") == ("C2", 3.5)
    assert parse_assignment(" damping = switching ") == ("damping", "switching")
    for bad in ("C2", "=3", "C2=abc", "zz=1"):
        with pytest.raises(InputError):
            parse_assignment(bad)


@given(
    name=st.sampled_from(sorted(NUMERIC_FIELDS)),
    value=st.one_of(
        st.text(max_size=5), st.none(), st.lists(st.integers(), max_size=2), st.just(math.nan)
    ),
)
def test_fuzz_bad_field_values_raise_input_error(name, value):
    base = pamjax.paper_scenario()
    with pytest.raises(InputError):
        from_dict({name: value}, base=base)


def test_dumps_toml_is_loadable_text(paper):
    text = dumps_toml(paper)
    assert "C1 = " in text and 'damping = "inflation"' in text
