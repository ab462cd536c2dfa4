"""Identification judged on emulated rig data it was not fitted to, and its standard errors
checked against the truth over many noise seeds.

Run as a script (`python tests/test_identify_emulated.py`) it prints the held-out numbers of the
closing note.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _identify_emulated import emulate, to_runs, total_error_gap

import pamjax
from pamjax.hardware.emulator._physics import IDEAL, RIG_PRESETS, initial_state, rig_step
from pamjax.identification import _identifiability as ida
from pamjax.identification._fit import MUSCLE
from pamjax.identification._identify import identify
from pamjax.model._ranges import hard_violations

K = 300.0
FIT_TARGETS = (0.698, 1.047)
HELD_OUT = 0.877
TRUE = dict(K0=52.0, K1=2.3, B0=17.0, B1=7.6, F0=16.0, F1=186.0)
PAPER_RIG = RIG_PRESETS["paper-rig"]
#: The paper-rig's sensor (noise, quantisation) and nothing else of it.
SENSOR = IDEAL._replace(
    **{n: getattr(PAPER_RIG, n) for n in IDEAL._fields if n.startswith(("noise_", "quant_"))}
)


def heldout(seed: int):
    """Fit the paper-rig emulator's steps to FIT_TARGETS (K = 300); return the fit and the
    held-out |rig - simulation| of the total error, for the paper preset and for the fit."""
    paper = pamjax.paper_scenario()
    logs = emulate(K, paper, paper, PAPER_RIG, FIT_TARGETS, seed=seed)
    result = identify(to_runs(logs), paper, K, MUSCLE)
    gaps = {}
    for name, host in (("paper", paper), ("identified", result.scenario)):
        rig, sim = total_error_gap(K, host, paper, PAPER_RIG, HELD_OUT, seed=100 + seed)
        gaps[name] = (rig, sim, abs(rig - sim))
    return result, gaps


@pytest.mark.parametrize("seed", [0, 1])
def test_identified_scenario_predicts_the_held_out_step(seed):
    result, gaps = heldout(seed)
    # The paper-rig's friction and dead zone make a three-element fit leave F0's (and often K0's)
    # nominal range; the hard physical ranges hold.
    assert not hard_violations(result.fitted, K)
    assert result.coefficients["F0"].value < 0 and "dead zone" in result.coefficients["F0"].note
    # |rig - simulation| of the held-out total error: at most half of the paper preset's.
    assert gaps["identified"][2] <= 0.5 * gaps["paper"][2], gaps
    # ... and the identified plant is a three-element muscle within the hard ranges, not a
    # number reported "to nine digits": every identified coefficient has a standard error.
    for c in result.coefficients.values():
        assert c.status != "identified" or (c.std is not None and c.std > 0)


def test_standard_errors_cover_the_truth():
    """Coverage over 100 noise seeds: emulated rig with the true muscle TRUE (unlike the
    controller's model), MPU6050-like sensor noise and quantisation, no other non-ideality (the
    model is right). Nominal coverage: 68.3 % of the estimates within 1 standard error, 95.4 %
    within 2. The counts must lie in their two-sided 99.9 % binomial intervals (n = 100):
    53 ... 83 at 1 sigma, >= 89 at 2 sigma. Standard errors 1.5 times too small or too large
    would fail (about 50 and 87 at 1 sigma)."""
    host = pamjax.paper_scenario()
    plant = dataclasses.replace(host, **TRUE)
    sensor = SENSOR
    z = {n: [] for n in MUSCLE}
    for seed in range(100):
        logs = emulate(K, host, plant, sensor, FIT_TARGETS, seed=seed)
        result = identify(to_runs(logs), host, K, MUSCLE)
        for n, c in result.coefficients.items():
            assert c.status == "identified", (seed, n, c.note)
            z[n].append((c.value - TRUE[n]) / c.std)
    for n, values in z.items():
        a = np.abs(np.array(values))
        assert 53 <= np.sum(a <= 1) <= 83, (n, np.sum(a <= 1))
        assert np.sum(a <= 2) >= 89, (n, np.sum(a <= 2))


def test_step_responses_cannot_separate_friction_from_f0():
    """Why plain steps are not the recording to identify the rig's effects from: with the
    paper-rig's own physics as the model, the Jacobian of the replay at the true values (paper
    muscle, paper-rig non-idealities) has friction and F0 correlated +-1 (on steps that never
    reverse, Coulomb friction acts exactly as a lower F0), while the dead zone and dead time are
    separable (`validate --reversals` separates friction too: test_identify_effects.py)."""
    paper = pamjax.paper_scenario()
    logs = emulate(K, paper, paper, PAPER_RIG, FIT_TARGETS, seed=0)
    names = ("F0", "F1", "friction", "dead_zone", "dead_time")

    def residuals(theta):
        s = dataclasses.replace(paper, F0=theta[0], F1=theta[1])
        rig = PAPER_RIG._replace(friction=theta[2], dead_zone=theta[3], dead_time=theta[4])
        out = []
        for g in logs:
            rs = initial_state(dataclasses.replace(s, x1_0=g["angle"][0]))

            def body(rs, u, s=s, rig=rig):
                return rig_step(rs, u, K, s, rig), rs.plant.x1

            _, angle = jax.lax.scan(body, rs, jnp.asarray(g["pressure"]))
            out.append(angle - g["angle"])
        return jnp.concatenate(out)

    rig = PAPER_RIG
    truth = jnp.array([paper.F0, paper.F1, rig.friction, rig.dead_zone, rig.dead_time])
    jac = np.asarray(jax.jacfwd(residuals)(truth)) * np.asarray(truth)
    analysis = ida.analyse(jac, np.asarray(residuals(truth)), jac.shape[0] - 5, 0.0)
    corr = analysis.correlation
    i, j = names.index("F0"), names.index("friction")
    assert analysis.singular and abs(corr[i, j]) == pytest.approx(1.0, abs=1e-6)
    free = [names.index(n) for n in ("F1", "dead_zone", "dead_time")]
    separable = ida.analyse(jac[:, free], np.asarray(residuals(truth)), jac.shape[0] - 3, 0.0)
    assert not separable.singular and np.max(np.abs(np.triu(separable.correlation, 1))) < 0.99


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    for seed in (0, 1):
        result, gaps = heldout(seed)
        print(f"seed {seed}: fitted", {n: round(v, 2) for n, v in result.fitted.items()})
        for name, (rig, sim, gap) in gaps.items():
            print(f"  {name:>10}: rig {rig:.3f}  simulation {sim:.3f}  |rig - sim| {gap:.3f}")
