"""Histograms of a Monte Carlo sweep (cost at K, optimal K per sample), matplotlib Agg."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ._sweep import SweepResult


def _hist(ax, stats: dict, xlabel: str, marker: float | None = None) -> None:
    h = stats["histogram"]
    edges, counts = np.asarray(h["edges"]), np.asarray(h["counts"])
    if edges.size:
        ax.stairs(counts, edges, fill=True, alpha=0.6)
    ax.axvline(stats["mean"], color="k", ls="--", lw=1, label="mean")
    if marker is not None:
        ax.axvline(marker, color="C3", ls=":", lw=1.5, label="K used")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("samples")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)


def plot_sweep(result: SweepResult, path: str | Path) -> Path:
    """Write the sweep's histograms (from its fixed-range bins) to `path`; returns the path."""
    panels = 2 if result.k_opt is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4), constrained_layout=True)
    axes = np.atleast_1d(axes)
    _hist(axes[0], result.cost, f"cost at K = {result.k:.4g} N/m (rad)")
    if result.k_opt is not None:
        _hist(axes[1], result.k_opt, "optimal K per sample (N/m)", marker=result.k)
    fig.suptitle(f"{result.samples} samples, seed {result.seed}, {result.mode} mode")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
