"""Physical ranges of the PAM coefficients: hard limits a muscle cannot cross, nominal ones it
should keep, and what an effective value outside the nominal range stands for.

The three-element model (eqs 1-4) has coefficients with a hard physical sign: the force must grow
with pressure (F1 > 0), damping cannot feed energy in (B0, B1 >= 0 while inflating; B2, B3 <= 0,
the magnitude -(B2 + B3 P) of eq 3, while deflating) and the joint must have a restoring stiffness
at zero pressure (K0 + K > 0 for the spring K in use). A scenario outside these is not a muscle:
`check_ranges` rejects it.

Other values are possible but outside what a PAM does on its own (F0 < 0, K0 < 0, K1 < 0). An
identified scenario gets them when the model absorbs what real rigs add and the three-element model
cannot represent: on a rising step a valve dead zone d takes F1 d off the force, and Coulomb
friction c (rad/s^2) takes c m r / 2 off it, so both show up as a negative F0. `check_ranges`
returns one warning per such value, saying what it stands for.

The rig's effects (`model._effects`) are modelled rather than absorbed when the scenario gives them:
each is >= 0, a dead zone and a supply deficit leave the valve some range (< u_max), and a dead
time fits the valve's delay line (<= (DELAY_SLOTS - 1) T); `check_ranges` rejects others.

The other numeric fields have a meaning too (`FIELD_LIMITS`): a mass, a length, a gain, an angle
or a weight outside its range is refused by the same `check_ranges`, so `--set`, a TOML file, a
perturbation, a sweep's reach and the Python API all get one answer. Eq 21's joint needs both
K > 0 (its penalty branch) and K0 + K > 0: `feasible` is that rule for traced values (the cost's
penalty branch, so every search stays inside it), `check_spring` the same rule on the host, for
the commands that are given a K.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from typing import NamedTuple

from .._errors import InputError

#: Length of the valve's dead-time delay line in samples (dead times up to (DELAY_SLOTS - 1) T).
DELAY_SLOTS = 24


class Range(NamedTuple):
    """Limits of one coefficient: `hard` is (lo, hi, strict) or None, `nominal` (lo, hi)."""

    hard: tuple[float, float, bool] | None
    nominal: tuple[float, float]
    why: str


INF = math.inf

#: The range table. K0's hard limit is K0 > -K, checked where the spring K is known.
RANGES: dict[str, Range] = {
    "F0": Range(None, (0.0, INF), "force of the muscle at zero pressure"),
    "F1": Range((0.0, INF, True), (0.0, INF), "the force must grow with pressure"),
    "K0": Range(None, (0.0, INF), "stiffness of the unpressurised muscle"),
    "K1": Range(None, (0.0, INF), "stiffness gained per unit pressure"),
    "B0": Range((0.0, INF, False), (0.0, INF), "damping cannot feed energy in"),
    "B1": Range((0.0, INF, False), (0.0, INF), "damping cannot feed energy in"),
    "B2": Range((-INF, 0.0, False), (-INF, 0.0), "deflation damping is -(B2 + B3 P) >= 0"),
    "B3": Range((-INF, 0.0, False), (-INF, 0.0), "deflation damping is -(B2 + B3 P) >= 0"),
}


#: Why each effect of the rig is >= 0 (they are magnitudes: 0 is an ideal rig).
EFFECT_WHY: dict[str, str] = {
    "friction": "friction opposes the motion",
    "viscous": "friction opposes the motion",
    "dead_zone": "a dead zone removes pressure",
    "dead_time": "the valve cannot act before its command",
    "valve_tau": "a lag's time constant",
    "supply_deficit": "the supply removes range",
}


def effect_violations(scenario) -> list[str]:
    """Messages for the rig's effects of `scenario` outside their physical range (traced or
    batched values skipped)."""
    out = []
    u_max = _concrete(scenario.u_max)
    for name, why in EFFECT_WHY.items():
        value = _concrete(getattr(scenario, name))
        if value is None:
            continue
        if value < 0:
            out.append(f"{name} must be >= 0 ({why}), got {value:g}")
        elif name in ("dead_zone", "supply_deficit") and u_max is not None and value >= u_max:
            out.append(f"{name} must be < u_max = {u_max:g} (the valve's range), got {value:g}")
        elif name == "dead_time" and value > (DELAY_SLOTS - 1) * scenario.T:
            out.append(
                f"dead_time must be <= {(DELAY_SLOTS - 1) * scenario.T:g} s ({DELAY_SLOTS - 1} "
                f"samples of T, the valve's delay line), got {value:g}"
            )
    return out


def _concrete(value) -> float | None:
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):  # traced or batched
        return None


#: Eq 21's penalty for K <= 0 (and K0 + K <= 0). The paper prints "10e10"; read literally that is
#: 1e11. Its only job is to dominate every reachable cost, which either reading does.
INFEASIBLE_COST = 10e10
#: Angles: a joint of this kind turns less than half a turn either way.
ANGLE_LIMIT = math.pi
#: rad/s: an initial speed of a pulley this size; far beyond any step response (about 10 rad/s).
SPEED_LIMIT = 1e3
#: Eq 20's overshoot weight: >= 0 (a negative weight rewards overshoot), and small enough that
#: no cost reaches eq 21's penalty (100 x the escape radius x 1e7 samples < 1e11).
ALPHA_LIMIT = 100.0

#: The range of every other numeric field: (lo, hi, strict at lo), what the field is.
FIELD_LIMITS: dict[str, tuple[float, float, bool, str]] = {
    "m": (0.0, INF, True, "a mass"),
    "r": (0.0, INF, True, "a pulley radius"),
    "FL": (0.0, INF, False, "a spring's pre-tension: a spring only pulls"),
    "M": (0.0, INF, False, "a load mass"),
    "L": (0.0, INF, False, "an arm length"),
    "g0": (0.0, INF, False, "gravity's magnitude"),
    "C1": (0.0, INF, True, "eq 14's c1: the sliding surface needs c1 > 0"),
    "C2": (0.0, INF, False, "eq 14's switching gain"),
    "C3": (0.0, INF, False, "eq 14's proportional gain"),
    "xd": (-ANGLE_LIMIT, ANGLE_LIMIT, False, "a joint angle in rad, within half a turn"),
    "x1_0": (-ANGLE_LIMIT, ANGLE_LIMIT, False, "a joint angle in rad, within half a turn"),
    "x2_0": (-SPEED_LIMIT, SPEED_LIMIT, False, "an initial speed in rad/s"),
    "alpha": (0.0, ALPHA_LIMIT, False, "eq 20's overshoot weight"),
    "u_max": (0.0, INF, True, "the valve's upper limit"),
}


def field_violations(scenario) -> list[str]:
    """Messages for the fields of `FIELD_LIMITS` outside their range (every element of a batched
    field; traced ones skipped)."""
    out = []
    for name, (lo, hi, strict, why) in FIELD_LIMITS.items():
        values = _values(getattr(scenario, name))
        if values is None:  # traced
            continue
        bad = [v for v in values if v < lo or v > hi or (strict and v == lo)]
        if bad:
            if hi == INF:
                bound = f"> {lo:g}" if strict else f">= {lo:g}"
            else:
                bound = f"in [{lo:g}, {hi:g}]"
            out.append(f"{name} must be {bound} ({why}), got {bad[0]:g}")
    return out


def _values(value) -> list[float] | None:
    """Every element of a field's value as floats, None where it is traced (inside jit/vmap).
    This module does not import numpy: an array can only come from a program that has."""
    try:
        return [float(value)]
    except (TypeError, ValueError):
        pass
    np = sys.modules.get("numpy")
    try:
        return None if np is None else np.asarray(value, float).ravel().tolist()
    except (TypeError, ValueError):  # a tracer: JAX's conversion errors are TypeErrors
        return None


def clip_to_range(name: str, value: float) -> float | None:
    """`value` moved onto the non-strict hard bound of field `name` that it crosses (B1 = -11 ->
    0); `value` itself inside the range; None across a strict bound (F1 > 0) or for K0, whose
    bound depends on the spring."""
    if name in FIELD_LIMITS:
        lo, hi, strict, _ = FIELD_LIMITS[name]
    elif name in RANGES and RANGES[name].hard is not None:
        lo, hi, strict = RANGES[name].hard
    else:
        return None if name == "K0" else value
    if value < lo or (strict and value == lo):
        return None if strict else lo
    return min(value, hi)


def feasible(k, scenario):
    """Eq 21's feasible springs, traced or not: K > 0 and K0 + K > 0 (elementwise)."""
    return (k > 0) & (k + scenario.K0 > 0)


def check_spring(k: float, scenario, what: str = "K") -> float:
    """`k` as a float, or `InputError` where eq 21 has no cost for it (K <= 0, K0 + K <= 0).

    "> 0" means at least the smallest normal float: XLA on a CPU flushes subnormal numbers to
    zero, so the traced rule (`feasible`) sees a subnormal K, or K0 + K, as 0."""
    k = float(k)
    if not k >= sys.float_info.min:
        raise InputError(
            f"{what} must be > 0 N/m (eq 21 has a penalty there, not a cost), got {k:g}"
        )
    k0 = float(scenario.K0)
    if not k + k0 >= sys.float_info.min:
        raise InputError(
            f"{what} = {k:g} N/m: K0 + K must be > 0 (a restoring stiffness at zero pressure), "
            f"and K0 = {k0:g} N/m: use K > {-k0:g} N/m"
        )
    return k


def hard_lower_bound(name: str, k: float | None = None) -> tuple[float, bool]:
    """The hard lower limit of coefficient `name` as (value, strict); -inf if it has none.

    K0's is -K (K0 + K > 0) when the spring constant `k` is given; an effect of the rig's is 0.
    """
    if name == "K0":
        return (-float(k), True) if k is not None else (-INF, False)
    if name in EFFECT_WHY:
        return 0.0, False
    hard = RANGES[name].hard
    return (hard[0], hard[2]) if hard is not None else (-INF, False)


def _outside(value: float, lo: float, hi: float, strict: bool) -> bool:
    return value <= lo or value >= hi if strict else value < lo or value > hi


def hard_violations(values: Mapping[str, float], k: float | None = None) -> list[str]:
    """Messages for the coefficients in `values` outside their hard physical range."""
    out = []
    for name, value in values.items():
        if name not in RANGES:
            continue
        if name == "K0":
            if k is not None and not value + k > 0:
                out.append(
                    f"K0 + K must be > 0 (a restoring stiffness at zero pressure), got "
                    f"K0 = {value:g} with K = {k:g} N/m"
                )
            continue
        hard = RANGES[name].hard
        if hard is not None and _outside(value, *hard):
            lo, hi, strict = hard
            eq = "" if strict else "="
            bound = f">{eq} {lo:g}" if hi == INF else f"<{eq} {hi:g}"
            out.append(f"{name} must be {bound} ({RANGES[name].why}), got {value:g}")
    return out


def meaning(name: str, value: float, scenario) -> str:
    """What an effective value outside the nominal range stands for (empty if inside)."""
    lo, hi = RANGES[name].nominal
    if lo <= value <= hi:
        return ""
    m, r, f1 = float(scenario.m), float(scenario.r), float(scenario.F1)
    if name == "F0":
        parts = [f"Coulomb friction of {-value * 2.0 / (m * r):.3g} rad/s^2"]
        if f1 > 0:
            unit = scenario.unit("u_max")
            parts.insert(0, f"an effective valve dead zone of {-value / f1:.3g} {unit}")
        return (
            f"F0 = {value:.4g} < 0 stands for " + " or ".join(parts) + " (or both: on a rising "
            "step they act alike)"
        )
    if name == "K0":
        return (
            f"K0 = {value:.4g} < 0: the joint is {-value:.3g} N/m softer than its spring alone "
            "(friction or a dead zone that grows with the angle, or a spring softer than K), and "
            f"K0 + K > 0 needs a spring K > {-value:.3g} N/m"
        )
    if name == "K1":
        return (
            f"K1 = {value:.4g} < 0: the stiffness falls with pressure (not a PAM's own behaviour, "
            "it trades off against F0 and K0 in a fit)"
        )
    return f"{name} = {value:.4g} is outside its nominal range [{lo:g}, {hi:g}]"


def check_ranges(scenario, k: float | None = None) -> list[str]:
    """Validate the scenario's PAM coefficients (plant and controller model) against `RANGES`.

    Raises `InputError` naming the first coefficient outside its hard physical range (K0 + K > 0
    only when `k` is given); returns one warning per effective value outside its nominal range.
    Values that are traced or batched (inside jit/vmap) are skipped.
    """
    effects = effect_violations(scenario)
    if effects:
        raise InputError(effects[0])
    fields = field_violations(scenario)
    if fields:
        raise InputError(fields[0])
    warnings = []
    for prefix, muscle in (("", scenario), ("model.", scenario.model)):
        if muscle is None:
            continue
        values = {}
        for name in RANGES:
            try:
                values[name] = float(getattr(muscle, name))
            except (TypeError, ValueError):  # traced or batched
                continue
        hard = hard_violations(values, k)
        if hard:
            raise InputError(prefix + hard[0])
        if prefix:
            continue  # the controller's model is the user's choice; only the plant is interpreted
        # B2, B3 only act with the switching damping law; F0 / K0 / K1 have meanings.
        for name in ("F0", "K0", "K1"):
            text = meaning(name, values[name], scenario) if name in values else ""
            if text:
                warnings.append(text)
    return warnings


def warning_line(warnings: list[str]) -> str:
    """The warnings of `check_ranges` as the one stderr line the CLI prints (empty if none)."""
    if not warnings:
        return ""
    return "warning: effective values outside their nominal range: " + "; ".join(warnings)
