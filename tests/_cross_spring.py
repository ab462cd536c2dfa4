"""Predictions across springs (run as a script): a scenario identified at K = 300 N/m from
emulated steps that reverse, judged by the rig's total error at other springs.

    python tests/_cross_spring.py

For each rig (the paper-rig and rigs whose muscle and effects differ from it): identify at
K = 300 the muscle alone from two steps, and the muscle with the rig's effects from two steps that
reverse (`validate --mode host --reversals`); then for each spring of
the catalogue the emulated rig's total error of a step to the held-out target 0.877 rad from rest
against the identified scenario's simulation of it (the rig runs the recorded controller, as
`validate --config mine.toml` does). Prints rig and predicted totals per spring and the median
|rig - simulation|.
"""

import dataclasses

import jax
import numpy as np
from _identify_emulated import emulate, to_runs, total_error_gap

import pamjax
from pamjax.hardware.emulator._physics import RIG_PRESETS
from pamjax.identification._fit import MUSCLE
from pamjax.identification._identify import identify
from pamjax.model._metrics import step_metrics

K = 300.0
HELD_OUT = 0.877
CATALOGUE = (60.0, 100.0, 150.0, 200.0, 300.0, 450.0, 600.0, 1000.0, 2000.0)
PAPER_RIG = RIG_PRESETS["paper-rig"]
RIGS = {
    "paper-rig": ({}, PAPER_RIG),
    "rig-B": (
        dict(F0=16.0, F1=186.0, K0=52.0, K1=2.3, B0=17.0, B1=7.6),
        PAPER_RIG._replace(friction=8.0, dead_zone=5.0, dead_time=0.015, lag=0.02),
    ),
    "rig-C": (
        dict(F0=10.0, F1=215.0, K0=30.0, K1=1.5, B0=25.0, B1=10.0),
        PAPER_RIG._replace(friction=25.0, dead_zone=3.0, dead_time=0.03, supply_deficit=20.0),
    ),
}


def main():
    jax.config.update("jax_enable_x64", True)
    paper = pamjax.paper_scenario()
    for name, (muscle, rig) in RIGS.items():
        plant = dataclasses.replace(paper, **muscle)
        steps = emulate(K, paper, plant, rig, (0.698, 1.047), seed=0)
        reversals = emulate(K, paper, plant, rig, (0.698, 1.047), seed=0, back=0.5)
        fits = {
            "muscle only, steps": identify(to_runs(steps), paper, K, MUSCLE).scenario,
            "with effects, reversals": identify(to_runs(reversals), paper, K).scenario,
        }
        print(f"{name}: effects {rig._asdict()}")
        gaps = {label: [] for label in fits}
        for k in CATALOGUE:
            g = emulate(k, paper, plant, rig, [HELD_OUT], seed=1)[0]
            t = np.arange(len(g["angle"])) * paper.T
            rig_total = step_metrics(t, g["angle"], HELD_OUT, float(paper.alpha))["total_error_rad"]
            row = []
            for label, scenario in fits.items():
                try:
                    rig_total, sim = total_error_gap(k, scenario, plant, rig, HELD_OUT, seed=1)
                except ValueError:  # the identified scenario's rollout is unstable at this K
                    sim = np.inf
                gaps[label].append(abs(rig_total - sim))
                row.append(f"{label}: predicted {sim:7.3f}")
            print(f"  K = {k:6g}: rig {rig_total:7.3f}  " + "  ".join(row))
        for label, g in gaps.items():
            print(
                f"  median |rig - simulation| ({label}): {np.median(g):.3f} rad, max {max(g):.3f}"
            )


if __name__ == "__main__":
    main()
