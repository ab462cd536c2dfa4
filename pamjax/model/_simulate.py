"""`simulate`: one step response with its Table IV metrics, for plots, reports and the CLI."""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import _limits as limits
from .._errors import InputError
from ._metrics import step_metrics
from ._ranges import check_spring
from ._rollout import Trajectory, is_stable
from ._scenario import Scenario
from ._stability import explain_unstable, jit_rollout


@dataclasses.dataclass(frozen=True)
class Simulation:
    """A simulated step response (numpy arrays) and its metrics (plain floats, `step_metrics`)."""

    k: float
    trajectory: Trajectory
    metrics: dict[str, float | None]

    @property
    def saturated_fraction(self) -> float:
        """Share of samples where eq 14 asked for a pressure outside [0, u_max]."""
        return float(np.mean(self.trajectory.saturated))

    @property
    def singular_samples(self) -> int:
        """Samples where |g(x)| < g_min and the controller saturated instead of dividing."""
        return int(np.sum(self.trajectory.singular))

    def to_dict(self) -> dict:
        """The CLI's `simulate --json` object (docs/architecture.md)."""
        tr = self.trajectory
        return {
            "k": self.k,
            "metrics": self.metrics,
            "t": tr.t.tolist(),
            "angle": tr.angle.tolist(),
            "pressure_kpa": tr.pressure.tolist(),
            "saturated_fraction": self.saturated_fraction,
            "singular_samples": self.singular_samples,
        }


def simulate(k: float, scenario: Scenario) -> Simulation:
    """Simulate the step response for spring constant `k` (N/m, > 0) and measure it (Table IV).

    `InputError` (a ValueError) for K <= 0 or K0 + K <= 0 (`model._ranges.check_spring`), a
    zero target (Table IV's levels are shares of it), a trajectory beyond the memory budget
    (`pamjax._limits`), or an unstable rollout (the message names the bound,
    `model._stability.explain_unstable`).
    """
    k = check_spring(k, scenario, "k")
    if float(scenario.xd) == 0:
        raise InputError("xd = 0: the step metrics (Table IV) are shares of a non-zero target")
    n = scenario.n_steps
    memory = (n + 1) * limits.STACKED_SAMPLE_BYTES
    limits.check(limits.Work("simulate", n, memory, f"{n} steps", n, "one rollout"))
    traj = Trajectory(*(np.asarray(a) for a in jit_rollout(k, scenario)))
    # total_cost's test (final angle in the region, finite eq 20 sum): NaN anywhere reaches the end
    with np.errstate(over="ignore", invalid="ignore"):
        cost = np.sum(np.abs(traj.angle - float(scenario.xd)))
    if not is_stable(traj.angle[-1], cost, scenario):
        raise InputError(explain_unstable(float(k), scenario))
    metrics = step_metrics(traj.t, traj.angle, float(scenario.xd), float(scenario.alpha))
    return Simulation(float(k), traj, metrics)
