"""`pamjax.identify`: coefficients recovered from step responses, kept in their physical range,
with what the data do and do not determine."""

import dataclasses
import json

import numpy as np
import pytest

import pamjax
from pamjax.identification import _identifiability as ida
from pamjax.identification._identify import IDENTIFIABLE, NotIdentifiable, identify
from pamjax.identification._runs import Runs

TRUE = dict(K0=52.0, K1=2.3, B0=17.0, B1=7.6, F0=16.0, F1=186.0)
TARGETS = (0.698, 1.047)


def _runs(plant, targets=TARGETS, noise=(0.0, 0.0), seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for xd in targets:
        r = pamjax.rollout(300.0, dataclasses.replace(plant, xd=xd))
        a, v, u = (np.asarray(x) for x in (r.angle, r.velocity, r.pressure))
        out.append((a + rng.normal(0, noise[0], a.shape), v + rng.normal(0, noise[1], v.shape), u))
    return Runs.from_lists(*zip(*out, strict=True), xd=list(targets))


@pytest.fixture(scope="module")
def nominal():
    return pamjax.paper_scenario().replace(horizon=2.0)


@pytest.fixture(scope="module")
def plant(nominal):
    """A plant whose muscle differs from the controller's model (as on a real rig)."""
    return dataclasses.replace(nominal.with_mismatched_model(), **TRUE)


def test_noise_free_data_recovers_all_six(nominal, plant):
    result = identify(_runs(plant), nominal, 300.0)
    for name, value in TRUE.items():
        c = result.coefficients[name]
        assert c.status == "identified" and c.value == pytest.approx(value, rel=1e-6), name
    assert result.rms_fitted < 1e-8 < 0.01 < result.rms_initial
    assert result.scenario.K0 == pytest.approx(TRUE["K0"], rel=1e-6)
    # The controller's model stays what the rig ran (the nominal muscle) unless asked otherwise.
    assert result.scenario.model == nominal.plant_muscle()
    assert identify(_runs(plant), nominal, 300.0, controller="fitted").scenario.model is None


def test_noisy_data_stated_bounds(nominal, plant):
    # MPU6050-level noise (0.002 rad, 0.02 rad/s), 2 s steps: every coefficient identified, each
    # within 3 of its reported standard errors (the coverage test in test_identify_emulated.py
    # checks the errors' calibration over seeds).
    result = identify(_runs(plant, noise=(0.002, 0.02)), nominal, 300.0)
    for name, value in TRUE.items():
        c = result.coefficients[name]
        assert c.status == "identified", name
        assert abs(c.value - value) <= 3 * c.std, name
    assert result.noise[0] == pytest.approx(0.002, rel=0.2)
    assert result.noise[1] == pytest.approx(0.02, rel=0.2)
    assert result.inflation < 1.3  # white noise: next to no autocorrelation correction


def test_subset_keeps_the_others(nominal):
    only = {n: v for n, v in TRUE.items() if n in ("K0", "B1")}
    plant = dataclasses.replace(nominal.with_mismatched_model(), **only)
    result = identify(_runs(plant, targets=(0.877,)), nominal, 300.0, names=("K0", "B1"))
    assert result.names("identified") == ["K0", "B1"]
    assert result.names("not fitted") == ["F0", "F1", "K1", "B0"]
    assert result.scenario.F1 == nominal.F1
    assert result.fitted["K0"] == pytest.approx(52.0, rel=1e-6)
    assert result.fitted["B1"] == pytest.approx(7.6, rel=1e-6)


def test_hard_sign_kept_and_reported_at_bound(nominal):
    # A "muscle" with negative damping (no real one has it): the unconstrained fit would return
    # B0 < 0; the fit stops at B0 = 0 and says the data push it past its physical limit.
    plant = dataclasses.replace(nominal.with_mismatched_model(), B0=-6.0)
    result = identify(_runs(plant), nominal, 300.0)
    b0 = result.coefficients["B0"]
    assert b0.status == "at bound" and b0.value == 0.0 and b0.std is None
    assert "hard physical limit" in b0.note
    assert b0.to_dict()["std"] == "at bound"
    assert result.fitted["F1"] > 0 and result.fitted["B1"] >= 0


def test_one_target_refused_or_asked_subset(nominal, plant):
    one = _runs(plant, targets=(0.698,), noise=(0.002, 0.02))
    with pytest.raises(NotIdentifiable, match=r"one target only.*record at least two targets"):
        identify(one, nominal, 300.0)
    sub = identify(one, nominal, 300.0, names=("F1", "B0", "B1"))
    assert sub.names("identified") == ["F1", "B0", "B1"]


def test_unidentifiable_fixed_at_prior_or_refused(nominal, plant):
    # Two short, very noisy steps: some coefficient cannot be pinned down. By default it is fixed
    # at its prior (the scenario's value) and said so; asked for explicitly, the fit refuses.
    short = nominal.replace(horizon=0.7)
    runs = _runs(dataclasses.replace(plant, horizon=0.7), noise=(0.02, 0.2), seed=3)
    result = identify(runs, short, 300.0)
    fixed = result.names("not identifiable")
    assert fixed, "expected a coefficient these data cannot determine"
    for name in fixed:
        c = result.coefficients[name]
        assert c.value == c.prior == float(getattr(short, name))
        assert c.std is None and c.to_dict()["std"] == "not identifiable"
        assert "not identifiable" in c.note and "standard error" in c.note
    with pytest.raises(NotIdentifiable, match="record more targets"):
        identify(runs, short, 300.0, names=IDENTIFIABLE, fix_unidentifiable=False)


def test_reported_correlations_and_json(nominal, plant):
    result = identify(_runs(plant, noise=(0.002, 0.02)), nominal, 300.0)
    out = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert set(out["params"]) == set(IDENTIFIABLE)
    for name, p in out["params"].items():
        assert isinstance(p["std"], float) and p["std"] > 0
        for other, r in p["correlations"].items():
            assert 0.9 <= abs(r) <= 1.0 and other in IDENTIFIABLE and other != name
            assert out["params"][other]["correlations"][name] == pytest.approx(r)
    assert out["identifiability"]["rank"] == 6 + 2 * 2  # with the runs' start states
    assert 1 < out["identifiability"]["condition_number"] < ida.CONDITION_MAX


def test_analyse_singular_jacobian_is_not_inverted():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(200, 2))
    jac = np.column_stack([a, a[:, 0] * 3.0])  # the third column repeats the first
    analysis = ida.analyse(jac, rng.normal(size=200), 197, 0.0)
    assert analysis.singular and analysis.rank == 2
    assert abs(analysis.correlation[0, 2]) == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.isfinite(analysis.std))
    well = ida.analyse(a, rng.normal(size=200), 198, 0.0)
    assert not well.singular and well.rank == 2 and well.inflation == 1.0
    # The standard errors of ordinary least squares: sqrt(diag(s^2 (A^T A)^-1)).
    r = rng.normal(size=200)
    ref = np.sqrt(np.diag(np.linalg.inv(a.T @ a)) * (r @ r) / 198)
    assert ida.analyse(a, r, 198, 0.0).std == pytest.approx(ref, rel=1e-10)


def test_autocorrelation_inflation():
    rng = np.random.default_rng(2)
    e = rng.normal(size=(4, 5000))
    white = ida.lag1_autocorrelation(e, np.ones_like(e))
    assert abs(white) < 0.03
    ar = np.zeros_like(e)
    for t in range(1, e.shape[1]):
        ar[:, t] = 0.8 * ar[:, t - 1] + e[:, t]
    rho = ida.lag1_autocorrelation(ar, np.ones_like(ar))
    assert rho == pytest.approx(0.8, abs=0.03)
    analysis = ida.analyse(np.eye(3), np.zeros(3), 1, rho)
    assert analysis.inflation == pytest.approx(3.0, rel=0.1)  # sqrt(1.8 / 0.2)


@pytest.mark.parametrize(
    "names, words",
    [((), "params must be"), (("K0", "K0"), "params must be"), (("Q9",), "params must be")],
)
def test_bad_names(nominal, plant, names, words):
    with pytest.raises(pamjax.InputError, match=words):
        identify(_runs(plant), nominal, 300.0, names=names)


def test_pressure_above_valve_range(nominal, plant):
    runs = _runs(plant)
    bad = dataclasses.replace(runs, pressure=runs.pressure * 0 + 250.0)
    with pytest.raises(pamjax.InputError, match="above the scenario's u_max"):
        identify(bad, nominal, 300.0)
