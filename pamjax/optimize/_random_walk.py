"""The random walk (RPP) of Section III, Table I, and the schedule that varies it after failures.

A *random step* adds +-v1 and then +-v2 to K, with v1, v2 read from Table I at the location of K
and the signs drawn at random; a *walk* is the paper's "2 random steps" (the +-v1 one and the +-v2
one). What the paper leaves open is what happens when a walk fails to lead to a lower cost. The
reading pinned here (documented in docs/optimisers.md) is a variable-neighbourhood schedule:

- stage 0 is the paper's walk: one +-v1, +-v2 pair;
- stages 1 ... n_long-1 chain 2, 4, ..., `max_walk_length` such pairs (each pair re-reads Table I
  at the K it has reached), so the walk can leave a basin wider than one Table I step, as the
  randomised potential planner lengthens its walks when it keeps falling back into one minimum;
- later stages make one pair with Table I's steps halved, quartered, ... : the local refinement
  that fixed steps cannot give (from an anchor, fixed steps only reach a lattice of multiples of
  v2); the schedule ends when the halved v1 is below the stuck threshold epsilon, the resolution
  the paper asks of K.

Every stage is tried `tries` times (fresh signs each time) before the next one; an improvement
(or an allowed plateau move) returns the schedule to stage 0. All functions act on one start;
signs come from a PRNG key.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._paper_values import TABLE_I


def table_steps(k):
    """(v1, v2) of Table I for the location of `k` (N/m); scalar in, two scalars out.

    Table I's intervals are (low, high] (`pamjax._paper_values.TABLE_I`); its lowest one,
    0 < K <= 10, also serves K <= 0 (infeasible, eq 21), where the walk can land.
    """
    *upper, (_lowest, v1, v2) = TABLE_I
    v1, v2 = jnp.asarray(v1), jnp.asarray(v2)
    # From the smallest interval up, so the last match that holds is the right one.
    for (low, _high), a, b in reversed(upper):
        above = k > low
        v1 = jnp.where(above, a, v1)
        v2 = jnp.where(above, b, v2)
    return v1, v2


def walk_signs(key, max_walk_length: int):
    """The random signs of one walk: shape (max_walk_length, 2), entries +-1.0."""
    return jnp.where(jax.random.bernoulli(key, 0.5, (max_walk_length, 2)), 1.0, -1.0)


def walk_signs_at(key, iteration, max_walk_length: int):
    """The walk signs a start keyed by `key` draws when stuck at `iteration`: one key per
    iteration, folded in, so any iteration's draw can be made on its own (the lookahead, ports)."""
    return walk_signs(jax.random.fold_in(key, iteration), max_walk_length)


def n_stages_long(max_walk_length: int) -> int:
    """Number of lengthening stages: walks of 1, 2, 4, ..., max_walk_length pairs."""
    n = 1
    while 2 ** (n - 1) < max_walk_length:
        n += 1
    return n


def stage_walk(stage, max_walk_length: int):
    """(number of pairs, step scale) of the walk at schedule `stage` (see the module docstring)."""
    n_long = n_stages_long(max_walk_length)
    lengthening = stage < n_long
    pairs = jnp.where(lengthening, 2 ** jnp.minimum(stage, n_long - 1), 1)
    scale = jnp.where(lengthening, 1.0, 0.5 ** (stage - n_long + 1))
    return jnp.minimum(pairs, max_walk_length), scale


def schedule_exhausted(stage, anchor_k, epsilon, max_walk_length: int, refine: bool = True):
    """True once the walk's halved v1 at the anchor is below epsilon (the stuck threshold); without
    `refine`, as soon as the lengthening stages are used up (no halved steps at all)."""
    if not refine:
        return stage >= n_stages_long(max_walk_length)
    _pairs, scale = stage_walk(stage, max_walk_length)
    v1, _v2 = table_steps(anchor_k)
    return (stage >= n_stages_long(max_walk_length)) & (v1 * scale < epsilon)


def random_walk(k, signs, pairs, scale):
    """Walk from `k`: `pairs` times K += s1 v1(K) scale, then K += s2 v2(K) scale (Table I).

    `signs` has shape (max_walk_length, 2); rows past `pairs` are ignored (and not looped over:
    most walks are one pair long).
    """

    def body(carry):
        j, k = carry
        v1, v2 = table_steps(k)
        return j + 1, k + scale * (signs[j, 0] * v1 + signs[j, 1] * v2)

    pairs = jnp.minimum(pairs, signs.shape[0])
    return jax.lax.while_loop(lambda carry: carry[0] < pairs, body, (jnp.zeros_like(pairs), k))[1]
