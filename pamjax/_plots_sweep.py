"""Histograms of a Monte Carlo sweep (cost at K, optimal K per sample), matplotlib Agg."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ._sweep import SweepResult


def _hist(ax, stats: dict, values, xlabel: str, log: bool, marker: float | None = None) -> None:
    if values is not None and np.isfinite(values).all():
        # Kept samples: bins over their own range (log-spaced for K*, which spans decades).
        lo, hi = float(np.min(values)), float(np.max(values))
        if log and lo > 0 and hi > lo:
            bins = np.geomspace(lo, hi, 51)
            ax.set_xscale("log")
        else:
            bins = 50
        ax.hist(values, bins=bins, alpha=0.6)
    else:
        # Streaming statistics only: the fixed-range bins, cut to the values seen.
        h = stats["histogram"]
        if h["edges"]:
            ax.stairs(np.asarray(h["counts"]), np.asarray(h["edges"]), fill=True, alpha=0.6)
            ax.set_xlim(stats["min"], stats["max"])
    ax.axvline(stats["mean"], color="k", ls="--", lw=1, label="mean")
    if marker is not None:
        ax.axvline(marker, color="C3", ls=":", lw=1.5, label="K used")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("samples")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)


def plot_sweep(result: SweepResult, path: str | Path) -> Path:
    """Write the sweep's histograms to `path` (from the kept samples, else from the streaming
    fixed-range bins); returns the path."""
    panels = 2 if result.k_opt is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4), constrained_layout=True)
    axes = np.atleast_1d(axes)
    _hist(axes[0], result.cost, result.costs, f"cost at K = {result.k:.4g} N/m (rad)", log=False)
    if result.k_opt is not None:
        label = "optimal K per sample (N/m)"
        _hist(axes[1], result.k_opt, result.k_opts, label, log=True, marker=result.k)
    fig.suptitle(f"{result.samples} samples, seed {result.seed}, {result.mode} mode")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
