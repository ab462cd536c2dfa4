"""The progress bar (stderr, terminals only) and the strict JSON every output goes through."""

import io
import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from pamjax._output import Progress, jsonable, to_json

from helpers import Terminal


def test_progress_is_silent_off_a_terminal():
    stream = io.StringIO()
    bar = Progress(10, "work", stream=stream)
    bar.update(4)
    bar.update(6)
    bar.close()
    assert stream.getvalue() == ""


def test_progress_on_a_terminal_ends_with_the_full_count_and_a_newline():
    stream = Terminal()
    bar = Progress(10, "work", stream=stream)
    for _ in range(10):
        bar.update()
    bar.update(5)  # past the total: clamped
    bar.close()
    text = stream.getvalue()
    assert text.endswith("\n") and "\n" not in text[:-1]
    last = text[:-1].split("\r")[-1]
    assert last.startswith("work [" + "#" * 30 + "] 10/10")
    assert bar.done == 10


@pytest.mark.parametrize("enabled, total", [(False, 10), (True, 0)])
def test_progress_disabled_or_empty_draws_nothing(enabled, total):
    stream = Terminal()
    bar = Progress(total, "work", enabled=enabled, stream=stream)
    bar.update()
    bar.close()
    assert stream.getvalue() == ""


def test_jsonable_makes_strict_plain_data():
    value = {
        "nan": math.nan,
        "inf": -math.inf,
        "np": np.float64(2.5),
        "np_int": np.int64(3),
        "np_bool": np.bool_(True),
        "jax": jnp.asarray(1.5),
        "array": np.array([1.0, np.nan]),
        "nested": ({1: (math.inf, "x")},),
    }
    plain = jsonable(value)
    assert plain == {
        "nan": None,
        "inf": None,
        "np": 2.5,
        "np_int": 3,
        "np_bool": True,
        "jax": 1.5,
        "array": [1.0, None],
        "nested": [{"1": [None, "x"]}],
    }
    assert type(plain["np"]) is float and type(plain["np_int"]) is int
    assert json.loads(to_json(value)) == plain
    assert "NaN" not in to_json(value) and "Infinity" not in to_json(value)


def test_progress_is_drawn_when_made():
    """The first step may be a compile of seconds: the bar shows 0/N before it."""
    stream = Terminal()
    Progress(10, "work", stream=stream)
    assert stream.getvalue().split("\r")[-1].startswith("work [" + " " * 30 + "] 0/10")
