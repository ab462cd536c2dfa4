"""The sliding-mode controller of eq 14, with the valve's saturation.

u = (e + xd'' + C1 e' - f(x) + C2 sgn(D) + C3 D) / g(x),   e = xd - x1,  D = x2d - x2,
x2d = xd' + C1 e,

a backstepping SMC for the Lyapunov function V = e^2/2 + D^2/2, so c1 = C1 and the sign acts on D
(docs/model.md). The target is a step, so xd' = xd'' = 0. The controller designs with
`scenario.controller_muscle()` and inflation damping (eqs 8-9), whatever the plant does.

Model readings (docs/readings.md) change what the controller computes: `model_omits` drops terms
of its f, g; `e_dot="difference"` takes e' = (e(i) - e(i-1)) / T from the previous angle;
`sign_of` makes the sign act on e or on the angle x1 (eq 14's "sgn(x)" read literally).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp

from . import _smooth
from ._plant import State, drift_and_gain
from ._scenario import Scenario


class Control(NamedTuple):
    """The controller's output at one sample."""

    u: jnp.ndarray  # applied pressure, in [0, u_max]
    u_raw: jnp.ndarray  # eq 14 before saturation (the saturated value when singular)
    singular: jnp.ndarray  # |g(x)| < g_min: eq 14 was not divided, u was saturated instead


def model_drift_and_gain(state: State, k, scenario: Scenario):
    """The controller's f(x), g(x) (eqs 8-9, inflation damping), less the `model_omits` terms."""
    s = scenario
    muscle = s.controller_muscle()
    omits = s.omitted_terms  # empty for the paper's reading: eqs 8-9 as printed
    zero = {t: 0.0 for t in ("K0", "K1") if t in omits}
    muscle = dataclasses.replace(muscle, **zero)
    b_a = 0.0 if "B0" in omits else muscle.B0
    b_b = 0.0 if "B1" in omits else muscle.B1
    return drift_and_gain(state, 0.0 if "KL" in omits else k, s, muscle, b_a, b_b)


def smc(state: State, k, scenario: Scenario, x1_prev=None) -> Control:
    """Eq 14 with saturation to the valve's [0, u_max] and a guard for g(x) -> 0.

    When |g| < g_min the division is skipped and u goes to the limit that pushes D = 0 the right
    way (u_max if the numerator and g agree in sign, else 0), so no NaN or inf escapes and gradients
    stay finite. `x1_prev` is the previous sample's angle, used only with `e_dot="difference"`
    (None: the state's own angle, so e' = 0 at the first sample).
    """
    s = scenario
    f, g = model_drift_and_gain(state, k, s)
    e = s.xd - state.x1
    if s.e_dot == "difference":
        e_dot = ((state.x1 if x1_prev is None else x1_prev) - state.x1) / s.T
    else:
        e_dot = -state.x2
    delta = s.C1 * e - state.x2
    on = {"delta": delta, "error": e, "angle": state.x1}[s.sign_of]
    numerator = e + s.C1 * e_dot - f + s.C2 * _smooth.sign(on, s.smoothing) + s.C3 * delta
    singular = jnp.abs(g) < s.g_min
    # Double `where` so that the untaken branch never divides by ~0 (keeps gradients NaN-free).
    g_safe = jnp.where(singular, 1.0, g)
    u_limit = jnp.where(numerator * g >= 0, s.u_max, 0.0)
    u_raw = jnp.where(singular, u_limit, numerator / g_safe)
    return Control(_smooth.clip(u_raw, s.u_max, s.smoothing), u_raw, singular)
