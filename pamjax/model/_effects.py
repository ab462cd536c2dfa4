"""The rig's effects on the plant: valve dead time, dead zone, supply limit and lag, and friction.

One sample T of the plant with the effects the scenario models (`Scenario.effects`), in the order a
rig applies them:

1. the valve's input: the command enters a delay line and the valve sees the command of
   `dead_time` s ago, linearly interpolated between samples (a continuous, differentiable
   parameter); a dead zone d gives max(u - d, 0) u_max / (u_max - d) (nothing below d, the full
   range kept); the supply caps it at u_max - `supply_deficit`;
2. per plant step h = T / substeps: the valve's first-order lag p <- (1 - a) p + a p_in,
   a = 1 - exp(-h / valve_tau) (no lag: p = p_in), then eq 19 with the pressure p (falling when p
   drops: the `switching` damping law);
3. friction: a viscous deceleration `viscous` * x2 and a Coulomb deceleration `friction` that
   takes up to h * friction of speed per step and cannot reverse the motion: the joint sticks
   while the drive cannot overcome it (stiction at the Coulomb level).

With `smoothing` > 0 the dead zone, the supply cap and the stick are softplus-rounded (widths
eps u_max for pressures, eps rad/s for the speed), so gradients exist everywhere; with 0 they are
exact. An effect left at None is not computed at all; every effect at 0 gives eq 19's numbers.
`pamjax.hardware.emulator._physics` and the QEMU board's plant.c implement the same forms.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import _smooth
from ._plant import State, euler_step
from ._scenario import DELAY_SLOTS, Scenario


class Valve(NamedTuple):
    """The valve between samples: the commands in flight and its output pressure."""

    delay: jnp.ndarray | None  # (DELAY_SLOTS,) commands, newest first; None without dead_time
    pressure: jnp.ndarray  # the valve's output (the muscle's pressure)


def initial_valve(scenario: Scenario, x1) -> Valve | None:
    """The valve at rest (no command in flight, no pressure); None when no effect is modelled."""
    if not scenario.effects():
        return None
    delay = None if scenario.dead_time is None else jnp.zeros(DELAY_SLOTS, x1.dtype)
    return Valve(delay, jnp.zeros_like(x1))


def valve_input(valve: Valve, command, scenario: Scenario):
    """Step 1: (new delay line, the pressure the valve heads for)."""
    s = scenario
    delay, u = valve.delay, command
    if delay is not None:
        delay = jnp.concatenate([jnp.reshape(command, (1,)).astype(delay.dtype), delay[:-1]])
        slots = jnp.clip(s.dead_time / s.T, 0.0, DELAY_SLOTS - 1.0)
        i0 = jnp.floor(slots)
        frac = slots - i0
        i0 = i0.astype(int)
        u = (1.0 - frac) * delay[i0] + frac * delay[jnp.minimum(i0 + 1, DELAY_SLOTS - 1)]
    if s.dead_zone is not None:
        u = _smooth.relu(u - s.dead_zone, s.smoothing, s.u_max) * (
            s.u_max / (s.u_max - s.dead_zone)
        )
    if s.supply_deficit is not None:
        cap = s.u_max - s.supply_deficit
        if s.smoothing == 0:
            u = jnp.minimum(u, cap)  # exact: cap - max(cap - u, 0) rounds
        else:
            u = cap - _smooth.relu(cap - u, s.smoothing, s.u_max)
    return delay, u


def lag(pressure, target, scenario: Scenario, h: float):
    """Step 2's valve lag over one plant step h; the target itself without `valve_tau`."""
    if scenario.valve_tau is None:
        return target
    # exp(-h / tau) written so that tau = 0 is exact (a = 1) and differentiable nearby.
    a = 1.0 - jnp.exp(-h / jnp.maximum(scenario.valve_tau, 1e-9))
    # (1 - a) p + a target, not p + a (target - p): with a = 1 it is the target exactly.
    return (1.0 - a) * pressure + a * target


def friction(free: State, before: State, scenario: Scenario, h: float) -> State:
    """Step 3 on the Euler step's result `free` (from `before`, over h)."""
    s, v = scenario, free.x2
    if s.viscous is not None:
        v = v - h * s.viscous * before.x2
    if s.friction is not None:
        slip = h * s.friction
        if s.smoothing == 0:
            v = jnp.where(jnp.abs(v) <= slip, 0.0, v - slip * jnp.sign(v))
        else:  # soft-thresholding: the stick, rounded over eps rad/s
            v = _smooth.relu(v - slip, s.smoothing) - _smooth.relu(-v - slip, s.smoothing)
    return State(free.x1, v)


def sample_step(state: State, command, valve: Valve | None, u_prev, k, scenario: Scenario):
    """The plant over one sample T when it is sub-stepped or the rig's effects are modelled.

    `command` is the valve's input, held over the sample. Without effects (`valve` None) it is the
    pressure, falling when `command < u_prev` (the previous sample's command) for the whole sample.
    Runs `scenario.substeps` Euler steps of h = T / substeps. Returns (state, valve).
    """
    s = scenario
    h = s.T / s.substeps
    if valve is None:

        def plain(_, x):
            return euler_step(x, command, k, s, command < u_prev, dt=h)

        return jax.lax.fori_loop(0, s.substeps, plain, state), None
    delay, target = valve_input(valve, command, s)

    def body(_, carry):
        x, p = carry
        p_new = lag(p, target, s, h)
        free = euler_step(x, p_new, k, s, p_new < p, dt=h)
        return friction(free, x, s, h), p_new

    state, pressure = jax.lax.fori_loop(0, s.substeps, body, (state, valve.pressure))
    return state, Valve(delay, pressure)
