"""`pamjax.identify` and `pamjax identify`: PAM coefficients recovered from step responses."""

import csv
import dataclasses
import json

import numpy as np
import pytest

import pamjax
from pamjax._identify import Runs, identify
from pamjax.cli import main
from pamjax.hardware._log import CSV_COLUMNS

TRUE = dict(K0=52.0, K1=2.3, B0=17.0, B1=7.6, F0=16.0, F1=186.0)


@pytest.fixture(scope="module")
def data():
    """Two steps of a plant whose muscle differs from the controller's model (as on a real rig)."""
    nominal = pamjax.paper_scenario().replace(horizon=2.0)
    plant = dataclasses.replace(nominal.with_mismatched_model(), **TRUE)
    runs = [pamjax.rollout(300.0, dataclasses.replace(plant, xd=xd)) for xd in (0.698, 1.047)]
    return nominal, [tuple(np.asarray(x) for x in (r.angle, r.velocity, r.pressure)) for r in runs]


def test_noise_free_data_recovers_all_six(data):
    nominal, runs = data
    result = identify(Runs.from_lists(*zip(*runs, strict=True)), nominal, 300.0)
    for name, value in TRUE.items():
        assert result.fitted[name] == pytest.approx(value, rel=1e-6), name
    assert result.rms_fitted < 1e-8 < 0.01 < result.rms_initial
    assert result.scenario.K0 == pytest.approx(TRUE["K0"], rel=1e-6)


def test_sensor_noise_stated_bounds(data):
    # MPU6050-level noise (0.002 rad, 0.02 rad/s): F1, B0, B1 within 5 %, K0 within 15 %; F0 and
    # K1 are weakly identifiable from two step responses and only get their standard errors.
    nominal, runs = data
    rng = np.random.default_rng(0)
    noisy = [
        (a + rng.normal(0, 0.002, a.shape), v + rng.normal(0, 0.02, v.shape), u) for a, v, u in runs
    ]
    result = identify(Runs.from_lists(*zip(*noisy, strict=True)), nominal, 300.0)
    for name, rel in (("F1", 0.05), ("B0", 0.05), ("B1", 0.05), ("K0", 0.15)):
        assert result.fitted[name] == pytest.approx(TRUE[name], rel=rel), name
    assert all(s is not None and s > 0 for s in result.std.values())


def test_subset_keeps_the_others(data):
    nominal, _ = data
    only = {n: v for n, v in TRUE.items() if n in ("K0", "B1")}
    plant = dataclasses.replace(nominal.with_mismatched_model(), **only)
    r = pamjax.rollout(300.0, plant)
    runs1 = Runs.from_lists(
        [np.asarray(r.angle)], [np.asarray(r.velocity)], [np.asarray(r.pressure)]
    )
    result = identify(runs1, nominal, 300.0, names=("K0", "B1"))
    assert result.names == ("K0", "B1") and result.scenario.F1 == nominal.F1
    assert result.fitted["K0"] == pytest.approx(52.0, rel=1e-6)
    assert result.fitted["B1"] == pytest.approx(7.6, rel=1e-6)


def _write_log(path, runs):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for step, (a, v, u) in enumerate(runs):
            for i in range(len(a)):
                w.writerow([step, 0.0, 0, i, i * 0.035, i * 35000, a[i], v[i], u[i], 0, 0, 0.0])


def test_cli_json_and_validate_json_k(data, tmp_path, capsys):
    _, runs = data
    log = tmp_path / "rig.csv"
    _write_log(log, runs)
    (tmp_path / "validate.json").write_text(json.dumps({"k": 300.0}))
    assert main(["identify", str(log), "--set", "horizon=2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["k"] == 300.0 and out["runs"] == 2
    assert out["params"]["K0"]["fitted"] == pytest.approx(52.0, rel=1e-6)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["identify", "missing.csv", "--k", "300"], "not found"),
        (["identify", "{bad}", "--k", "300"], "not a pamjax validate log"),
        (["identify", "{good}"], "give --k"),
        (["identify", "{good}", "--k", "300", "--params", "K0,Q9"], "params must be"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, argv, words):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    good = tmp_path / "rig.csv"
    _write_log(good, [(np.zeros(5), np.zeros(5), np.zeros(5))])
    argv = [a.format(bad=bad, good=good) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1
