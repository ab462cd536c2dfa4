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

The iteration itself is an optax-style pair: `init(k_start)` and `update(state, f, g, signs)`.
How it is driven for speed (`_lookahead`): each step evaluates, in one batched rollout, the point
the run is at and the points the next `lookahead - 1` iterations would evaluate if every walk
failed, or if every walk succeeded; the updates are then applied in order for as long as the run
really took that path. The run is the one a single evaluation per iteration makes (bit for bit
with FDM gradients; see `_lookahead`).

`gdm_minimize` works for any scalar cost of K (tests use a quadratic); `gdm_optimum` is the pure
per-start core on eq 21 (vmap- and jit-able, also over a traced scenario); `gdm_multistart` is
one jitted call over all starts.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import _limits as limits
from .._errors import InputError
from ..model._cost import total_cost
from ..model._gradients import FDM_REL_STEP, fdm_step
from ..model._scenario import Scenario
from . import _lookahead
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
    lookahead: int = 1  # iterations evaluated per batched rollout (speed only, see the module)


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


class GdmState(NamedTuple):
    """Where one start's run is: the point to evaluate next and the walk schedule's bookkeeping."""

    k: jnp.ndarray  # the K the next iteration evaluates
    v: jnp.ndarray  # momentum
    anchor_k: jnp.ndarray  # best stuck point so far, where walks start
    anchor_cost: jnp.ndarray
    best_k: jnp.ndarray  # lowest-cost K evaluated
    best_cost: jnp.ndarray
    stage: jnp.ndarray  # walk schedule stage (`_random_walk.stage_walk`)
    failures: jnp.ndarray  # failed walks in the current stage
    sideways: jnp.ndarray  # equal-cost walks since the last improvement
    walks: jnp.ndarray
    it: jnp.ndarray  # iterations done
    done: jnp.ndarray


def init(k_start) -> GdmState:
    """The state of a run about to evaluate `k_start` (N/m)."""
    k0 = jnp.asarray(k_start, jnp.result_type(k_start, float))
    inf = jnp.full_like(k0, jnp.inf)
    zero = jnp.zeros(k0.shape, jnp.int32)
    return GdmState(
        k=k0,
        v=jnp.zeros_like(k0),
        anchor_k=k0,
        anchor_cost=inf,
        best_k=k0,
        best_cost=inf,
        stage=zero,
        failures=zero,
        sideways=zero,
        walks=zero,
        it=zero,
        done=jnp.zeros(k0.shape, bool),
    )


def update(state: GdmState, f, g, signs, config: GdmConfig = DEFAULT_CONFIG) -> GdmState:
    """One iteration, given the cost `f` and gradient `g` at `state.k` and the walk's `signs`
    (`_random_walk.walk_signs` of this iteration's key); one start, scalars."""
    c = config
    finite = jnp.isfinite(f) & jnp.isfinite(g)
    f = jnp.where(jnp.isfinite(f), f, jnp.inf)
    better = f < state.best_cost
    # A gradient longer than Table I's v1 / epsilon is the slope of a piece narrower than any step
    # the method takes (chattering region, or a jump inside eq 22's stencil): clip it, so that one
    # GDM step never moves K further than the walk's own largest step would.
    g_max = rw.table_steps(state.k)[0] / c.epsilon
    g = jnp.clip(jnp.where(finite, g, 0.0), -g_max, g_max)
    v = c.beta * state.v + (1.0 - c.beta) * g
    k_gd = state.k - c.epsilon * v
    moved = jnp.abs(k_gd - state.k)
    state = state._replace(
        v=v,
        best_k=jnp.where(better, state.k, state.best_k),
        best_cost=jnp.where(better, f, state.best_cost),
        it=state.it + 1,
    )
    out_of_budget = state.it >= c.max_iter
    if not c.random_walk:
        done = (moved <= c.delta) | ~finite | out_of_budget
        return state._replace(k=jnp.where(finite, k_gd, state.k), done=done)

    stuck = (moved < c.epsilon) | ~finite
    a = state.anchor_cost
    tol = jnp.where(jnp.isfinite(a), c.rtol * jnp.abs(a), 0.0)
    improved = stuck & (f < a - tol)
    tie = stuck & ~improved & (f <= a + tol)
    accept = improved | tie
    anchor_k = jnp.where(accept, state.k, state.anchor_k)
    # A plateau move (equal cost) is an accepted move, like an improvement (the schedule restarts),
    # up to max_sideways of them per improvement; after that an equal cost counts as a failure.
    free = tie & (state.sideways < c.max_sideways)
    restart = improved | free
    failures = jnp.where(restart, 0, state.failures + (stuck & ~restart))
    next_stage = failures >= c.tries
    stage = jnp.where(restart, 0, state.stage + next_stage)
    exhausted = rw.schedule_exhausted(stage, anchor_k, c.epsilon, c.max_walk_length, c.refine)
    pairs, scale = rw.stage_walk(stage, c.max_walk_length)
    walk = stuck & ~exhausted
    k_walk = rw.random_walk(anchor_k, signs, jnp.where(walk, pairs, 0), scale)
    return state._replace(
        k=jnp.where(walk, k_walk, jnp.where(stuck, anchor_k, k_gd)),
        v=jnp.where(stuck, 0.0, v),
        anchor_k=anchor_k,
        anchor_cost=jnp.where(accept, f, a),
        stage=stage,
        failures=jnp.where(next_stage, 0, failures),
        sideways=jnp.where(improved, 0, state.sideways + free),
        walks=state.walks + walk,
        done=(stuck & exhausted) | out_of_budget,
    )


def value_and_gradient(fun: Callable, ks, config: GdmConfig):
    """The cost and its gradient (eq 22 or forward-mode autodiff) at every K of `ks`, batched."""
    batched = jax.vmap(fun)
    if config.grad == "autodiff":
        # Forward mode: one scalar K in, so jvp costs about one rollout; reverse mode
        # (value_and_grad) would store the whole scan for its backward pass.
        return jax.jvp(batched, (ks,), (jnp.ones_like(ks),))
    h = fdm_step(ks, config.rel_step)
    # One batched rollout for the three points (K itself and eq 22's stencil).
    f = batched(jnp.concatenate([ks, ks + h / 2, ks - h / 2])).reshape(3, -1)
    return f[0], (f[1] - f[2]) / h


def _run(fun: Callable, k_starts, keys, config: GdmConfig) -> GdmRun:
    """GDM (+ walk) from every K of the 1-D `k_starts` at once; `fun` is the scalar cost."""
    if config.grad not in GRADS:
        raise InputError(f"grad must be one of {GRADS}, got {config.grad!r}")
    lookahead = config.lookahead
    if isinstance(lookahead, bool) or not isinstance(lookahead, int) or lookahead < 1:
        raise InputError(f"lookahead must be an integer >= 1, got {config.lookahead!r}")
    state, hist_k, hist_c = _lookahead.drive(
        jax.vmap(init)(k_starts),
        lambda ks: value_and_gradient(fun, ks, config),
        functools.partial(update, config=config),
        keys,
        config,
    )
    return GdmRun(k_starts, state.best_k, state.best_cost, state.it, state.walks, hist_k, hist_c)


def gdm_minimize(fun: Callable, k_start, key, config: GdmConfig = DEFAULT_CONFIG) -> GdmRun:
    """Minimise the scalar cost `fun(k)` by GDM (+ random walk) from `k_start`; pure, vmap-able.

    `key` is a `jax.random` key for the walk's signs. See the module docstring for the algorithm.
    """
    k0 = jnp.asarray(k_start, jnp.result_type(k_start, float))
    run = _run(fun, k0[None], jnp.asarray(key)[None], config)
    return jax.tree.map(lambda x: x[0], run)


#: The walk read literally: only the paper's one (+-v1, +-v2) walk, only strict improvements
#: accepted, stop after `tries` walks in a row that fail. Kept to show where it stalls.
LITERAL_WALK = {"max_walk_length": 1, "max_sideways": 0, "refine": False, "tries": 10}


def _config(grad, max_iter, random_walk, options) -> GdmConfig:
    unknown = sorted(set(options) - set(GdmConfig._fields))
    if unknown:
        raise InputError(f"unknown GDM option(s): {', '.join(unknown)}")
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
    return rw.walk_signs_at(key, iteration, max_walk_length)


@functools.partial(jax.jit, static_argnames="config")
def _multistart(scenario: Scenario, starts, seed, config: GdmConfig) -> GdmRun:
    # The keys are made inside the one compiled program: no small programs around it to
    # trace, compile (or load from the CLI's compile cache) on every call.
    keys = start_keys(seed, starts.shape[0])
    return _run(lambda k: total_cost(k, scenario), starts, keys, config)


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
    """GDM + random walk from every K in `starts` (N/m), in one jitted call over all starts.

    Start i uses the key fold_in(PRNGKey(seed), i). Returns a `GdmResult` of numpy arrays.
    """
    starts = np.atleast_1d(np.asarray(starts, float))
    if starts.ndim != 1 or starts.size == 0:
        raise InputError("starts must be a non-empty 1-D sequence of spring constants")
    seed = limits.check_seed(seed)
    max_iter = limits.check_count(max_iter, "max_iter")
    limits.check(limits.gdm_work(starts.size, max_iter, scenario.n_steps))
    config = _config(grad, max_iter, random_walk, options)
    run = _multistart(scenario, starts, np.int64(seed), config)
    return GdmResult(*(np.asarray(x) for x in run))
