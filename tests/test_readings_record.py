"""The stored evaluation of the readings: quoted only when it is this code's and a live subset
reproduces it; every reading evaluated live otherwise."""

import copy
import json

import pytest

import pamjax.readings as pr
from pamjax._output import jsonable
from pamjax.readings import _fits, _record, _registry, _study

QUICK = {"grid_n": 201, "n_fine": 5, "max_iter": 60}
NAMES = ("paper", "omit_K1B1")  # the first is one of the live readings, the second is not


@pytest.fixture(scope="module")
def fits():
    return _fits.load_fits()


@pytest.fixture(scope="module")
def readings():
    return [_registry.get(n) for n in NAMES]


@pytest.fixture(scope="module")
def live(fits, readings):
    return _study.study(readings, fits, log=lambda _line: None, **QUICK)


@pytest.fixture(scope="module")
def record(live):
    """The record of the quick study, as the file holds it (through JSON)."""
    return json.loads(json.dumps(_record.make_record(live, "pamjax readings --record x", **QUICK)))


def _same_study(a: _study.StudyResult, b: _study.StudyResult) -> None:
    assert jsonable(a.readings) == jsonable(b.readings)
    assert a.closest == b.closest and a.together == b.together


def test_a_current_record_is_quoted_once_the_live_readings_match(fits, readings, live, record):
    assert "paper" in _record.LIVE and "omit_K1B1" not in _record.LIVE
    lines = []
    result = _record.checked_study(readings, fits, record=record, log=lines.append, **QUICK)
    ev = result.evaluation
    assert ev["live"] == ["paper"] and ev["stored"] == ["omit_K1B1"]
    assert ev["why_all_live"] is None and ev["record"]["code"] == _record.code_hash()
    assert [line.split()[2] for line in lines] == ["paper:"]  # only the live one was evaluated
    assert list(result.timings_s) == ["paper"]
    _same_study(result, live)
    text = pr.markdown(result.to_dict())
    assert "Evaluated in this run: paper" in text and "other 1 rows are quoted" in text


def test_a_stored_entry_the_live_check_contradicts_sends_every_reading_live(
    fits, readings, live, record
):
    bad = copy.deepcopy(record)
    bad["readings"][0]["k_opt"] *= 1 + 1e-15  # the live paper entry's, off in the last bits
    bad["readings"][1]["k_opt"] = 1.0  # a stored one that must not be quoted then
    result = _record.checked_study(readings, fits, record=bad, log=lambda _line: None, **QUICK)
    ev = result.evaluation
    assert ev["live"] == list(NAMES) and ev["stored"] == [] and ev["record"] is None
    assert "paper differ" in ev["why_all_live"]
    _same_study(result, live)
    assert "Every reading was evaluated in this run" in pr.markdown(result.to_dict())


@pytest.mark.parametrize(
    "change, reason",
    [
        (lambda r: r.update(code="0" * 64), "other code"),
        (lambda r: r["platform"].update(jax="0.0"), "made on"),
        (lambda r: r.update(options={}), "options"),
        (lambda r: r.update(format=0), "format"),
    ],
)
def test_a_record_of_other_code_platform_or_options_is_stale(record, change, reason):
    assert _record.stale(record, **QUICK) is None
    other = copy.deepcopy(record)
    change(other)
    assert reason in _record.stale(other, **QUICK)
    assert "no stored evaluation" in _record.stale(None)


def test_the_hash_covers_the_evaluation_code_only():
    digest = _record.code_hash()
    assert len(digest) == 64 and digest == _record.code_hash()
    files = _record.hashed_files()
    for path in ("readings/_evaluate.py", "model/_rollout.py", "optimize/_gdm.py",
                 "presets/readings.toml", "presets/paper.toml"):  # fmt: skip
        assert path in files
    assert not [f for f in files if f.startswith(("cli/", "report/", "readings/_record"))]


def test_the_shipped_record_is_this_codes():
    """`make readings-record` rewrites it; without a current one `pamjax reproduce` evaluates
    every reading (correct, a minute slower)."""
    record = _record.load_record()
    assert _record.stale(record) is None, "the stored evaluation is stale: make readings-record"
    assert [e["name"] for e in record["readings"]] == list(pr.NAMES)


def test_cli_record_refuses_a_partial_study(capsys, tmp_path):
    from pamjax.cli import main

    out = tmp_path / "record.json"
    assert main(["readings", "--only", "paper", "--record", str(out)]) == 2
    assert "--record" in capsys.readouterr().err and not out.exists()
