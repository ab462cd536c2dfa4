"""Every number the report quotes from the paper (Zhou et al., RA-L 2022), in one place.

Each constant names the table or figure it comes from. Nothing here is computed: these are the
values as printed, so the report can set pamjax's numbers beside them. Where the paper's text and
a table disagree (the optimum is "320" in the text and Fig 5, "300" in Tables IV-V, because the
prototype used a 300 N/m spring), both are kept and the docstring says which is which.
"""

from __future__ import annotations

#: Section V-A: the optimiser's settings (beta, delta as printed "10e-5", step size epsilon).
GDM_SETTINGS = {"beta": 0.9, "delta": 10e-5, "epsilon": 1.0}

#: Table I: random-walk step sizes v1, v2 by the location of K (lower bound exclusive, upper
#: inclusive), as ((k_low, k_high), v1, v2).
TABLE_I = (
    ((5000.0, float("inf")), 1000.0, 100.0),
    ((200.0, 5000.0), 200.0, 50.0),
    ((50.0, 200.0), 100.0, 30.0),
    ((10.0, 50.0), 60.0, 1.0),
    ((0.0, 10.0), 30.0, 1.0),
)

#: Table III: initial K (N/m) -> optimal K (N/m); every run's cost is 11.08 rad.
TABLE_III_STARTS = (10.0, 100.0, 2000.0, 5000.0, 10000.0)
TABLE_III_K_OPT = (318.0, 317.0, 320.0, 321.0, 319.0)
TABLE_III_COST = 11.08  # rad, the same for all five starts
#: Section V-A: "The process converged within 350 iterations" (Fig 4, start K = 10000).
TABLE_III_MAX_ITERATIONS = 350
FIG4_START = 10000.0

#: Section V-A / Fig 5: the optimum the paper settles on and the springs Fig 5 compares it with.
K_OPT_TEXT = 320.0
FIG5_KS = (60.0, 320.0, 600.0, 2000.0, 8000.0)

#: Tables IV and V: the springs of the comparison, as the tables' headers print them (the
#: prototype's 300 N/m stands in for the optimum 320; the paper says they differ little).
TABLE_KS = (60.0, 300.0, 600.0, 2000.0, 8000.0)

#: Table IV, simulation column (the prototype's value is in brackets in the paper).
#: Overshoot and steady-state error in rad; settling and delay time in ms; inf = never settles.
TABLE_IV_SIM = {
    "overshoot_rad": (0.28, 0.002, 0.0, 0.0, 0.0),
    "settling_time_ms": (1560.0, 770.0, 805.0, 840.0, float("inf")),
    "delay_time_ms": (385.0, 400.0, 420.0, 508.0, 533.0),
    "steady_state_error_rad": (0.0, 0.0, 0.0, 0.0, 0.12),
}
TABLE_IV_PROTOTYPE = {
    "overshoot_rad": (0.17, 0.01, 0.008, 0.0, 0.0),
    "settling_time_ms": (1352.0, 930.0, 1050.0, 1385.0, float("inf")),
    "delay_time_ms": (528.0, 560.0, 680.0, 732.0, 870.0),
    "steady_state_error_rad": (0.02, 0.02, 0.03, 0.02, 0.27),
}

#: Table V: total error (eq 21's sum, rad) per spring of TABLE_KS.
TABLE_V_SIM = (22.573, 11.084, 11.241, 11.637, 28.027)
TABLE_V_PROTOTYPE = (19.321, 16.566, 17.818, 19.247, 48.890)

#: Table VI: the perturbations of B0 (N s/m) and the resulting shifts of the optimal K (N/m).
#: Section V-D: every coefficient is perturbed by the same amounts.
TABLE_VI_DELTAS = (20.0, 10.0, -10.0, -20.0)
TABLE_VI_K_SHIFTS_B0 = (74.0, 40.0, -80.0, -20.0)

#: Table VII: sensitivity S of eq 23 (mean |dK*/dtheta|, N/m per unit of theta).
TABLE_VII = {"K0": 1.000, "K1": 5.612, "B0": 4.175, "B1": 17.062, "F0": 0.686, "F1": 1.088}

#: Section V-C, Figs 7-8 (prototype only): the additional experiments. K = 8000 is left out
#: ("incapable of tracking"); the paper finds K = 300 best in every case.
ADDITIONAL_KS = (60.0, 300.0, 600.0, 2000.0)
ADDITIONAL_XDS = (0.698, 1.047)  # rad (about 40 and 60 degrees), Fig 7
ADDITIONAL_LOAD_KG = 0.25  # 250 g, Fig 8
ADDITIONAL_LOAD_XD = 0.877  # rad (50 degrees), Fig 8
ADDITIONAL_BEST_K = 300.0


def table_vi_sensitivity_b0() -> float:
    """Eq 23 applied to Table VI: mean |dK/dB0|; the paper's Table VII gives 4.175 for B0."""
    pairs = zip(TABLE_VI_K_SHIFTS_B0, TABLE_VI_DELTAS, strict=True)
    return sum(abs(dk / d) for dk, d in pairs) / len(TABLE_VI_DELTAS)
