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
from where it is. Every applied update is the one the sequential run would make, with the cost,
gradient and signs of the same K, so the run is the same whatever `lookahead` is; only the number
of sequential rollouts changes. With eq 22's FDM the results are the same bit for bit
(tests/test_gdm_lookahead.py). Forward-mode gradients are computed in the same kernels as the
cost, and XLA may contract their multiply-adds differently in a program of another batch size:
the costs can then differ in the last bits (1e-15 relative), far inside the `rtol` that decides
ties, so the path (every K, decision and draw) stays the same.

Histories are written per step (one `lookahead`-long row per start, at the step's index: a
dynamic-update-slice, not a scatter, so XLA:CPU can compile the whole loop as one function) and
put in iteration order at the end; with `lookahead=1`, step i is iteration i of every start.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from . import _random_walk as rw


def _signs(keys, it, n: int, length: int):
    """Walk signs of iterations it ... it + n - 1 of every start: shape (starts, n, length, 2)."""
    draw = jax.vmap(lambda key, i: rw.walk_signs_at(key, i, length))
    if n == 1:
        return draw(keys, it)[:, None]
    its = it[:, None] + jnp.arange(n, dtype=it.dtype)
    return jax.vmap(draw, in_axes=(None, 1), out_axes=1)(keys, its)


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


def _recorded(active, k, f):
    """(K, cost) of an iteration as the histories keep them: NaN where the start is done."""
    return jnp.where(active, k, jnp.nan), jnp.where(
        active, jnp.where(jnp.isfinite(f), f, jnp.inf), jnp.nan
    )


def _apply(state, f, g, signs, fail, success, update, n: int):
    """Apply the iterations of one step in order while each start stays on a chain; returns the
    new state and the (starts, n) records of K and cost (NaN past the iterations applied)."""
    rows = jnp.arange(state.k.shape[0])

    def one(j, carry):
        state, active, on_fail, rec_k, rec_c = carry
        col = jnp.where(j == 0, 0, jnp.where(on_fail, j, n - 1 + j))
        f_j, g_j = f[rows, col], g[rows, col]
        k_j, c_j = _recorded(active, state.k, f_j)
        rec_k, rec_c = rec_k.at[:, j].set(k_j), rec_c.at[:, j].set(c_j)
        new = jax.vmap(update)(state, f_j, g_j, signs[:, j])
        state = _where(active, new, state)
        # The next point must be the next one of the chain the run is on, exactly.
        nxt = jnp.minimum(j, n - 2)
        on_fail = new.k == fail[:, nxt]
        on_chain = (on_fail | (new.k == success[:, nxt])) & (j + 1 < n)
        return state, active & ~new.done & on_chain, on_fail, rec_k, rec_c

    blank = jnp.full((*f.shape[:1], n), jnp.nan, f.dtype)
    carry = (state, ~state.done, jnp.ones(rows.shape, bool), blank, blank)
    state, _, _, rec_k, rec_c = jax.lax.fori_loop(0, n, one, carry)
    return state, rec_k, rec_c


def drive(state, evaluate: Callable, update: Callable, keys, config):
    """Run every start of the batched `state` to the end; returns (state, k_history, cost_history).

    `evaluate(ks)` returns the cost and gradient at every K of the 1-D `ks`; `update(state, f, g,
    signs)` is one iteration of one start (`_gdm.update`).
    """
    n = config.lookahead if config.random_walk else 1
    n_starts, steps = keys.shape[0], config.max_iter  # at least one iteration per step
    length = config.max_walk_length
    # History rows: (starts, max_iter) with one iteration per step, else (steps, starts, n).
    shape = (n_starts, steps) if n == 1 else (steps, n_starts, n)
    nan = jnp.full(shape, jnp.nan, state.k.dtype)

    def body(carry):
        step, state, hist_k, hist_c, base = carry
        if config.random_walk:
            signs = _signs(keys, state.it, n, length)
        else:  # no walks, no signs
            signs = jnp.zeros((n_starts, n, length, 2), state.k.dtype)
        if n == 1:  # one iteration per step: no chains, every running start moves on by one
            f, g = evaluate(state.k)
            rec_k, rec_c = _recorded(~state.done, state.k, f)
            state = _where(state.done, state, jax.vmap(update)(state, f, g, signs[:, 0]))
            hist_k, hist_c = hist_k.at[:, step].set(rec_k), hist_c.at[:, step].set(rec_c)
        else:
            base = base.at[step].set(state.it)
            fail, success = jax.vmap(lambda s, sg: _chains(s, sg[:-1], config))(state, signs)
            points = jnp.concatenate([state.k[:, None], fail, success], axis=1)
            f, g = (x.reshape(points.shape) for x in evaluate(points.reshape(-1)))
            state, rec_k, rec_c = _apply(state, f, g, signs, fail, success, update, n)
            hist_k, hist_c = hist_k.at[step].set(rec_k), hist_c.at[step].set(rec_c)
        return step + 1, state, hist_k, hist_c, base

    def running(carry):
        return (carry[0] < steps) & ~jnp.all(carry[1].done)

    # Each step's first iteration per start, for putting the records in order (lookahead > 1).
    base = jnp.full((steps if n > 1 else 0, n_starts), steps, state.it.dtype)
    init = (jnp.zeros((), state.it.dtype), state, nan, nan, base)
    _, state, hist_k, hist_c, base = jax.lax.while_loop(running, body, init)
    if n == 1:  # step i is iteration i of every start (NaN once it is done)
        return state, hist_k, hist_c
    return state, _in_order(hist_k, base), _in_order(hist_c, base)


def _in_order(blocks, base):
    """(steps, starts, n) records, each step's first iteration `base` -> (starts, max_iter)."""
    steps, _n_starts, n = blocks.shape
    iterations = jnp.arange(steps, dtype=base.dtype)

    def one(blocks_s, base_s):
        step = jnp.searchsorted(base_s, iterations, side="right") - 1
        j = iterations - base_s[step]
        return jnp.where(j < n, blocks_s[step, jnp.minimum(j, n - 1)], jnp.nan)

    return jax.vmap(one, in_axes=(1, 1))(blocks, base)
