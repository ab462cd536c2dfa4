"""Identification of the rig's effects with the muscle, on emulated logs that reverse
(`validate --mode host --reversals`): the values, their standard errors over noise seeds, several
logs, re-identification from a log recorded with the fitted controller, and what cannot be told
apart.

Run as a script (`python tests/test_identify_effects.py`) it prints the table of identified and
true effects of the closing note.
"""

import dataclasses
import json

import jax
import numpy as np
from _identify_emulated import emulate, to_runs, write_log

import pamjax
from pamjax.cli import main
from pamjax.hardware.emulator._physics import IDEAL, RIG_PRESETS
from pamjax.identification._fit import MUSCLE
from pamjax.identification._identify import identify

K = 300.0
TARGETS = (0.698, 1.047)
PAPER_RIG = RIG_PRESETS["paper-rig"]
SENSOR = IDEAL._replace(
    **{n: getattr(PAPER_RIG, n) for n in IDEAL._fields if n.startswith(("noise_", "quant_"))}
)
#: A muscle unlike the controller's model (the `paper` preset's), as on a real rig.
TRUE = dict(K0=52.0, K1=2.3, B0=17.0, B1=7.6, F0=16.0, F1=186.0)
#: Effects well inside what a sample T = 35 ms can resolve (dead time and lag of about half a T).
EFFECTS = dict(friction=8.0, dead_zone=5.0, dead_time=0.015, valve_tau=0.02)
FITTED = MUSCLE + tuple(EFFECTS)


def _rig(effects: dict, base=SENSOR):
    fields = {"lag" if n == "valve_tau" else n: v for n, v in effects.items()}
    return base._replace(**fields)


def _paper_rig_truth() -> dict:
    paper = pamjax.paper_scenario()
    return {
        **{n: float(getattr(paper, n)) for n in MUSCLE},
        **{n: getattr(PAPER_RIG, n) for n in ("friction", "dead_zone", "dead_time")},
        "valve_tau": PAPER_RIG.lag,
        "supply_deficit": PAPER_RIG.supply_deficit,
    }


def test_reversals_separate_friction_and_dead_zone_from_f0():
    """The paper-rig (friction 15.9 rad/s^2, dead zone 1 kPa, dead time 5 ms, lag 1 ms, supply
    10 kPa short, sensor noise): steps that reverse half-way determine the muscle and friction,
    dead zone and dead time, each within 3 standard errors of the truth; steps that do not
    reverse leave friction and F0 correlated +-1 (one of them not identifiable)."""
    paper = pamjax.paper_scenario()
    truth = _paper_rig_truth()
    result = identify(to_runs(emulate(K, paper, paper, PAPER_RIG, TARGETS, back=0.5)), paper, K)
    for name in (*MUSCLE, "friction", "dead_zone", "dead_time"):
        c = result.coefficients[name]
        assert c.status == "identified", (name, c.note)
        assert abs(c.value - truth[name]) <= 3 * c.std, (name, c.value, c.std, truth[name])
    # The supply limit never shows: no command reaches u_max - 10 kPa in these steps.
    assert result.coefficients["supply_deficit"].status == "not identifiable"
    steps = identify(to_runs(emulate(K, paper, paper, PAPER_RIG, TARGETS)), paper, K)
    unseen = [n for n in ("F0", "friction") if steps.coefficients[n].status == "not identifiable"]
    assert unseen, {n: steps.coefficients[n].status for n in ("F0", "friction")}
    other = ({"F0", "friction"} - set(unseen)).pop()
    assert abs(steps.coefficients[unseen[0]].correlations[other]) > 0.999


def test_effects_standard_errors_cover_the_truth():
    """Coverage over 30 noise seeds: the muscle TRUE and the effects EFFECTS, MPU6050-like noise,
    two steps that reverse. Nominal: 68.3 % of the estimates within 1 standard error, 95.4 %
    within 2. Per effect (n = 30) the 1-sigma count must lie in its 99.9 % binomial interval
    12 ... 29 and the 2-sigma count be >= 25; pooled over the four effects (n = 120), 65 ... 99
    and >= 107."""
    host = pamjax.paper_scenario()
    plant = dataclasses.replace(host, **TRUE)
    rig = _rig(EFFECTS)
    z = {n: [] for n in EFFECTS}
    for seed in range(30):
        logs = emulate(K, host, plant, rig, TARGETS, seed=seed, back=0.5)
        result = identify(to_runs(logs), host, K, FITTED)
        for n in EFFECTS:
            c = result.coefficients[n]
            assert c.status == "identified", (seed, n, c.note)
            z[n].append((c.value - EFFECTS[n]) / c.std)
    a = np.abs(np.array(list(z.values())))
    for n, row in zip(EFFECTS, a, strict=True):
        assert 12 <= np.sum(row <= 1) <= 29, (n, np.sum(row <= 1))
        assert np.sum(row <= 2) >= 25, (n, np.sum(row <= 2))
    assert 65 <= np.sum(a <= 1) <= 99 and np.sum(a <= 2) >= 107, (np.sum(a <= 1), np.sum(a <= 2))


def test_host_mode_logs_through_the_cli(tmp_path, capsys):
    """Two host-mode logs (their pressure column one sample behind a rig-mode one), read as
    `pamjax identify A/rig.csv B/rig.csv` with K from each validate.json."""
    paper = pamjax.paper_scenario()
    paths = []
    for i, targets in enumerate(((0.698,), (1.047,))):
        logs = emulate(K, paper, paper, PAPER_RIG, targets, seed=i, back=0.5)
        path = tmp_path / f"run{i}" / "rig.csv"
        path.parent.mkdir()
        write_log(path, logs, host={"k": K, "reversals": True, "scenario": paper.to_dict()})
        paths.append(path)
    code = main(["identify", *map(str, paths), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads(out)
    assert data["runs"] == 2 and data["k"] == K and len(data["log"]) == 2
    assert "not this scenario's controller" not in err  # the first halves follow it
    truth = _paper_rig_truth()
    for name in ("friction", "dead_zone", "dead_time", "F1"):
        p = data["params"][name]
        assert p["status"] == "identified" and abs(p["fitted"] - truth[name]) <= 3 * p["std"]


def test_reidentified_from_the_fitted_controllers_log():
    """Identify from reversal steps, then record rig-mode steps with the fitted scenario's own
    controller (it designs with the fitted muscle: `--controller fitted`) and identify again from
    those, the first fit as the prior: the replay follows the log to its noise level, and each
    coefficient is either identified within 3 standard errors of the truth or, where these steps
    do not show it, kept at the first fit's value and said so (the lag, far below T, may land on
    0)."""
    paper = pamjax.paper_scenario()
    truth = _paper_rig_truth()
    first = identify(
        to_runs(emulate(K, paper, paper, PAPER_RIG, TARGETS, back=0.5)),
        paper,
        K,
        controller="fitted",
    )
    fitted = first.scenario
    assert fitted.model is None and fitted.friction is not None
    logs = emulate(K, fitted, paper, PAPER_RIG, (0.5, 0.8, 1.1), seed=7)
    again = identify(to_runs(logs), fitted, K)
    assert again.rms_fitted < 1.5 * again.noise[0]
    identified = again.names("identified")
    assert {"F1", "K0", "B1", "dead_time"} <= set(identified), identified
    for name, c in again.coefficients.items():
        if c.status == "identified":
            assert abs(c.value - truth[name]) <= 3 * c.std, (name, c.value, c.std, truth[name])
        elif c.status == "at bound":  # the paper-rig's 1 ms lag, a 30th of T: invisible
            assert c.value == 0.0 and name == "valve_tau" and truth[name] < 0.002
        else:
            assert c.value == c.prior == fitted.value(name), (name, c.status)


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    paper = pamjax.paper_scenario()
    truth = _paper_rig_truth()
    for back in (None, 0.5):
        logs = emulate(K, paper, paper, PAPER_RIG, TARGETS, back=back)
        result = identify(to_runs(logs), paper, K)
        print(f"paper-rig, K = {K:g}, targets {TARGETS}, reversals: {back is not None}")
        for name, c in result.coefficients.items():
            std = f"{c.std:.3g}" if c.std is not None else c.status
            print(f"  {name:>15}: {c.value:10.4g} ± {std:<18} true {truth[name]:.4g}")
