"""Exact and smoothed versions of the three non-smooth pieces of the model.

With `eps == 0` these are the paper's functions; with `eps > 0` they are smooth approximations whose
gradients exist everywhere (used by optax optimisers and the implicit-function sensitivity). The
smoothed versions converge to the exact ones as eps -> 0.
"""

import jax.numpy as jnp
from jax import nn


def sign(x, eps: float):
    """sgn(x) (eq 14); tanh(x / eps) when smoothed."""
    if eps == 0:
        return jnp.sign(x)
    return jnp.tanh(x / eps)


def relu(x, eps: float, scale=1.0):
    """max(x, 0); softplus-rounded, of width eps * scale (`scale` may be traced), when smoothed."""
    if eps == 0:
        return jnp.maximum(x, 0.0)
    return _soft_relu(x, eps * scale)


def _soft_relu(x, width):
    return width * nn.softplus(x / width)


def clip(u, upper, eps: float):
    """Clip u to [0, upper] (the valve); softplus-rounded, of width eps * upper, when smoothed."""
    if eps == 0:
        return jnp.clip(u, 0.0, upper)
    width = eps * upper  # traced when u_max is: no Python branching on it
    return upper - _soft_relu(upper - _soft_relu(u, width), width)


def step_error(x, xd, alpha, eps: float):
    """Eq 20: xd - x below the target, alpha (x - xd) above it.

    Written as d + (1 + alpha) max(-d, 0) with d = xd - x, so smoothing only rounds the corner.
    """
    d = xd - x
    return d + (1.0 + alpha) * relu(-d, eps)
