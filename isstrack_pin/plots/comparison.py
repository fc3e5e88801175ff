"""Figure 7 of the paper: ‖u − u_d‖ and ‖q_e‖ of every controller of the comparison study.

Two log-scale panels over the whole run and, below each, the first 0.5 s (the paper's
exploded view, as a second panel rather than an inset so no curve is hidden), one
colour per controller and a legend of the controllers' labels (with their citations, from
:mod:`isstrack_pin.control.registry`); the velocity oracle dashed. Needs matplotlib
(``pip install isstrack_pin[plot]``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .figures import _pyplot, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..studies.comparison import ComparisonStudy

__all__ = ["COLORS", "figure7", "plot_figure7"]

#: One colour per controller (the paper's: proposed blue and red, [19] green, [17] purple);
#: a controller not listed gets the next of the extra colours.
COLORS = {
    "iss-tuning-1": "tab:blue",
    "iss-tuning-2": "tab:red",
    "finite-time-18": "tab:orange",
    "filtered-17": "tab:purple",
    "sliding-mode-19": "tab:green",
    "dirty-derivative-11": "tab:brown",
    "oracle-velocity": "black",
}
_EXTRA = ("tab:cyan", "tab:olive", "tab:pink", "tab:gray")
_FLOOR = 1e-12  # log axes: exact zeros are drawn at this level


def figure7(study: ComparisonStudy, inset_end: float = 0.5) -> Figure:
    """The Figure 7 layout for ``study`` (a
    :class:`~isstrack_pin.studies.comparison.ComparisonStudy`)."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        2, 2, figsize=(13, 8.5), constrained_layout=True, gridspec_kw={"height_ratios": [3, 2]}
    )
    t0 = study.scenario.t0
    panels: list[tuple[Any, Any, str, str]] = [
        (axes[0, 0], axes[1, 0], "udiff_norm", r"$\|u(t) - u_d(t)\|$"),
        (axes[0, 1], axes[1, 1], "qe_norm", r"$\|q(t) - q_d(t)\|$ (rad)"),
    ]
    extra = iter(_EXTRA * 4)
    colors = {name: COLORS.get(name) or next(extra) for name in study.runs}
    for ax, inset, attr, ylabel in panels:
        for name, run in study.runs.items():
            y = np.maximum(getattr(run, attr), _FLOOR)
            style = {"color": colors[name], "lw": 1.3}
            if run.uses_true_velocity:
                style["ls"] = "--"
            ax.semilogy(run.t, y, label=run.label, **style)
            early = run.t <= t0 + inset_end
            inset.semilogy(run.t[early], y[early], **style)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        inset.set_xlim(t0, t0 + inset_end)
        inset.set_xlabel("time (s)")
        inset.set_ylabel(ylabel + f", first {inset_end:g} s")
        inset.grid(True, which="both", alpha=0.3)
    axes[0, 1].legend(loc="lower left", fontsize=8)
    title = "Figure 7: " + study.scenario.name
    opts = study.options
    if opts.get("disturbance") is not None:
        title += f", δ = {opts['disturbance']}"
    if opts.get("noise_std"):
        title += f", noise σ = {opts['noise_std']:g} rad"
    if opts.get("control_rate"):
        title += f", sampled at {opts['control_rate']:g} Hz"
    fig.suptitle(title)
    return fig


def plot_figure7(study: ComparisonStudy, path: str | os.PathLike[str]) -> Path:
    """Draw :func:`figure7` and write it to ``path`` (e.g. ``DIR/figure7.png``)."""
    return save_figure(figure7(study), path)
