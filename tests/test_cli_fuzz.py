"""The CLI's contract under generated input (hypothesis, in-process through `pamjax.cli.main`).

Fed: `--set NAME=VALUE` pairs for every scenario field, the numeric options of every
subcommand, and TOML values (huge, tiny, negative, non-finite, integers past float64, unicode
digits, bytes that are not UTF-8, text). Asserted for every example, within a time bound: exit 0
with a strict JSON object in which every number is finite and no number owed is null, or exit 2
with exactly one line on stderr and nothing on stdout; never a traceback, another exit code, or
an exception out of `main`.

The examples are derandomized (the same ones every run) and few enough for CI (about a minute on
a 2-core machine); the serial budget is lowered to 2e5 steps so that a generated horizon or
iteration count cannot ask for minutes of legitimate work (test_limits.py tests the budget).
"""

import contextlib
import io
import json
import os
import string
import time

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pamjax.cli import main
from pamjax.model._scenario import MUSCLE_FIELDS, NUMERIC_FIELDS, STATIC_FIELDS

#: Seconds one command may take (a first compile of a new static setting included).
TIME_BOUND = 90.0
#: Keys whose value may be null (no number is owed there): a level never reached, the grid's
#: missing start, a summary over no point, a sweep without the optimum, a robust grid point with
#: an unstable sample, a file not written, an identified std that is undefined.
NULLABLE = {
    "delay_time_s", "rise_time_s", "settling_time_s", "k_start", "median_rel_diff_unflagged",
    "max_rel_diff_unflagged", "k_opt_mean", "k_opt_std", "k_opt", "objective", "updated",
}  # fmt: skip
#: The numbers of a grad-check point flagged `nonfinite`.
NONFINITE_POINT = {"autodiff", "fdm", "rel_diff", "cost"}

FUZZ = settings(
    derandomize=True,
    deadline=None,  # the bound is TIME_BOUND, checked below, compile time included
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)

#: Text that has broken number parsers: extremes, subnormals, notations, other scripts' digits,
#: undecodable argv bytes (lone surrogates, as Python decodes them), blanks.
ADVERSARIAL = [
    "0", "-0", "1", "-1", "2", "3", "1e308", "-1e308", "1.8e308", "1e-320", "5e-324", "4.9e-324",
    "1e400", "-1e400", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e12", "1e6", "1.5",
    "0x10", "1_000", "", " ", "+", "e5", "1e", "99999999999999999999999", "9" * 400, "1/2",
    "\u0661\u0662", "\uff11", "\u0967", "\udcff", "\udcc3\udca9", "3\udcff", "\x00", "1\n2",
]  # fmt: skip
NUMBERS = st.floats(allow_nan=True, allow_infinity=True).map(repr)
JUNK = st.one_of(
    st.text(alphabet=st.characters(categories=["Nd"]), min_size=1, max_size=3),  # other digits
    st.binary(min_size=1, max_size=3).map(os.fsdecode),  # argv bytes that are not UTF-8
    st.text(alphabet=string.printable, max_size=6),
)
VALUES = st.one_of(
    st.sampled_from(ADVERSARIAL),
    NUMBERS,
    st.builds("{}e{}".format, st.integers(-9, 9), st.integers(-340, 340)),  # the extremes
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    JUNK,
)


def _owed(data, path=""):
    """Every null of `data` is at a key where no number is owed."""
    if isinstance(data, dict):
        flagged = data.get("nonfinite") is True
        for key, value in data.items():
            if value is None:
                assert key in NULLABLE or (flagged and key in NONFINITE_POINT), f"{path}.{key}"
            _owed(value, f"{path}.{key}")
    elif isinstance(data, list):
        for i, value in enumerate(data):
            assert value is not None or path.endswith(".objective"), f"{path}[{i}]"
            _owed(value, f"{path}[{i}]")


def _reject_constant(name):
    raise AssertionError(f"non-strict JSON constant {name}")


def check(argv: list[str]) -> int:
    """Run `pamjax ARGV` in process and assert the contract; return the exit code."""
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with (
        pytest.MonkeyPatch.context() as mp,
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        mp.setenv("PAMJAX_MAX_SERIAL_STEPS", "2e5")
        code = main(argv)
    elapsed = time.perf_counter() - start
    out, err = out.getvalue(), err.getvalue()
    event(f"exit {code}")
    assert elapsed < TIME_BOUND, (argv, elapsed)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert out == "", (argv, out)
        # one error line; a value outside its nominal range but physical (an effective F0 < 0)
        # may have been said before it, on its own warning line (pamjax.model._ranges)
        errors = [line for line in err.splitlines() if not line.startswith("pamjax: warning: ")]
        assert len(errors) == 1 and errors[0].startswith("pamjax: error: "), (argv, err)
        return code
    assert code == 0, (argv, code, err)
    if "--json" in argv:
        data = json.loads(out, parse_constant=_reject_constant)
        assert isinstance(data, dict)
        _owed(data)
    return code


ASSIGNED = st.sampled_from([*NUMERIC_FIELDS, *STATIC_FIELDS])


@settings(FUZZ, max_examples=120)
@given(
    command=st.sampled_from(
        [["cost", "--k", "300", "--json"], ["simulate", "--k", "300", "--json"]]
    ),
    pairs=st.lists(st.tuples(ASSIGNED, VALUES), min_size=1, max_size=3),
)
def test_set_values(command, pairs):
    check([*command, *(a for name, value in pairs for a in ("--set", f"{name}={value}"))])


#: A cheap form of every subcommand that reads a scenario, and its numeric options.
OPTIONS = [
    (["cost", "--json", "--k"], []),
    (["simulate", "--json", "--k"], []),
    (["grad-check", "--n", "3", "--json"], ["--k", "--n", "--rel-step"]),
    (["optimize", "--method", "grid", "--grid-points", "5", "--json"], ["--grid-points"]),
    (["optimize", "--starts", "300", "--max-iter", "3", "--json"],
     ["--starts", "--max-iter", "--seed"]),
    (["optimize", "--method", "adam", "--steps", "3", "--starts", "300", "--json"],
     ["--steps", "--starts"]),
    (["optimize", "--robust", "--samples", "3", "--set", "horizon=0.5", "--json"],
     ["--samples", "--quantile", "--seed"]),
    (["sweep", "--samples", "3", "--k", "300", "--no-optimum", "--json"],
     ["--samples", "--k", "--seed", "--chunk"]),
    (["sensitivity", "--grid-points", "5", "--params", "B0", "--deltas", "10", "--json"],
     ["--grid-points", "--deltas", "--seed", "--smoothing"]),
    (["calibrate", "--samples", "3", "--refine", "1", "--steps", "1", "--horizons", "0.5",
      "--json"], ["--samples", "--refine", "--steps", "--horizons", "--seed"]),
]  # fmt: skip


@st.composite
def option_argv(draw):
    base, options = draw(st.sampled_from(OPTIONS))
    if not options:  # the option is the base's last word (--k)
        return [*base, draw(VALUES)]
    argv = list(base)
    chosen = st.lists(
        st.sampled_from(options), min_size=1, max_size=min(2, len(options)), unique=True
    )
    for option in draw(chosen):
        argv += [option, draw(VALUES)]
    return argv


@settings(FUZZ, max_examples=150)
@given(argv=option_argv())
def test_numeric_options(argv):
    check(argv)


#: TOML literals for a value (valid or not): what a hand-edited file might hold.
TOML_VALUES = st.one_of(
    st.sampled_from([
        "nan", "-nan", "inf", "-inf", "1e308", "-1e308", "5e-324", "1e400", "0", "-0.0", "1_0",
        "1" + "0" * 400, "1" + "0" * 5000, "true", '"abc"', "[1, 2]", "{}", "1979-05-27",
        "0x7fffffffffffffff", "\u0661", "", "'\u00e9'", '"\\ud800"',
    ]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(min_value=-(10**40), max_value=10**40).map(str),
)  # fmt: skip


@settings(FUZZ, max_examples=80)
@given(
    values=st.lists(st.tuples(ASSIGNED, TOML_VALUES), min_size=1, max_size=3),
    model=st.one_of(st.none(), st.lists(TOML_VALUES, min_size=8, max_size=8)),
    garbage=st.one_of(st.just(b""), st.binary(min_size=1, max_size=4)),
)
def test_toml_values(tmp_path_factory, values, model, garbage):
    lines = [f"{name} = {value}" for name, value in dict(values).items()]
    if model is not None:
        lines += ["[model]", *(f"{n} = {v}" for n, v in zip(MUSCLE_FIELDS, model, strict=True))]
    path = tmp_path_factory.mktemp("toml") / "c.toml"
    path.write_bytes("\n".join(lines).encode() + b"\n" + garbage)
    check(["cost", "--k", "300", "--json", "--config", str(path)])
