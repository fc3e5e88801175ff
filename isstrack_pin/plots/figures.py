"""Figures of a closed-loop run, of the tuning map (Figure 1) and of a κ study (Figures 5, 6).

matplotlib is an optional dependency (``pip install isstrack_pin[plot]``); it is imported
only when a function here is called. If ``matplotlib.pyplot`` has not been imported yet, the
non-interactive ``Agg`` backend is selected, so nothing here ever needs a display; a backend
the caller chose before (e.g. a notebook's inline backend) is left alone. Nothing calls
``plt.show()``: keep the returned figure, or write it with :func:`save_figure`.

Units follow ``result.meta.get("joint_kinds")`` (one of "revolute"/"prismatic" per joint,
revolute by default): q in rad or m, u in N·m or N; storage functions are in J and the
transformed momentum p = T(q)p₀ (eq 10) in √J, since its kinetic energy is ½‖p‖².
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._extras import require
from ..exceptions import ConfigurationError, IsstrackError
from ..simulation.result import SimulationResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_dissipation_map", "plot_kappa_study", "plot_tracking", "save_figure"]

_RATE_LABEL = r"$2\,\lambda_{\min}(QR_{cl}Q)\,/\,\lambda_{\max}(Q)$"


def _pyplot() -> Any:
    """Import ``matplotlib.pyplot`` (on Agg unless pyplot is already loaded) or explain how."""
    matplotlib = require("matplotlib", "plot", "plotting")
    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _joint_names(result: SimulationResult) -> tuple[str, ...]:
    names = tuple(result.joint_names)
    return names if len(names) == result.n else tuple(f"joint {i + 1}" for i in range(result.n))


_UNITS = {"revolute": ("rad", "N·m"), "prismatic": ("m", "N")}


def _joint_kinds(result: SimulationResult) -> tuple[str, ...]:
    """``result.meta["joint_kinds"]`` checked, or all "revolute"."""
    kinds = result.meta.get("joint_kinds")
    if kinds is None:
        return ("revolute",) * result.n
    kinds = tuple(str(k) for k in kinds)
    if len(kinds) != result.n or not set(kinds) <= set(_UNITS):
        raise ConfigurationError(
            f'meta["joint_kinds"] must give "revolute" or "prismatic" for each of the '
            f"{result.n} joints, got {kinds!r}"
        )
    return kinds


def _units(kinds: Sequence[str]) -> tuple[str, str]:
    """(position unit, input unit) of joints of ``kinds``: "rad"/"N·m", "m"/"N" or both."""
    present = [k for k in _UNITS if k in kinds]
    return tuple(" | ".join(_UNITS[k][i] for k in present) for i in (0, 1))  # type: ignore[return-value]


def _joint_labels(result: SimulationResult) -> tuple[str, ...]:
    """Joint names, with the unit of each joint when revolute and prismatic joints mix."""
    names, kinds = _joint_names(result), _joint_kinds(result)
    if len(set(kinds)) < 2:
        return names
    return tuple(f"{n} [{_UNITS[k][0]}, {_UNITS[k][1]}]" for n, k in zip(names, kinds, strict=True))


def _check_result(result: SimulationResult) -> None:
    """Raise :class:`ConfigurationError` unless every sample array matches ``t``."""
    if not isinstance(result, SimulationResult):
        raise ConfigurationError(f"expected a SimulationResult, got {type(result).__name__}")
    t = np.asarray(result.t)
    if t.ndim != 1 or t.size == 0:
        raise ConfigurationError(f"result.t must be a non-empty 1-D array, got shape {t.shape}")
    n = np.shape(result.q)[1] if np.ndim(result.q) == 2 else -1
    for name in ("q", "q_d", "p", "p_hat", "u", "u_d"):
        if np.shape(getattr(result, name)) != (t.size, n):
            raise ConfigurationError(f"result.{name} must have shape ({t.size}, n)")
    for name in ("phi", "H_o", "H_e", "W"):
        if np.shape(getattr(result, name)) != t.shape:
            raise ConfigurationError(f"result.{name} must have shape ({t.size},)")


def _iss_bound(result: SimulationResult) -> np.ndarray | None:
    """``result.meta["iss_bound"]`` (the right side of eq 42 over t) if present."""
    bound = result.meta.get("iss_bound")
    if bound is None:
        return None
    arr = np.asarray(bound, dtype=float)
    if arr.shape != np.shape(result.t):
        raise ConfigurationError(
            f'meta["iss_bound"] must have the shape of t {np.shape(result.t)}, got {arr.shape}'
        )
    return arr


def plot_tracking(
    result: SimulationResult, task_error: ArrayLike | None = None, task_frame: str = ""
) -> Figure:
    """A seven-panel summary of one run.

    With ``task_error`` (shape (N,), m: ‖x_d(t) − x(q(t))‖ of the task frame of a
    task-space reference, at ``result.t``) the tracking-error panel adds it, on its own
    axis (right, log), labelled with ``task_frame``.

    Panels: q and q_d per joint (solid/dashed, one colour per joint, keyed by a single
    figure legend that holds for every per-joint panel); ‖q_e‖ (eq 25, log);
    the momentum estimation error |p̃_i| = |p̂_i − p_i| (eq 21) per component, log (the
    error at t = 0 is orders of magnitude above the rest); the storage functions H_o, H̃_e
    and W = H_o + H̃_e on top, dashed, so that it shows where H̃_e ≈ W (eqs 21, 33, 40, log;
    plus ``meta["iss_bound"]``, eq 42, dotted when given); u per joint; u − u_d with u_d the
    nominal input (eq 57); and the observer gain φ (eq 19) as a step plot with its jump
    instants marked, a thin strip when φ is constant. Units per ``meta["joint_kinds"]``.
    The title is ``result.meta.get("title")``.
    """
    plt = _pyplot()
    _check_result(result)
    names = _joint_labels(result)
    q_unit, u_unit = _units(_joint_kinds(result))
    n, t = result.n, result.t
    colours = [f"C{i % 10}" for i in range(n)]
    phi = np.asarray(result.phi, dtype=float)
    phi_constant = bool(np.ptp(phi) <= 1e-12 * max(1.0, float(np.abs(phi).max())))
    fig = plt.figure(figsize=(12, 10.2 if phi_constant else 11), layout="constrained")
    grid = fig.add_gridspec(4, 2, height_ratios=[1, 1, 1, 0.25 if phi_constant else 0.7])
    ax_q = fig.add_subplot(grid[0, 0])
    axes = {
        "q": ax_q,
        "qe": fig.add_subplot(grid[0, 1], sharex=ax_q),
        "p": fig.add_subplot(grid[1, 0], sharex=ax_q),
        "W": fig.add_subplot(grid[1, 1], sharex=ax_q),
        "u": fig.add_subplot(grid[2, 0], sharex=ax_q),
        "du": fig.add_subplot(grid[2, 1], sharex=ax_q),
        "phi": fig.add_subplot(grid[3, :], sharex=ax_q),
    }

    ax = axes["q"]
    for i, name in enumerate(names):
        ax.plot(t, result.q[:, i], color=colours[i], label=name)
        ax.plot(t, result.q_d[:, i], color=colours[i], ls="--", label=f"{name} (q_d)")
    from matplotlib.lines import Line2D

    # One figure legend for the joint colours (shared by every per-joint panel) and styles.
    style = [
        Line2D([], [], color="k", label="q"),
        Line2D([], [], color="k", ls="--", label="$q_d$"),
    ]
    handles = [*ax.get_lines()[::2], *style]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6))
    ax.set(ylabel=f"q, $q_d$ [{q_unit}]", title="Configuration and reference")

    ax = axes["qe"]
    ax.plot(t, result.qe_norm, color="k", label=r"$\|q_e\|$")
    ax.set_yscale("log")
    ax.set(ylabel=rf"$\|q - q_d\|$ [{q_unit}]", title="Tracking error (25)")
    if task_error is not None:
        e_x = np.asarray(task_error, dtype=float)
        if e_x.shape != t.shape:
            raise ConfigurationError(f"task_error must have shape {t.shape}, got {e_x.shape}")
        ax_x = ax.twinx()
        ax_x.plot(t, e_x, color="C3", label=rf"$\|x_d - x\|$ {task_frame}".rstrip())
        ax_x.set_yscale("log", nonpositive="mask")
        ax_x.set_ylabel(r"task-space error $\|x_d - x\|$ [m]", color="C3")
        ax_x.tick_params(axis="y", colors="C3")
        ax.set_title("Tracking error (25) and task-space error")
        lines = ax.get_lines() + ax_x.get_lines()
        ax.legend(lines, [ln.get_label() for ln in lines], fontsize="small")
    else:
        ax.legend(fontsize="small")

    ax = axes["p"]
    p_tilde = np.abs(result.p_tilde)
    for i, name in enumerate(names):
        ax.plot(t, p_tilde[:, i], color=colours[i], label=name)
    ax.set_yscale("log", nonpositive="mask")
    ax.set(
        ylabel=r"$|\hat p_i - p_i|$ [$\sqrt{\mathrm{J}}$]", title="Momentum estimation error (21)"
    )

    ax = axes["W"]
    ax.plot(t, result.H_o, color="C0", lw=1.5, label="$H_o$")
    ax.plot(t, result.H_e, color="C3", lw=1.5, label=r"$\tilde H_e$")
    # W = H_o + H̃_e lies on H̃_e once H_o is small: dashed and on top, both stay visible
    ax.plot(t, result.W, color="k", lw=1.6, ls=(0, (5, 3)), zorder=3, label="$W$")
    bound = _iss_bound(result)
    if bound is not None:
        ax.plot(t, bound, color="0.35", ls=":", lw=1.5, label="ISS bound (42)")
    ax.set_yscale("log")
    ax.set(ylabel="storage [J]", title="Storage functions (21), (33), (40)")
    ax.legend(fontsize="small")

    ax = axes["u"]
    for i, name in enumerate(names):
        ax.plot(t, result.u[:, i], color=colours[i], label=name)
    ax.set(ylabel=f"u [{u_unit}]", title="Applied input")

    ax = axes["du"]
    du = result.u - result.u_d
    for i, name in enumerate(names):
        ax.plot(t, du[:, i], color=colours[i], label=name)
    ax.set(ylabel=f"$u - u_d$ [{u_unit}]", title="Deviation from the nominal input (57)")

    ax = axes["phi"]
    ax.step(t, result.phi, where="post", color="k", label=r"$\phi$")
    jumps = np.asarray(result.jump_times, dtype=float)
    # φ just after each jump: the last sample at or before the jump instant.
    idx = np.clip(np.searchsorted(t, jumps, side="right") - 1, 0, t.size - 1)
    ax.plot(jumps, np.asarray(result.phi)[idx], "v", color="C3", label=f"jumps ({jumps.size})")
    for tj in jumps:
        ax.axvline(tj, color="C3", lw=0.5, alpha=0.4)
    title = "Observer gain (19)"
    if phi_constant:  # a thin strip; the title says what a legend would
        count = (
            "no jumps" if jumps.size == 0 else f"{jumps.size} jump{'s' if jumps.size > 1 else ''}"
        )
        title += f": constant, φ = {phi[0]:.4g}, {count}"
        ax.set_yticks([phi[0]])
    ax.set(xlabel="t [s]", ylabel=r"$\phi$", title=title)
    if not phi_constant:
        ax.legend(fontsize="small", loc="lower right")

    for key in ("q", "qe", "p", "W"):
        axes[key].tick_params(labelbottom=False)
    for key in ("u", "du"):  # the full-width φ panel below has its own width: label these too
        axes[key].set_xlabel("t [s]")
    for a in axes.values():
        a.grid(True, which="major", alpha=0.3)
    fig.suptitle(result.meta.get("title") or "Position-only ISS tracking")
    return fig


def _grid(x: ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1 or arr.size < 2 or not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be a finite 1-D grid of at least 2 points")
    if not (np.all(np.diff(arr) > 0) or np.all(np.diff(arr) < 0)):
        raise ConfigurationError(f"{name} must be strictly monotonic")
    return arr


def plot_dissipation_map(
    alpha: ArrayLike,
    K_p: ArrayLike,
    rate: ArrayLike,
    *,
    K_d: float | None = None,
    marker: Sequence[float] | None = None,
    levels: int = 20,
) -> Figure:
    """Figure 1: filled contours of the dissipation rate over (α, K_p).

    ``rate[i, j]`` is the rate at ``(alpha[j], K_p[i])``, so ``rate`` has shape
    ``(len(K_p), len(alpha))`` (the ``meshgrid(alpha, K_p)`` convention), e.g.
    λ_min(QR_clQ)/λ_max(Q) of eqs 34–35 or twice it as in φ (eq 43); non-finite entries
    are left blank. The ``levels`` filled levels run from the rate's minimum to its
    maximum. ``K_d`` only goes into the title. ``marker`` is ``(α, K_p)`` or
    ``(α, K_p, value)``: the point is marked and annotated with ``value``, by default
    the rate interpolated bilinearly from the grid (the point must lie on it).
    """
    plt = _pyplot()
    a = _grid(alpha, "alpha")
    k = _grid(K_p, "K_p")
    z = np.asarray(rate, dtype=float)
    if z.shape != (k.size, a.size):
        raise ConfigurationError(
            f"rate must have shape (len(K_p), len(alpha)) = {(k.size, a.size)}, got {z.shape}"
        )
    finite = np.isfinite(z)
    if not finite.any():
        raise ConfigurationError("rate has no finite entry")
    if int(levels) < 2:
        raise ConfigurationError(f"levels must be at least 2, got {levels}")
    lo, hi = float(z[finite].min()), float(z[finite].max())
    if hi <= lo:
        pad = max(abs(lo), 1.0) * 1e-6
        lo, hi = lo - pad, hi + pad
    fig, ax = plt.subplots(figsize=(7, 5.5), layout="constrained")
    zm = np.ma.masked_invalid(z)
    filled = ax.contourf(a, k, zm, levels=np.linspace(lo, hi, int(levels)), cmap="viridis")
    ax.contour(filled, colors="k", linewidths=0.4, alpha=0.5)
    from matplotlib.ticker import MaxNLocator

    fig.colorbar(filled, ax=ax, ticks=MaxNLocator(8), label=f"dissipation rate {_RATE_LABEL} [1/s]")
    ax.set(xlabel=r"$\alpha$", ylabel=r"$K_p$")
    title = "Minimum dissipation rate of the tracking error dynamics (34)"
    ax.set_title(title + (f", $K_d$ = {K_d:g}" if K_d is not None else ""), fontsize="medium")

    if marker is not None:
        if len(marker) not in (2, 3):
            raise ConfigurationError("marker must be (alpha, K_p) or (alpha, K_p, value)")
        ma, mk = float(marker[0]), float(marker[1])
        if len(marker) == 3:
            value = float(marker[2])
        else:
            from scipy.interpolate import RegularGridInterpolator

            try:
                interp = RegularGridInterpolator((k, a), z)
                value = float(interp([[mk, ma]])[0])
            except ValueError as exc:
                raise ConfigurationError(f"marker {(ma, mk)} lies outside the grid") from exc
        ax.plot([ma], [mk], "o", color="w", mec="k", ms=8, label="marker")
        ax.annotate(
            f"{value:.4g}\n(α = {ma:g}, $K_p$ = {mk:g})",
            xy=(ma, mk),
            xytext=(12, 12),
            textcoords="offset points",
            color="k",
            bbox={"boxstyle": "round", "fc": "w", "alpha": 0.85},
            arrowprops={"arrowstyle": "->", "color": "k"},
        )
    return fig


def plot_kappa_study(
    results: Mapping[float, SimulationResult], *, title: str | None = None
) -> Figure:
    """Figures 5 and 6: the same scenario for several observer gains κ (eq 19).

    Left column: q_j per κ against q_d,j (dashed black, from the smallest κ) for each joint
    j, then the momentum estimation error p̃_j = p̂_j − p_j (eq 21) per κ for each joint.
    Right column, full height: W(t) (eq 40) per κ on a log scale, labelled ``κ = …``, and
    the ISS bound (eq 42) for results whose ``meta["iss_bound"]`` holds it as an array over
    t: in the same colour with a dash pattern per κ, or, when all bounds agree within 2 %
    (without a disturbance they differ only through the rate met along each run), as one
    black dashed line whose label says so. Results are drawn in increasing κ.
    """
    plt = _pyplot()
    if not results:
        raise ConfigurationError("plot_kappa_study needs at least one result")
    items = sorted(((float(kappa), res) for kappa, res in results.items()), key=lambda kv: kv[0])
    for _, res in items:
        _check_result(res)
    first = items[0][1]
    n = first.n
    if any(res.n != n for _, res in items):
        raise ConfigurationError("all results of a κ study must have the same number of joints")
    names = _joint_names(first)
    kinds = _joint_kinds(first)

    fig = plt.figure(figsize=(12, max(6.0, 1.6 * 2 * n + 1.0)), layout="constrained")
    grid = fig.add_gridspec(2 * n, 2, width_ratios=[1.2, 1])
    ax_w = fig.add_subplot(grid[:, 1])
    left: list[Axes] = []
    for row in range(2 * n):
        left.append(fig.add_subplot(grid[row, 0], sharex=left[0] if left else None))
    ax_w.sharex(left[0])

    for j, name in enumerate(names):
        ax = left[j]
        ax.plot(first.t, first.q_d[:, j], color="k", ls="--", label="$q_d$")
        for c, (kappa, res) in enumerate(items):
            ax.plot(res.t, res.q[:, j], color=f"C{c % 10}", label=f"κ = {kappa:g}")
        ax.set_ylabel(f"q [{_UNITS[kinds[j]][0]}]\n{name}")
        ax = left[n + j]
        for c, (kappa, res) in enumerate(items):
            ax.plot(res.t, res.p_tilde[:, j], color=f"C{c % 10}", label=f"κ = {kappa:g}")
        ax.set_ylabel(f"$\\hat p - p$ [$\\sqrt{{\\mathrm{{J}}}}$]\n{name}")
    left[0].set_title("Tracking: q per κ against $q_d$")
    left[n].set_title("Momentum estimation error (21)")
    for ax in left:
        ax.grid(True, alpha=0.3)
    left[0].legend(fontsize="small", ncol=min(4, len(items) + 1))
    for ax in left[:-1]:
        ax.tick_params(labelbottom=False)
    left[-1].set_xlabel("t [s]")

    bounds = [(kappa, res, b) for kappa, res in items if (b := _iss_bound(res)) is not None]
    # the bounds (42) coincide when they differ only through the rate (34) met along each run
    spread = np.inf
    if len(bounds) > 1:
        ref_t, ref = bounds[0][1].t, bounds[0][2]
        spread = max(
            float(
                np.max(np.abs(np.interp(ref_t, res.t, b) - ref) / np.maximum(np.abs(ref), 1e-300))
            )
            for _, res, b in bounds
        )
    same = spread < 0.02  # closer than a line width on the log axis
    dashes = [(0, (6, 3)), (0, (2, 2)), (0, (8, 2, 2, 2)), (0, (4, 4)), (0, (1, 3))]
    for c, (kappa, res) in enumerate(items):
        ax_w.plot(res.t, res.W, color=f"C{c % 10}", label=f"κ = {kappa:g}")
        bound = _iss_bound(res)
        if bound is not None and not same:
            ax_w.plot(
                res.t,
                bound,
                color=f"C{c % 10}",
                ls=dashes[c % len(dashes)],
                label=f"ISS bound κ = {kappa:g}",
            )
    if same:  # one line instead of coinciding ones, and the legend says so
        kappas = ", ".join(f"{kappa:g}" for kappa, _, _ in bounds)
        how = "the same" if spread < 1e-9 else f"the same within {100 * spread:.2g} %"
        label = f"ISS bound (42), {how} for κ = {kappas}"
        ax_w.plot(ref_t, ref, color="k", ls="--", label=label)
    ax_w.set_yscale("log")
    ax_w.set(xlabel="t [s]", ylabel="W [J]", title="Lyapunov / ISS storage function W (40)")
    ax_w.grid(True, which="both", alpha=0.3)
    ax_w.legend(fontsize="small")
    kappas = ", ".join(f"{kappa:g}" for kappa, _ in items)
    fig.suptitle(title if title is not None else f"Observer gain study, κ ∈ {{{kappas}}}")
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix, e.g. ``.png``, ``.pdf``) and close it.

    The figure is closed even if writing fails; an unwritable path raises
    :class:`IsstrackError`. Returns the path written.
    """
    plt = _pyplot()
    out = Path(path)
    try:
        fig.savefig(out, dpi=dpi)
    except OSError as exc:
        raise IsstrackError(f"cannot write figure to {out}: {exc}") from exc
    finally:
        plt.close(fig)
    return out
