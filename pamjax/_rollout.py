"""The closed-loop step response as one `jax.lax.scan`.

Two paths share one step function:

- `cost_rollout` accumulates eq 20 in the scan carry and returns only the sum: no trajectory is
  stacked, so memory does not grow with the horizon. This is the hot loop of every optimiser,
  sweep and sensitivity table.
- `rollout` stacks the samples (time, angle, velocity, pressure, flags) for plots and metrics.

Sample i is the state x(i) at t = i T, i = 0 ... n_steps; pressure[i] is the controller's output at
x(i), applied over [t_i, t_i+1) (the last one would be applied next).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import _smooth
from ._controller import Control, smc
from ._plant import State, euler_step
from ._scenario import Scenario


class Trajectory(NamedTuple):
    """A sampled closed-loop step response; every field has shape (n_steps + 1,)."""

    t: jnp.ndarray  # s
    angle: jnp.ndarray  # rad
    velocity: jnp.ndarray  # rad/s
    pressure: jnp.ndarray  # applied u, scenario pressure unit (kPa in the paper preset)
    saturated: jnp.ndarray  # bool: eq 14 asked for u outside [0, u_max]
    singular: jnp.ndarray  # bool: |g(x)| < g_min, the controller saturated instead of dividing


class _Carry(NamedTuple):
    state: State
    u_prev: jnp.ndarray
    cost: jnp.ndarray


def _initial(scenario: Scenario, k) -> _Carry:
    dtype = jnp.result_type(k, scenario.x1_0, float)
    x1 = jnp.asarray(scenario.x1_0, dtype)
    zero = jnp.zeros_like(x1)
    return _Carry(State(x1, jnp.asarray(scenario.x2_0, dtype)), zero, zero)


def _advance(carry: _Carry, k, scenario: Scenario) -> tuple[_Carry, Control]:
    """Add eq 20 at x(i), apply eq 14 and step the plant to x(i+1)."""
    s = scenario
    error = _smooth.step_error(carry.state.x1, s.xd, s.alpha, s.smoothing)
    control = smc(carry.state, k, s)
    deflating = control.u < carry.u_prev
    state = euler_step(carry.state, control.u, k, s, deflating)
    return _Carry(state, control.u, carry.cost + error), control


def cost_rollout(k, scenario: Scenario):
    """Eq 21's sum over i = 0 ... n_steps of eq 20 for spring constant `k` (> 0), as a scalar.

    Cost-only: the carry holds the state, the last pressure and the running sum.
    """

    def body(carry, _):
        carry, _control = _advance(carry, k, scenario)
        return carry, None

    carry, _ = jax.lax.scan(body, _initial(scenario, k), length=scenario.n_steps)
    s = scenario
    return carry.cost + _smooth.step_error(carry.state.x1, s.xd, s.alpha, s.smoothing)


def rollout(k, scenario: Scenario) -> Trajectory:
    """The full step response for spring constant `k`, every sample stacked (see `Trajectory`)."""
    s = scenario

    def body(carry, _):
        new, control = _advance(carry, k, s)
        return new, (carry.state, control)

    carry, (states, controls) = jax.lax.scan(body, _initial(s, k), length=s.n_steps)
    last = smc(carry.state, k, s)
    angle = jnp.append(states.x1, carry.state.x1)
    velocity = jnp.append(states.x2, carry.state.x2)
    u = jnp.append(controls.u, last.u)
    u_raw = jnp.append(controls.u_raw, last.u_raw)
    singular = jnp.append(controls.singular, last.singular)
    t = jnp.arange(s.n_steps + 1, dtype=angle.dtype) * s.T
    saturated = (u_raw < 0) | (u_raw > s.u_max)
    return Trajectory(t, angle, velocity, u, saturated, singular)
