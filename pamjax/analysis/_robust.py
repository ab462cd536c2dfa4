"""Robust spring design: the K that minimises the expected cost (or a quantile) over tolerances.

The nominal optimum K* minimises eq 21 for the nominal muscle. A muscle off the shelf differs from
its data sheet, so `robust_optimum` instead minimises, over K,

    J(K) = E_theta[f(K, theta)]        or        J(K) = Q_q[f(K, theta)]  (the q-quantile),

with theta drawn from a tolerance spec (`analysis._distributions`, the same samples as `sweep` for
the same seed). J is estimated on the same `samples` draws for every K (common random numbers, so
differences between Ks are not blurred by sampling noise), first on a log grid over the design
range, then on a linear grid between the best point's neighbours.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import numpy as np

from .. import _limits as limits
from .._errors import InputError
from .._output import fields_of, jsonable
from .._sharding import map_chunks, sample_mesh
from ..model._cost import costs_at, total_cost, without_penalty
from ..model._scenario import Scenario
from ..optimize._grid import k_grid, nominal_optimum
from . import _distributions as dist


@dataclasses.dataclass(frozen=True)
class RobustResult:
    """The robust K (N/m), its objective J (rad), and the nominal optimum judged by the same J."""

    k_robust: float
    objective: float
    objective_name: str
    k_nominal: float
    nominal_cost: float  # f(k_nominal) for the nominal muscle
    objective_at_nominal: float  # J(k_nominal)
    nominal_cost_at_robust: float  # f(k_robust) for the nominal muscle
    samples: int
    seed: int
    devices: int
    mode: str
    spec: tuple[dist.Dist, ...]
    ks: np.ndarray
    objectives: np.ndarray

    def to_dict(self) -> dict:
        """The `robust` object of `pamjax optimize --robust --json`."""
        data = fields_of(self, "k_robust", "objective", "objective_name", "k_nominal")
        data.update(
            fields_of(self, "nominal_cost", "objective_at_nominal", "nominal_cost_at_robust")
        )
        data["k_shift"] = self.k_robust - self.k_nominal
        data["objective_gain"] = self.objective_at_nominal - self.objective
        data.update(fields_of(self, "samples", "seed", "devices", "mode"))
        data["spec"] = dist.spec_to_list(self.spec)
        # A K where some sample's rollout is unstable has no objective (inf): null, and counted.
        finite = np.isfinite(self.objectives)
        data["landscape"] = {"k": self.ks.tolist(), "objective": jsonable(self.objectives)}
        data["unstable_k"] = int(np.sum(~finite))
        return data

    def text(self) -> str:
        j = self.objective_name
        return "\n".join(
            [
                f"robust K = {self.k_robust:.2f} N/m: {j} cost {self.objective:.4f} rad"
                f" over {self.samples} samples (seed {self.seed}, {self.mode} mode)",
                f"nominal K* = {self.k_nominal:.2f} N/m: {j} cost {self.objective_at_nominal:.4f}"
                f" rad (robust K is {self.objective_at_nominal - self.objective:+.4f} rad better)",
                f"nominal muscle: cost {self.nominal_cost:.4f} rad at K*, "
                f"{self.nominal_cost_at_robust:.4f} rad at the robust K",
                f"K shift {self.k_robust - self.k_nominal:+.2f} N/m;"
                f" spec {', '.join(str(d) for d in self.spec)}",
            ]
        )


def _objective(costs: np.ndarray, quantile: float | None) -> np.ndarray:
    """J per column of `costs` (samples x Ks): the mean or the q-quantile over samples; inf
    where a sample's rollout is unstable (its cost inf; the quantile's interpolation would make
    that NaN, which argmin would pick)."""
    j = np.mean(costs, axis=0) if quantile is None else np.quantile(costs, quantile, axis=0)
    return np.where(np.isnan(j), np.inf, j)


def _sample_costs(index, operands, *, spec):
    """Sample `index`'s cost at every K of the grid (one example; vmapped over samples)."""
    base, seed, ks, width = operands
    s = dist.sample_scenario(base, spec, jax.random.key(seed), index, width)
    return costs_at(ks, s)


def _costs_over(base, spec, seed, ks, samples, chunk, mesh, progress, label) -> np.ndarray:
    """The samples x len(ks) cost matrix, chunked and sharded over the sample axis."""
    out = np.empty((samples, ks.shape[0]))
    operands = (base, np.int64(seed), ks, dist.widths(spec))
    for start, stop, block in map_chunks(
        _sample_costs, samples, operands, (("spec", dist.structure(spec)),), chunk=chunk, mesh=mesh,
        progress=progress, label=label,
    ):  # fmt: skip
        out[start:stop] = without_penalty(block)  # K0 + K <= 0 for that sample: no cost
    return out


def robust_optimum(
    scenario: Scenario,
    samples: int,
    seed: int = 0,
    quantile: float | None = None,
    spec: Sequence[dist.Dist] = dist.DEFAULT_SPEC,
    *,
    mode: str = "mismatch",
    grid_points: int = 201,
    n_fine: int = 41,
    chunk: int = 1024,
    progress: bool = False,
    mesh=None,
) -> RobustResult:
    """The K (N/m) minimising the mean (or `quantile`, in (0, 1)) of eq 21 over `samples` draws.

    The grid is `grid_points` log-spaced K over 10 ... 10000 N/m plus the nominal K*, refined by
    `n_fine` linear points between the best grid point's neighbours. Memory on the host is
    samples x (grid_points + 1) floats; `mode` and `spec` as in `pamjax.sweep`.
    """
    if quantile is not None and not 0 < quantile < 1:
        raise InputError(f"quantile must be in (0, 1), got {quantile!r}")
    base, spec = dist.study_base(scenario, samples, seed, spec, mode)
    per_sample = grid_points + 1 + n_fine
    n = base.n_steps
    limits.check(limits.sweep_work(samples, per_sample, n, chunk, per_sample, "robust design", 2))
    mesh = sample_mesh() if mesh is None else mesh
    k_nom, c_nom = nominal_optimum(base)

    coarse = np.sort(np.append(np.asarray(k_grid(grid_points)), k_nom))
    costs = _costs_over(base, spec, seed, coarse, samples, chunk, mesh, progress, "robust")
    j_coarse = _objective(costs, quantile)
    j_nom = float(j_coarse[np.searchsorted(coarse, k_nom)])
    i = int(np.argmin(j_coarse))
    ks, js = coarse, j_coarse
    if n_fine > 0:
        lo, hi = coarse[max(i - 1, 0)], coarse[min(i + 1, coarse.size - 1)]
        fine = np.linspace(lo, hi, n_fine)
        j_fine = _objective(
            _costs_over(base, spec, seed, fine, samples, chunk, mesh, progress, "refine"),
            quantile,
        )
        ks = np.concatenate([coarse, fine])
        js = np.concatenate([j_coarse, j_fine])
        order = np.argsort(ks, kind="stable")
        ks, js = ks[order], js[order]
    best = int(np.argmin(js))
    if not (np.isfinite(js[best]) and np.isfinite(j_nom)):
        where = "every K of the grid" if not np.isfinite(js[best]) else f"K* = {k_nom:.4g} N/m"
        raise InputError(
            f"some of the {samples} samples have an unstable rollout or no feasible spring"
            f" (K0 + K <= 0) at {where}: the spec reaches scenarios that have no cost there"
            " (narrow it)"
        )
    k_rob = float(ks[best])
    return RobustResult(
        k_robust=k_rob,
        objective=float(js[best]),
        objective_name="mean" if quantile is None else f"q{quantile:g}",
        k_nominal=k_nom,
        nominal_cost=c_nom,
        objective_at_nominal=j_nom,
        nominal_cost_at_robust=float(total_cost(k_rob, base)),
        samples=int(samples),
        seed=int(seed),
        devices=int(mesh.devices.size),
        mode=mode,
        spec=spec,
        ks=ks,
        objectives=js,
    )
