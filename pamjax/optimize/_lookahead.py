"""Speculative driving of the GDM + random walk: several iterations per batched rollout.

A run's iterations are sequential: the point iteration i + 1 evaluates depends on the cost at
iteration i. But once a run is stuck (the GDM step is shorter than epsilon, which on eq 21's
landscape is nearly every iteration) the next point is one of two walks whose signs are already
known (they are drawn from the start's key and the iteration number):

- if iteration i fails (no lower or equal cost), iteration i + 1 walks from the same anchor, at the
  schedule stage that failure leads to; after j failures in a row, the j-th such walk;
- if it succeeds (the point becomes the anchor, the schedule restarts), iteration i + 1 makes the
  stage-0 walk from that point; after j successes in a row, the j-th such walk.

`drive` evaluates the current point and the next `lookahead - 1` points of both chains in one
batched call (`evaluate`), then applies `update` to them in order for as long as the K the run
really moves to is the chain's next point (compared exactly). A run that leaves both chains (a
GDM step, a non-free tie, a mix of failures and successes) stops there and starts the next step
from where it is. Every applied update is the one the sequential run would make, with the same
cost, gradient and signs, so the results are the same bit for bit, whatever `lookahead` is; only
the number of sequential rollouts changes (the run's iterations / how many are applied per step).

Histories are written per start as one `lookahead`-long slice at the start's iteration count
(entries past the iterations really made are NaN and are overwritten by the next step), a loop of
dynamic-update-slices rather than a scatter.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from . import _random_walk as rw


def _signs(keys, it, n: int, length: int):
    """Walk signs of iterations it ... it + n - 1 of every start: shape (starts, n, length, 2)."""

    def one(key, i):
        return jax.vmap(lambda j: rw.walk_signs(jax.random.fold_in(key, i + j), length))(
            jnp.arange(n, dtype=i.dtype)
        )

    return jax.vmap(one)(keys, it)


def _chains(state, signs, config):
    """The points of the next iterations if every walk fails / succeeds; one start.

    `signs` are the walks' signs for the iterations it ... (one row per chain step). Returns the
    two chains, each of shape (len(signs),).
    """
    length = config.max_walk_length
    restart_pairs, restart_scale = rw.stage_walk(0, length)

    def step(carry, signs_j):
        stage, failures, k_success = carry
        failures = failures + 1
        next_stage = failures >= config.tries
        stage = stage + next_stage
        failures = jnp.where(next_stage, 0, failures)
        exhausted = rw.schedule_exhausted(
            stage, state.anchor_k, config.epsilon, length, config.refine
        )
        pairs, scale = rw.stage_walk(stage, length)
        k_fail = rw.random_walk(state.anchor_k, signs_j, jnp.where(exhausted, 0, pairs), scale)
        k_success = rw.random_walk(k_success, signs_j, restart_pairs, restart_scale)
        return (stage, failures, k_success), (k_fail, k_success)

    _, (fail, success) = jax.lax.scan(step, (state.stage, state.failures, state.k), signs)
    return fail, success


def _where(mask, new, old):
    return jax.tree.map(lambda a, b: jnp.where(mask, a, b), new, old)


def drive(state, evaluate: Callable, update: Callable, keys, config):
    """Run every start of the batched `state` to the end; returns (state, k_history, cost_history).

    `evaluate(ks)` returns the cost and gradient at every K of the 1-D `ks`; `update(state, f, g,
    signs)` is one iteration of one start (`_gdm.update`).
    """
    n = config.lookahead if config.random_walk else 1
    n_starts = keys.shape[0]
    length = config.max_walk_length
    dtype = state.k.dtype
    # n columns of slack, so that a slice written near max_iter is never clamped (shifted) back.
    nan = jnp.full((n_starts, config.max_iter + n), jnp.nan, dtype)

    def record(history, rows, it):
        def one(s, history):
            return jax.lax.dynamic_update_slice(history, rows[s][None], (s, it[s].astype(s.dtype)))

        return jax.lax.fori_loop(0, n_starts, one, history)

    def body(carry):
        state, hist_k, hist_c = carry
        if config.random_walk:
            signs = _signs(keys, state.it, n, length)
        else:  # no walks, no signs
            signs = jnp.zeros((n_starts, n, length, 2), dtype)
        points = state.k[:, None]
        if n > 1:
            fail, success = jax.vmap(lambda s, sg: _chains(s, sg[:-1], config))(state, signs)
            points = jnp.concatenate([points, fail, success], axis=1)
        f, g = evaluate(points.reshape(-1))
        f, g = f.reshape(points.shape), g.reshape(points.shape)
        rows = jnp.arange(n_starts)

        def apply(j, carry):
            state, active, on_fail, rec_k, rec_c = carry
            col = jnp.where(j == 0, 0, jnp.where(on_fail, j, n - 1 + j))
            f_j, g_j = f[rows, col], g[rows, col]
            rec_k = rec_k.at[:, j].set(jnp.where(active, state.k, jnp.nan))
            f_rec = jnp.where(jnp.isfinite(f_j), f_j, jnp.inf)
            rec_c = rec_c.at[:, j].set(jnp.where(active, f_rec, jnp.nan))
            new = jax.vmap(update)(state, f_j, g_j, signs[:, j])
            state = _where(active, new, state)
            if n == 1:
                return state, active, on_fail, rec_k, rec_c
            # The next point must be the next one of the chain the run is on, exactly.
            nxt = jnp.minimum(j, n - 2)
            on_fail = new.k == fail[:, nxt]
            on_chain = (on_fail | (new.k == success[:, nxt])) & (j + 1 < n)
            return state, active & ~new.done & on_chain, on_fail, rec_k, rec_c

        blank = jnp.full((n_starts, n), jnp.nan, dtype)
        it = state.it
        carry = (state, ~state.done, jnp.ones(n_starts, bool), blank, blank)
        state, _, _, rec_k, rec_c = jax.lax.fori_loop(0, n, apply, carry)
        hist_k = record(hist_k, rec_k, it)
        hist_c = record(hist_c, rec_c, it)
        return state, hist_k, hist_c

    state, hist_k, hist_c = jax.lax.while_loop(
        lambda carry: ~jnp.all(carry[0].done), body, (state, nan, nan)
    )
    return state, hist_k[:, : config.max_iter], hist_c[:, : config.max_iter]
