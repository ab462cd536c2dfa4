"""Figures (matplotlib, Agg backend): step responses (Figs 5-6 style) and cost landscapes."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ._scenario import Scenario
from ._simulate import Simulation


def pressure_unit(scenario: Scenario) -> str:
    return "kPa" if scenario.units == "paper" else "MPa"


def plot_step_response(sims: Sequence[Simulation], scenario: Scenario, path: str | Path) -> Path:
    """Angle and pressure against time for one or more simulations and the target (Fig 5)."""
    fig, (ax_angle, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for sim in sims:
        tr = sim.trajectory
        ax_angle.plot(tr.t, tr.angle, label=f"K = {sim.k:g} N/m")
        ax_u.step(tr.t, tr.pressure, where="post")
    t_end = float(np.max(sims[0].trajectory.t))
    ax_angle.axhline(float(scenario.xd), color="k", ls="--", lw=1, label="target")
    ax_angle.set_ylabel("angle (rad)")
    ax_angle.legend(loc="lower right")
    ax_angle.grid(alpha=0.3)
    ax_u.axhline(float(scenario.u_max), color="grey", ls=":", lw=1)
    ax_u.set_ylabel(f"pressure ({pressure_unit(scenario)})")
    ax_u.set_xlabel("time (s)")
    ax_u.set_xlim(0, t_end)
    ax_u.grid(alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
