"""The map of a gain search (``isstrack tune``): every evaluated point over the two most
influential gains."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..studies.tuning import TuneResult
from .figures import _pyplot, save_figure

__all__ = ["plot_tuning"]


def plot_tuning(result: TuneResult, path: str | os.PathLike) -> Path:
    """Scatter of every evaluated point over the two most influential gains (log axes),
    coloured by J (log scale); infeasible points grey, best ★, the default gains ◆."""
    plt = _pyplot()  # a clear IsstrackError naming the [plot] extra if matplotlib is missing
    from matplotlib.colors import LogNorm

    gx, gy = result.most_influential
    x = np.array([r[gx] for r in result.rows])
    y = np.array([r[gy] for r in result.rows])
    J = np.array([r["objective"] for r in result.rows])
    ok = np.isfinite(J)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.scatter(x[~ok], y[~ok], c="0.7", marker="x", label="infeasible")
    if ok.any():
        sc = ax.scatter(x[ok], y[ok], c=J[ok], cmap="viridis", norm=LogNorm(), s=28)
        fig.colorbar(sc, ax=ax, label="J = max ‖q_e‖ over the last 20 % (rad)")
    ax.scatter([result.best[gx]], [result.best[gy]], marker="*", s=220, c="red", label="best")
    ax.scatter(
        [result.baseline[gx]], [result.baseline[gy]], marker="D", s=60, c="k", label="defaults"
    )
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(f"{gx} (|ρ| = {result.influence[gx]:.2f})")
    ax.set_ylabel(f"{gy} (|ρ| = {result.influence[gy]:.2f})")
    ax.set_title(
        f"tuning: J = {result.best_objective:.3g} (defaults {result.baseline_objective:.3g})"
        f", peak |u| ≤ {result.cap_u:g}"
    )
    ax.legend(loc="best", fontsize="small")
    return save_figure(fig, Path(path))
