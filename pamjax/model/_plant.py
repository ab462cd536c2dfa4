"""The PAM-spring joint, eqs 6-11, and its forward-Euler step, eq 19.

State is `(x1, x2)`: angle (rad) and angular velocity (rad/s). All functions are pure and act on
one example; batch them with `jax.vmap`.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero

from ._scenario import Muscle, Scenario


class State(NamedTuple):
    """Joint state: angle x1 (rad) and angular velocity x2 (rad/s)."""

    x1: jnp.ndarray
    x2: jnp.ndarray


@jax.custom_jvp
def load_torque(c, x1):
    """c sin(x1), the load term of eq 8, without evaluating the sine when c == 0.

    The `paper` preset has no load (M = 0), and the float64 sine is the most expensive operation
    of a step. The branch is a real `lax.cond` whenever `c` is not batched (a vmap over K), and a
    select (both sides computed) when it is. The custom JVP keeps the derivative with respect to
    `c` (hence M, g0, L) exact at c = 0, where the untaken branch would otherwise hide it.
    """
    return jax.lax.cond(c == 0, lambda: jnp.zeros_like(x1), lambda: c * jnp.sin(x1))


@functools.partial(load_torque.defjvp, symbolic_zeros=True)
def _load_torque_jvp(primals, tangents):
    c, x1 = primals
    dc, dx1 = tangents
    value = load_torque(c, x1)

    def tangent():
        out = jnp.zeros_like(value)
        if not isinstance(dx1, SymbolicZero):
            out = out + c * jnp.cos(x1) * dx1
        if not isinstance(dc, SymbolicZero):
            out = out + dc * jnp.sin(x1)
        return out

    if isinstance(dc, SymbolicZero):  # differentiating in K or the state only: c cos(x1) dx1
        return value, jax.lax.cond(c == 0, lambda: jnp.zeros_like(value), tangent)
    return value, tangent()


def drift_and_gain(state: State, k, scenario: Scenario, muscle: Muscle, b_a, b_b):
    """f(x) and g(x) of eqs 8-9, with damping B(P) = b_a + b_b P (eq 2 or 3).

    Returns `(f, g)` with x2' = f + g u (eq 11); f in rad/s^2, g in rad/s^2 per pressure unit.
    `k` is the spring constant K_L (N/m).
    """
    s, mu = scenario, muscle
    x1, x2 = state
    # Divide once per scenario, not once per sample and step: XLA hoists these loop-invariant
    # scalars out of the scan, while `x1 / m` would stay a vector divide (no fast-math).
    two_m = 2.0 / s.m
    two_mr = two_m / s.r
    f = (
        (mu.F0 - s.FL) * two_mr
        - (mu.K0 + k) * two_m * x1
        - b_a * two_m * x2
        - load_torque(s.M * s.g0 * s.L * (two_mr / s.r), x1)
    )
    g = mu.F1 * two_mr - mu.K1 * two_m * x1 - b_b * two_m * x2
    return f, g


def damping(scenario: Scenario, muscle: Muscle, deflating):
    """(b_a, b_b) of B(P) = b_a + b_b P: eq 2 while inflating, eq 3 while deflating.

    The paper gives B2, B3 < 0 and says the sign marks the direction of motion, so eq 3 enters as a
    damping of magnitude -(B2 + B3 P). With `damping="inflation"` (the paper's eq 7) eq 2 is used
    throughout and `deflating` is ignored. `deflating` is whatever the law switches on: the
    pressure falling ("switching") or the angle falling ("velocity", see `euler_step`).
    """
    if scenario.damping == "inflation":
        return muscle.B0, muscle.B1
    b_a = jnp.where(deflating, -muscle.B2, muscle.B0)
    b_b = jnp.where(deflating, -muscle.B3, muscle.B1)
    return b_a, b_b


def euler_step(state: State, u, k, scenario: Scenario, deflating=False, dt=None) -> State:
    """One forward-Euler step of the plant, eq 19: x(i+1) = x(i) + T (A x + B u + C).

    `u` is the applied pressure; `deflating` says the pressure is falling (used by
    `damping="switching"`; `damping="velocity"` switches on x2 < 0 instead). `dt` is the step
    (default the scenario's T; `sample_step` passes T / substeps).
    The plant always uses the scenario's own coefficients, never `scenario.model`.
    """
    plant = scenario.plant_muscle()
    if scenario.damping == "velocity":
        deflating = state.x2 < 0
    b_a, b_b = damping(scenario, plant, deflating)
    f, g = drift_and_gain(state, k, scenario, plant, b_a, b_b)
    h = scenario.T if dt is None else dt
    return State(state.x1 + h * state.x2, state.x2 + h * (f + g * u))
