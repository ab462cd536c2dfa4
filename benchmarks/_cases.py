"""What several benchmark sections share: Table III's starts, the blocked cost path's block, the
K grid of every batch, and the Python port's replay of pamjax's random walk.

pamjax is imported inside `replayed_signs` only: the cold-start child (`_cold`) imports this
module and must import pamjax itself, inside the timing.
"""

from __future__ import annotations

import numpy as np

#: Table III's initial spring constants (N/m).
STARTS = (10.0, 100.0, 2000.0, 5000.0, 10000.0)
#: Rollouts per block of pamjax's blocked cost path (`lax.map(batch_size=...)`).
BLOCK = 4096


def spring_constants(n: int, dtype=np.float64) -> np.ndarray:
    """`n` log-spaced K over the paper's range 10 ... 10000 N/m (the grid every sweep uses)."""
    return np.geomspace(10.0, 10000.0, n).astype(dtype)


def replayed_signs(seed: int, n_starts: int, max_iter: int = 3000):
    """A `sign_source` for the Python port that replays pamjax's PRNG walk draws.

    Every start's draws for every iteration are made up front (through JAX, untimed) and kept as
    plain lists, so the port does the same iterations as pamjax without paying for JAX calls.
    """
    import jax
    import jax.numpy as jnp

    import pamjax.optimize

    keys = pamjax.optimize.start_keys(seed, n_starts)
    length = pamjax.optimize.GdmConfig().max_walk_length
    its = jnp.arange(max_iter)
    draws = jax.jit(
        jax.vmap(jax.vmap(pamjax.optimize.walk_signs_at, (None, 0, None)), (0, None, None)),
        static_argnums=2,
    )(keys, its, length)
    table = np.asarray(draws).tolist()
    return lambda i, it: table[i][it]
