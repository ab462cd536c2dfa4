"""The model readings: where the paper is silent or ambiguous, each way of reading it as a scenario.

A reading is the `paper` preset (Table II as printed) plus a few scenario fields; its gains and
horizon are not part of it: they are fitted to Table V for each reading (`_fits`). The `paper`
reading is the preset itself, fitted by `pamjax calibrate`. docs/readings.md has the table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from .._errors import InputError


@dataclasses.dataclass(frozen=True)
class Reading:
    """One reading: a name, what it means, and the scenario fields it changes on the preset."""

    name: str
    family: str
    description: str
    changes: Mapping[str, Any] = dataclasses.field(default_factory=dict)


def _r(name: str, family: str, description: str, **changes: Any) -> Reading:
    return Reading(name, family, description, changes)


#: Every reading, in the order the study reports them.
READINGS: tuple[Reading, ...] = (
    _r("paper", "baseline", "eqs 7-19 as written: full model, sgn(D), e' = -x2, one Euler step"),
    # the controller's model of eqs 8-9 leaves terms out
    _r("omit_KL", "controller model", "f(x) without the spring K_L", model_omits="KL"),
    _r("omit_K1B1", "controller model", "g(x) = 2 F1/(m r): no K1, B1", model_omits="K1,B1"),
    _r("omit_K1", "controller model", "g(x) without K1", model_omits="K1"),
    _r("omit_B1", "controller model", "g(x) without B1", model_omits="B1"),
    _r(
        "omit_KL_K1B1",
        "controller model",
        "f without K_L and g = 2 F1/(m r)",
        model_omits="KL,K1,B1",
    ),
    _r("omit_B0", "controller model", "f(x) without the damping B0", model_omits="B0"),
    # timing
    _r("delay1", "timing", "u(i) computed from x(i-1): one-sample computation delay", ctrl_delay=1),
    _r("edot_diff", "timing", "e' by backward difference (e(i) - e(i-1))/T", e_dot="difference"),
    # eq 14 literally
    _r("sgn_e", "eq 14", "C2 sgn(e) instead of C2 sgn(D)", sign_of="error"),
    _r("sgn_x", "eq 14", "C2 sgn(x) with x the angle, as printed", sign_of="angle"),
    # damping law (eqs 2-3)
    _r("damp_switch", "damping", "eq 3 while the pressure falls (sign of dP)", damping="switching"),
    _r("damp_velocity", "damping", "eq 3 while the angle falls (sign of x2)", damping="velocity"),
    # valve and integration
    _r("lag20", "valve", "pressure lags the command, tau = 20 ms (not modelled)", valve_tau=0.02),
    _r("lag50", "valve", "pressure lags the command, tau = 50 ms (not modelled)", valve_tau=0.05),
    _r("sub4", "integration", "plant: 4 Euler steps per 35 ms sample", substeps=4),
    _r("sub10", "integration", "plant: 10 Euler steps per 35 ms sample", substeps=10),
    # the paper's text
    _r("m5", "text", "m = 5 g, the pulley mass of Section IV-A (Table II: 15 g)", m=5.0),
    # combinations: an unmodelled B1 needs a finer plant step to stay stable (docs/readings.md)
    _r(
        "omit_K1B1_sub5",
        "combination",
        "g = 2 F1/(m r); plant: 5 Euler steps per sample",
        model_omits="K1,B1",
        substeps=5,
    ),
    _r(
        "omit_K1B1_sub10",
        "combination",
        "g = 2 F1/(m r); plant: 10 Euler steps per sample",
        model_omits="K1,B1",
        substeps=10,
    ),
    _r(
        "omit_K1B1_sub20",
        "combination",
        "g = 2 F1/(m r); plant: 20 Euler steps per sample",
        model_omits="K1,B1",
        substeps=20,
    ),
    _r(
        "omit_B1_sub10",
        "combination",
        "g without B1; plant: 10 Euler steps per sample",
        model_omits="B1",
        substeps=10,
    ),
    _r(
        "omit_K1B1_sub10_lag20",
        "combination",
        "g = 2 F1/(m r); 10 plant steps per sample; valve lag tau = 20 ms",
        model_omits="K1,B1",
        substeps=10,
        valve_tau=0.02,
    ),
    _r(
        "velocity_sub4",
        "combination",
        "eq 3 while the angle falls; 4 plant steps per sample",
        damping="velocity",
        substeps=4,
    ),
    _r(
        "velocity_sub4_edot",
        "combination",
        "eq 3 while the angle falls; 4 plant steps per sample; e' by difference",
        damping="velocity",
        substeps=4,
        e_dot="difference",
    ),
)

NAMES = tuple(r.name for r in READINGS)


def get(name: str) -> Reading:
    """The reading called `name`; `InputError` naming the choices otherwise."""
    for reading in READINGS:
        if reading.name == name:
            return reading
    raise InputError(f"unknown reading {name!r}; choose from {', '.join(NAMES)}")
