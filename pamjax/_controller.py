"""The sliding-mode controller of eq 14, with the valve's saturation.

u = (e + xd'' + C1 e' - f(x) + C2 sgn(D) + C3 D) / g(x),   e = xd - x1,  D = x2d - x2,
x2d = xd' + C1 e,

a backstepping SMC for the Lyapunov function V = e^2/2 + D^2/2, so c1 = C1 and the sign acts on D
(docs/model.md). The target is a step, so xd' = xd'' = 0. The controller designs with
`scenario.controller_muscle()` and inflation damping (eqs 8-9), whatever the plant does.
"""

from __future__ import annotations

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


def smc(state: State, k, scenario: Scenario) -> Control:
    """Eq 14 with saturation to the valve's [0, u_max] and a guard for g(x) -> 0.

    When |g| < g_min the division is skipped and u goes to the limit that pushes D = 0 the right
    way (u_max if the numerator and g agree in sign, else 0), so no NaN or inf escapes and gradients
    stay finite.
    """
    s = scenario
    muscle = s.controller_muscle()
    f, g = drift_and_gain(state, k, s, muscle, muscle.B0, muscle.B1)
    e = s.xd - state.x1
    e_dot = -state.x2
    delta = s.C1 * e - state.x2
    numerator = e + s.C1 * e_dot - f + s.C2 * _smooth.sign(delta, s.smoothing) + s.C3 * delta
    singular = jnp.abs(g) < s.g_min
    # Double `where` so that the untaken branch never divides by ~0 (keeps gradients NaN-free).
    g_safe = jnp.where(singular, 1.0, g)
    u_limit = jnp.where(numerator * g >= 0, s.u_max, 0.0)
    u_raw = jnp.where(singular, u_limit, numerator / g_safe)
    return Control(_smooth.clip(u_raw, s.u_max, s.smoothing), u_raw, singular)
