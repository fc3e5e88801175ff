"""Integrating a hybrid system (flows ẏ = f(t, y) while a margin g(t, y) ≥ 0, jumps where it
turns negative) by stepping one of scipy's ODE solvers directly.

One solver object runs from one jump to the next; it is never restarted in between, so
multistep methods (LSODA, BDF) keep their history, progress bars and streaming callbacks
cost nothing extra, and a Ctrl-C leaves every sample computed so far. Events are located on
the solver's dense output with Brent's method, as :func:`scipy.integrate.solve_ivp` does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau
from scipy.optimize import brentq

from ._validation import Vector
from .exceptions import ConfigurationError, SimulationError

__all__ = ["SOLVERS", "HybridSystem", "Samples", "integrate_hybrid", "wall_clock_progress"]

SOLVERS = {"RK45": RK45, "RK23": RK23, "DOP853": DOP853, "Radau": Radau, "BDF": BDF, "LSODA": LSODA}
_EPS = np.finfo(float).eps


@dataclass
class HybridSystem:
    """What :func:`integrate_hybrid` needs: the flow, the margin and the jump.

    Attributes:
        rhs: f(t, y), the flow.
        margin: g(t, y) (≥ 0 in the flow set), or ``None`` for a system without jumps.
        jump: y⁺, k = jump(t, y): the state after k ≥ 1 jumps at (t, y).
        jumps_needed: k = jumps_needed(t, y), how many jumps put (t, y) strictly inside the
            flow set (0 if it is there); applied before integrating and after every restart.
        state: the discrete state to store with each sample (e.g. ``{"phi": φ}``).
        known_terms: model terms already computed at a solver state (t, y), or ``None``.
    """

    rhs: Callable[[float, Vector], Vector]
    margin: Callable[[float, Vector], float] | None = None
    jump: Callable[[float, Vector], tuple[Vector, int]] | None = None
    jumps_needed: Callable[[float, Vector], int] | None = None
    state: Callable[[], dict] = dict
    known_terms: Callable[[float, Vector], object] = lambda t, y: None


@dataclass
class Samples:
    """The output samples as they come: times, states, discrete states, known terms, jumps."""

    t: list[float] = field(default_factory=list)
    y: list[Vector] = field(default_factory=list)
    state: list[dict] = field(default_factory=list)
    terms: list[object] = field(default_factory=list)
    jump_times: list[float] = field(default_factory=list)
    n_rhs: int = 0
    n_steps: int = 0

    def arrays(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        t = np.array(self.t, dtype=np.float64)
        y = np.array(self.y, dtype=np.float64).reshape(len(self.t), size)
        return t, y


def integrate_hybrid(
    system: HybridSystem,
    y0: Vector,
    t_span: tuple[float, float],
    grid: np.ndarray,
    *,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    max_step: float = np.inf,
    max_jumps: int = 10_000,
    on_sample: Callable[[float, Vector, bool], None] | None = None,
    on_progress: Callable[[float], None] | None = None,
    samples: Samples | None = None,
) -> Samples:
    """Integrate ``system`` from ``y0`` over ``t_span``, sampling at the sorted times ``grid``.

    Every jump instant is sampled too (with the state after the jump). ``on_sample(t, y,
    jumped)`` sees each sample as soon as it exists, ``on_progress(t)`` the solver's time
    after each step. ``samples`` (pass an empty :class:`Samples`) keeps what was computed if
    the run is interrupted.

    Raises:
        ConfigurationError: unknown method. SimulationError: solver failure, non-finite state,
        more than ``max_jumps`` jumps (:class:`TooManyJumpsError`, raised by the caller's
        ``jump``-count check below).
    """
    from .exceptions import TooManyJumpsError

    if method not in SOLVERS:
        raise ConfigurationError(f"method must be one of {', '.join(SOLVERS)}, got {method!r}")
    solver_cls = SOLVERS[method]
    out = samples if samples is not None else Samples()
    t0, t1 = t_span
    i_grid = int(np.searchsorted(grid, t0, side="left"))
    t, y = t0, np.array(y0, dtype=np.float64)
    hybrid = system.margin is not None

    def rhs(s: float, x: Vector) -> Vector:
        out.n_rhs += 1
        return system.rhs(s, x)

    def emit(s: float, x: Vector, jumped: bool) -> None:
        out.t.append(s)
        out.y.append(x)
        out.state.append(system.state())
        out.terms.append(system.known_terms(s, x))
        if on_sample is not None:
            on_sample(s, x, jumped)

    def restart_jumps(s: float, x: Vector) -> Vector:
        """The jump rule (19) at a (re)start: jump until strictly inside the flow set."""
        if hybrid and system.jumps_needed is not None and system.jumps_needed(s, x) > 0:
            x, k = system.jump(s, x)
            out.jump_times.extend([s] * k)
            if len(out.jump_times) > max_jumps:
                raise TooManyJumpsError(
                    f"more than max_jumps = {max_jumps} observer jumps by t = {s:.6g} s; "
                    "raise max_jumps or check the initial estimate and gains"
                )
        return x

    y = restart_jumps(t, y)
    if i_grid < grid.size and grid[i_grid] == t0:
        emit(t0, y.copy(), bool(out.jump_times))
        i_grid += 1
    elif out.jump_times:
        emit(t0, y.copy(), True)
    while t < t1:
        g_old = system.margin(t, y) if hybrid else 1.0  # before the solver's first trial step
        solver = solver_cls(rhs, t, y, t1, rtol=rtol, atol=atol, max_step=max_step)
        while True:
            message = solver.step()
            if solver.status == "failed":
                raise SimulationError(f"the solver failed at t = {solver.t:.6g} s: {message}")
            out.n_steps += 1
            t_old, t_new, y_new = solver.t_old, solver.t, solver.y
            if not np.all(np.isfinite(y_new)):
                raise SimulationError(f"the state became non-finite near t = {t_new:.6g} s")
            g_new = system.margin(t_new, y_new) if hybrid else 1.0
            event = g_new < 0.0 or (g_new == 0.0 and g_old > 0.0)
            t_stop = t_new
            dense = None
            if event:
                dense = solver.dense_output()
                known = {t_old: g_old, t_new: g_new}  # brentq starts at the bracket's ends

                def g(s: float, d=dense, known=known) -> float:
                    return known[s] if s in known else system.margin(s, d(s))

                t_stop = (
                    t_old if g_old <= 0.0 else brentq(g, t_old, t_new, xtol=4 * _EPS, rtol=4 * _EPS)
                )
            # output samples in (t_old, t_stop] (before the event: strictly before it)
            j = int(np.searchsorted(grid, t_stop, side="left" if event else "right"))
            if j > i_grid:
                times = grid[i_grid:j]
                if times.size == 1 and times[0] == t_new and not event:
                    states = [y_new.copy()]
                else:
                    dense = dense if dense is not None else solver.dense_output()
                    states = list(np.asarray(dense(times)).T.reshape(times.size, -1))
                for s, x in zip(times, states, strict=True):
                    emit(float(s), np.array(x), False)
                i_grid = j
            if on_progress is not None:
                on_progress(t_stop)
            if event:
                y_ev = np.asarray(dense(t_stop), dtype=np.float64).reshape(-1)
                y_ev, k = system.jump(t_stop, y_ev)
                out.jump_times.extend([t_stop] * k)
                if len(out.jump_times) > max_jumps:
                    raise TooManyJumpsError(
                        f"more than max_jumps = {max_jumps} observer jumps by t = {t_stop:.6g} s; "
                        "raise max_jumps or check the initial estimate and gains"
                    )
                t, y = t_stop, restart_jumps(t_stop, y_ev)
                emit(t, y.copy(), True)
                if i_grid < grid.size and grid[i_grid] == t:
                    i_grid += 1
                break
            g_old = g_new
            if solver.status == "finished":
                t, y = t_new, y_new
                break
    return out


def wall_clock_progress(total: float, t0: float, enabled: bool) -> tuple:
    """(on_progress, close) driving a tqdm bar over simulated time that shows up after one
    second of *wall* time (however long the simulated span) and refreshes at most ten times
    a second."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        unit="s",
        delay=1.0,
        mininterval=0.1,
        bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s simulated [{elapsed}<{remaining}]",
    )
    last = [time.perf_counter(), t0]

    def update(t: float) -> None:
        now = time.perf_counter()
        if now - last[0] >= 0.1 or t >= t0 + total:
            bar.update(t - last[1])
            last[0], last[1] = now, t

    return update, bar.close
