"""The paper's optimiser: gradient descent with momentum (GDM) plus the random walk (Section III).

The GDM box of Section III, with beta = 0.9, step size epsilon = 1 and delta = 10e-5 (Section V):

    v <- beta v + (1 - beta) df/dK,   K(i+1) <- K(i) - epsilon v,   until |K(i+1) - K(i)| <= delta

df/dK is eq 22's central FDM (`grad="fdm"`, the paper) or autodiff (`grad="autodiff"`). "10e-5" is
read literally, 10 x 10^-5 = 1e-4, as eq 21's "10e10" is read as 1e11 (`INFEASIBLE_COST`).

With the random walk (RPP), the stuck test |K(i) - K(i+1)| < epsilon ends a descent: the K reached
is compared with the *anchor* (the best stuck point so far). Lower cost -> it becomes the anchor and
the walk schedule restarts; equal cost (a plateau, within `rtol`) -> the same, up to `max_sideways`
such moves per improvement, then a failure; higher -> back to the anchor, a failure. Then a walk
from the anchor (`_random_walk`, Table I) starts the next descent with the momentum reset. The run
stops when the walk schedule is exhausted (its halved steps are below epsilon) or after
`max_iter` iterations. The result is the lowest-cost K evaluated. One iteration = one gradient
evaluation (+ a walk when stuck). Without the random walk it is the GDM box alone, stopped by delta.

`gdm_minimize` works for any scalar cost of K (tests use a quadratic); `gdm_optimum` is the pure
per-start core on eq 21 (vmap- and jit-able, also over a traced scenario); `gdm_multistart` is
one jitted, vmapped call over all starts.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import _limits as limits
from .._cost import total_cost
from .._errors import InputError
from .._gradients import FDM_REL_STEP, fdm_step
from .._scenario import Scenario
from . import _random_walk as rw

GRADS = ("fdm", "autodiff")


class GdmConfig(NamedTuple):
    """Static settings of one GDM + random-walk run (hashable: a jit static argument)."""

    beta: float = 0.9  # momentum (Section V)
    epsilon: float = 1.0  # step size and stuck threshold, N/m per (rad per N/m) and N/m
    delta: float = 1e-4  # "10e-5", GDM stop without the random walk (N/m)
    max_iter: int = 3000
    grad: str = "fdm"  # "fdm" (eq 22) or "autodiff"
    random_walk: bool = True
    tries: int = 3  # walks per schedule stage before the next stage
    max_sideways: int = 1000  # equal-cost walks (plateau moves) allowed per improvement
    max_walk_length: int = 64  # longest walk, in (+-v1, +-v2) pairs
    refine: bool = True  # after the longest walks, halve Table I's steps down to epsilon
    rel_step: float = FDM_REL_STEP  # FDM step dK = rel_step * max(|K|, 1)
    rtol: float = 1e-9  # relative cost difference below which two costs are equal (plateaus)


DEFAULT_CONFIG = GdmConfig()


class GdmRun(NamedTuple):
    """One start's result (arrays; batched along a leading axis by vmap)."""

    k_start: jnp.ndarray
    k_opt: jnp.ndarray  # lowest-cost K evaluated (N/m)
    cost: jnp.ndarray  # its cost (rad)
    iterations: jnp.ndarray  # iterations used (int)
    walks: jnp.ndarray  # random walks made (int)
    k_history: jnp.ndarray  # (max_iter,) K at each iteration, NaN after the last
    cost_history: jnp.ndarray  # (max_iter,) cost at each iteration, NaN after the last


class GdmResult(NamedTuple):
    """`gdm_multistart`'s result: numpy arrays, one row per start (histories padded with NaN)."""

    k_start: np.ndarray
    k_opt: np.ndarray
    cost: np.ndarray
    iterations: np.ndarray
    walks: np.ndarray
    k_history: np.ndarray  # (n_starts, max_iter)
    cost_history: np.ndarray  # (n_starts, max_iter)


class _State(NamedTuple):
    k: jnp.ndarray
    v: jnp.ndarray
    anchor_k: jnp.ndarray
    anchor_cost: jnp.ndarray
    best_k: jnp.ndarray
    best_cost: jnp.ndarray
    stage: jnp.ndarray
    failures: jnp.ndarray  # failed walks in the current stage
    sideways: jnp.ndarray  # equal-cost walks since the last improvement
    walks: jnp.ndarray
    it: jnp.ndarray
    done: jnp.ndarray
    k_history: jnp.ndarray
    cost_history: jnp.ndarray


def _value_and_gradient(fun: Callable, k, config: GdmConfig):
    if config.grad == "autodiff":
        # Forward mode: one scalar K in, so jvp costs about one rollout; reverse mode
        # (value_and_grad) would store the whole scan for its backward pass.
        return jax.jvp(fun, (k,), (jnp.ones_like(k),))
    h = fdm_step(k, config.rel_step)
    # One batched rollout for the three points (eq 22's stencil and K itself).
    f = jax.vmap(fun)(jnp.stack([k, k + h / 2, k - h / 2]))
    return f[0], (f[1] - f[2]) / h


def _step(state: _State, fun: Callable, key, config: GdmConfig) -> _State:
    c = config
    f, g = _value_and_gradient(fun, state.k, c)
    finite = jnp.isfinite(f) & jnp.isfinite(g)
    f = jnp.where(jnp.isfinite(f), f, jnp.inf)
    better = f < state.best_cost
    best_k = jnp.where(better, state.k, state.best_k)
    best_cost = jnp.where(better, f, state.best_cost)
    k_history = state.k_history.at[state.it].set(state.k)
    cost_history = state.cost_history.at[state.it].set(f)
    # A gradient longer than Table I's v1 / epsilon is the slope of a piece narrower than any step
    # the method takes (chattering region, or a jump inside eq 22's stencil): clip it, so that one
    # GDM step never moves K further than the walk's own largest step would.
    g_max = rw.table_steps(state.k)[0] / c.epsilon
    g = jnp.clip(jnp.where(finite, g, 0.0), -g_max, g_max)
    v = c.beta * state.v + (1.0 - c.beta) * g
    k_gd = state.k - c.epsilon * v
    moved = jnp.abs(k_gd - state.k)
    it = state.it + 1
    out_of_budget = it >= c.max_iter
    if not c.random_walk:
        done = (moved <= c.delta) | ~finite | out_of_budget
        return _State(
            jnp.where(finite, k_gd, state.k), v, state.anchor_k, state.anchor_cost,
            best_k, best_cost, state.stage, state.failures, state.sideways, state.walks, it, done,
            k_history, cost_history,
        )  # fmt: skip

    stuck = (moved < c.epsilon) | ~finite
    a = state.anchor_cost
    tol = jnp.where(jnp.isfinite(a), c.rtol * jnp.abs(a), 0.0)
    improved = stuck & (f < a - tol)
    tie = stuck & ~improved & (f <= a + tol)
    accept = improved | tie
    anchor_k = jnp.where(accept, state.k, state.anchor_k)
    anchor_cost = jnp.where(accept, f, a)
    # A plateau move (equal cost) is an accepted move, like an improvement (the schedule restarts),
    # up to max_sideways of them per improvement; after that an equal cost counts as a failure.
    free = tie & (state.sideways < c.max_sideways)
    sideways = jnp.where(improved, 0, state.sideways + free.astype(state.sideways.dtype))
    restart = improved | free
    failed = stuck & ~restart
    failures = jnp.where(restart, 0, state.failures + failed.astype(state.failures.dtype))
    next_stage = failures >= c.tries
    stage = jnp.where(restart, 0, state.stage + next_stage.astype(state.stage.dtype))
    failures = jnp.where(next_stage, 0, failures)
    exhausted = rw.schedule_exhausted(stage, anchor_k, c.epsilon, c.max_walk_length, c.refine)
    pairs, scale = rw.stage_walk(stage, c.max_walk_length)
    # Signs keyed by the iteration, so a port can replay them (see `walk_signs_at`).
    signs = rw.walk_signs(jax.random.fold_in(key, state.it), c.max_walk_length)
    k_walk = rw.random_walk(anchor_k, signs, pairs, scale)
    walk = stuck & ~exhausted
    return _State(
        jnp.where(walk, k_walk, jnp.where(stuck, anchor_k, k_gd)),
        jnp.where(stuck, 0.0, v),
        anchor_k, anchor_cost, best_k, best_cost, stage, failures, sideways,
        state.walks + walk.astype(state.walks.dtype), it,
        (stuck & exhausted) | out_of_budget, k_history, cost_history,
    )  # fmt: skip


def gdm_minimize(fun: Callable, k_start, key, config: GdmConfig = DEFAULT_CONFIG) -> GdmRun:
    """Minimise the scalar cost `fun(k)` by GDM (+ random walk) from `k_start`; pure, vmap-able.

    `key` is a `jax.random` key for the walk's signs. See the module docstring for the algorithm.
    """
    if config.grad not in GRADS:
        raise ValueError(f"grad must be one of {GRADS}, got {config.grad!r}")
    k0 = jnp.asarray(k_start, jnp.result_type(k_start, float))
    nan = jnp.full((config.max_iter,), jnp.nan, k0.dtype)
    inf = jnp.asarray(jnp.inf, k0.dtype)
    zero = jnp.asarray(0, jnp.int32)
    state = _State(
        k0, jnp.zeros_like(k0), k0, inf, k0, inf, zero, zero, zero, zero, zero,
        jnp.asarray(False), nan, nan,
    )  # fmt: skip
    state = jax.lax.while_loop(lambda s: ~s.done, lambda s: _step(s, fun, key, config), state)
    return GdmRun(
        k0, state.best_k, state.best_cost, state.it, state.walks,
        state.k_history, state.cost_history,
    )  # fmt: skip


#: The walk read literally: only the paper's one (+-v1, +-v2) walk, only strict improvements
#: accepted, stop after `tries` walks in a row that fail. Kept to show where it stalls.
LITERAL_WALK = {"max_walk_length": 1, "max_sideways": 0, "refine": False, "tries": 10}


def _config(grad, max_iter, random_walk, options) -> GdmConfig:
    unknown = sorted(set(options) - set(GdmConfig._fields))
    if unknown:
        raise TypeError(f"unknown GDM option(s): {', '.join(unknown)}")
    return GdmConfig(grad=grad, max_iter=int(max_iter), random_walk=bool(random_walk), **options)


def gdm_optimum(
    scenario: Scenario,
    k_start,
    key,
    *,
    grad: str = "fdm",
    max_iter: int = 3000,
    random_walk: bool = True,
    **options,
) -> GdmRun:
    """The paper's GDM + random walk on eq 21 from one start; pure (no host conversion).

    vmap it over starts and keys, or over scenarios (e.g. perturbed Table VI coefficients); jit
    it with the options static. `options` are further `GdmConfig` fields.
    """
    config = _config(grad, max_iter, random_walk, options)
    return gdm_minimize(lambda k: total_cost(k, scenario), k_start, key, config)


def start_keys(seed: int, n: int):
    """Per-start PRNG keys: start i gets fold_in(PRNGKey(seed), i)."""
    base = jax.random.PRNGKey(seed)
    return jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.arange(n))


def walk_signs_at(key, iteration: int, max_walk_length: int = DEFAULT_CONFIG.max_walk_length):
    """The walk signs a start keyed by `key` draws when stuck at `iteration` (for ports/tests)."""
    return rw.walk_signs(jax.random.fold_in(key, iteration), max_walk_length)


@functools.partial(jax.jit, static_argnames="config")
def _multistart(scenario: Scenario, starts, keys, config: GdmConfig) -> GdmRun:
    def one(k0, key):
        return gdm_minimize(lambda k: total_cost(k, scenario), k0, key, config)

    return jax.vmap(one)(starts, keys)


def gdm_multistart(
    scenario: Scenario,
    starts,
    *,
    grad: str = "fdm",
    seed: int = 0,
    max_iter: int = 3000,
    random_walk: bool = True,
    **options,
) -> GdmResult:
    """GDM + random walk from every K in `starts` (N/m), in one jitted call vmapped over starts.

    Start i uses the key fold_in(PRNGKey(seed), i). Returns a `GdmResult` of numpy arrays.
    """
    starts = jnp.atleast_1d(jnp.asarray(starts, float))
    if starts.ndim != 1 or starts.size == 0:
        raise InputError("starts must be a non-empty 1-D sequence of spring constants")
    seed = limits.check_seed(seed)
    max_iter = limits.check_count(max_iter, "max_iter")
    limits.check(limits.gdm_work(starts.size, max_iter, scenario.n_steps))
    config = _config(grad, max_iter, random_walk, options)
    run = _multistart(scenario, starts, start_keys(seed, starts.size), config)
    return GdmResult(*(np.asarray(x) for x in (
        run.k_start, run.k_opt, run.cost, run.iterations, run.walks,
        run.k_history, run.cost_history,
    )))  # fmt: skip
