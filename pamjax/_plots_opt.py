"""Optimiser figures: convergence graph (Fig 4 style) and the landscape with every run's path."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def plot_optimization(
    paths: Sequence[tuple[float, np.ndarray, np.ndarray]],
    landscape: tuple[np.ndarray, np.ndarray],
    path: str | Path,
    title: str = "",
) -> Path:
    """Three panels: K and cost against iteration for each run (Fig 4 style), and the cost
    landscape (eq 21 over log K) with each run's iterates on it and its best K marked.

    `paths` holds one `(k_start, k_history, cost_history)` per run (histories NaN-padded, as in
    `GdmResult`); `landscape` is `(ks, costs)` from a dense grid. A grid-only run passes no paths.
    """
    ks, costs = (np.asarray(a, float) for a in landscape)
    fig = plt.figure(figsize=(11, 7), constrained_layout=True)
    grid = fig.add_gridspec(2, 2)
    ax_k, ax_c, ax_l = (
        fig.add_subplot(grid[0, 0]),
        fig.add_subplot(grid[1, 0]),
        fig.add_subplot(grid[:, 1]),
    )
    finite = np.isfinite(costs) & (costs < 1e9)
    ax_l.semilogx(ks[finite], costs[finite], color="0.6", lw=1, label="eq 21 (grid)")
    i_min = int(np.argmin(np.where(finite, costs, np.inf)))
    ax_l.plot(ks[i_min], costs[i_min], "k*", ms=14, label=f"grid min K = {ks[i_min]:.1f}")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (k0, k_hist, c_hist) in enumerate(paths):
        color = colors[j % len(colors)]
        k_hist, c_hist = np.asarray(k_hist, float), np.asarray(c_hist, float)
        n = int(np.sum(np.isfinite(k_hist)))
        it = np.arange(n)
        k_hist, c_hist = k_hist[:n], c_hist[:n]
        feasible = (k_hist > 0) & (c_hist < 1e9)
        label = f"start {float(k0):g}"
        ax_k.plot(it, k_hist, color=color, lw=1, label=label)
        ax_c.plot(it[feasible], np.minimum.accumulate(c_hist[feasible]), color=color, lw=1.2)
        ax_l.plot(k_hist[feasible], c_hist[feasible], ".", color=color, ms=3, alpha=0.5)
        best = int(np.argmin(np.where(feasible, c_hist, np.inf)))
        ax_l.plot(k_hist[best], c_hist[best], "o", mfc="none", mec=color, ms=10, label=label)
    ax_k.set_ylabel("K (N/m)")
    ax_k.set_yscale("log")
    ax_k.set_title("convergence (Fig 4 style)")
    ax_c.set_ylabel("best cost so far (rad)")
    ax_c.set_xlabel("iteration")
    ax_l.set_xlabel("K (N/m)")
    ax_l.set_ylabel("cost, eq 21 (rad)")
    ax_l.set_title("landscape, every iterate; o = each run's K*")
    for ax in (ax_k, ax_c, ax_l):
        ax.grid(alpha=0.3)
    if paths:
        ax_k.legend(fontsize=8)
    ax_l.legend(fontsize=8, loc="upper center")
    if title:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
