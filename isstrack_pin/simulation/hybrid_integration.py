"""Integrating a hybrid system (flows ẏ = f(t, y) while a margin g(t, y) ≥ 0, jumps where it
turns negative) by stepping one of scipy's ODE solvers directly.

One solver object runs from one jump to the next; it is never restarted in between, so
multistep methods (LSODA, BDF) keep their history, progress bars and streaming callbacks
cost nothing extra, and a Ctrl-C leaves every sample computed so far (one that a C callback
swallowed is raised again before the next solver step: :mod:`isstrack_pin.interrupts`).
Events are located on the solver's dense output with Brent's method, as
:func:`scipy.integrate.solve_ivp` does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau
from scipy.optimize import brentq

from .._validation import Vector
from ..exceptions import ConfigurationError, SimulationError, TooManyJumpsError
from ..interrupts import check_interrupt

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
    terms: list[Any] = field(default_factory=list)  # model terms, or None, per sample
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
        ConfigurationError: unknown method. SimulationError: solver failure or non-finite
        state. TooManyJumpsError: more than ``max_jumps`` jumps.
    """
    if method not in SOLVERS:
        raise ConfigurationError(f"method must be one of {', '.join(SOLVERS)}, got {method!r}")
    run = _HybridRun(system, grid, samples if samples is not None else Samples(), max_jumps)
    run.on_sample, run.on_progress = on_sample, on_progress
    options = {"rtol": rtol, "atol": atol, "max_step": max_step}
    t0, t1 = t_span
    t, y = run.start(t0, np.array(y0, dtype=np.float64))
    while t < t1:
        t, y = run.segment(SOLVERS[method], t, y, t1, options)
    return run.out


def _always_inside(t: float, y: Vector) -> float:
    return np.inf


def _no_jump(t: float, y: Vector) -> tuple[Vector, int]:
    return y, 0


class _HybridRun:
    """The pieces of :func:`integrate_hybrid`: sampling, jumping, one flow segment."""

    def __init__(self, system: HybridSystem, grid: np.ndarray, out: Samples, max_jumps: int):
        self.system, self.grid, self.out, self.max_jumps = system, grid, out, max_jumps
        self.hybrid = system.margin is not None
        # a system without jumps never leaves its flow set (the calls below are guarded by
        # ``hybrid``; these defaults only give them a type)
        self.margin = system.margin if system.margin is not None else _always_inside
        self.jump = system.jump if system.jump is not None else _no_jump
        self.i_grid = 0
        self.on_sample: Callable[[float, Vector, bool], None] | None = None
        self.on_progress: Callable[[float], None] | None = None

    def rhs(self, t: float, y: Vector) -> Vector:
        self.out.n_rhs += 1
        return self.system.rhs(t, y)

    def emit(self, t: float, y: Vector, jumped: bool) -> None:
        """Keep one sample (with the discrete state it belongs to) and stream it."""
        out = self.out
        out.t.append(t)
        out.y.append(y)
        out.state.append(self.system.state())
        out.terms.append(self.system.known_terms(t, y))
        if self.on_sample is not None:
            self.on_sample(t, y, jumped)

    def count_jumps(self, t: float, k: int) -> None:
        self.out.jump_times.extend([t] * k)
        if len(self.out.jump_times) > self.max_jumps:
            raise TooManyJumpsError(
                f"more than max_jumps = {self.max_jumps} observer jumps by t = {t:.6g} s; "
                "raise max_jumps or check the initial estimate and gains"
            )

    def jump_into_flow_set(self, t: float, y: Vector) -> Vector:
        """The jump rule (19) at a (re)start: jump until strictly inside the flow set."""
        needed = self.system.jumps_needed
        if self.hybrid and needed is not None and needed(t, y) > 0:
            y, k = self.jump(t, y)
            self.count_jumps(t, k)
        return y

    def start(self, t0: float, y0: Vector) -> tuple[float, Vector]:
        """The initial state after the jump rule, sampled at t0 if t0 is on the grid or jumped."""
        grid = self.grid
        self.i_grid = int(np.searchsorted(grid, t0, side="left"))
        y = self.jump_into_flow_set(t0, y0)
        on_grid = self.i_grid < grid.size and grid[self.i_grid] == t0
        if on_grid or self.out.jump_times:
            self.emit(t0, y.copy(), bool(self.out.jump_times))
            self.i_grid += int(on_grid)
        return t0, y

    def locate_event(self, dense, t_old: float, t_new: float, g_old: float, g_new: float):
        """Where the margin crosses zero in [t_old, t_new] (Brent's method on dense output)."""
        if g_old <= 0.0:
            return t_old
        known = {t_old: g_old, t_new: g_new}  # brentq starts at the bracket's ends

        def g(s: float) -> float:
            return known[s] if s in known else self.margin(s, dense(s))

        return brentq(g, t_old, t_new, xtol=4 * _EPS, rtol=4 * _EPS)

    def emit_grid(self, solver, dense, t_stop: float, before: bool) -> None:
        """The output samples up to t_stop (strictly before it when ``before``)."""
        grid = self.grid
        j = int(np.searchsorted(grid, t_stop, side="left" if before else "right"))
        if j <= self.i_grid:
            return
        times = grid[self.i_grid : j]
        if times.size == 1 and times[0] == solver.t and not before:
            states = [solver.y.copy()]
        else:
            dense = dense if dense is not None else solver.dense_output()
            states = list(np.asarray(dense(times)).T.reshape(times.size, -1))
        for s, x in zip(times, states, strict=True):
            self.emit(float(s), np.array(x), False)
        self.i_grid = j

    def segment(self, solver_cls, t: float, y: Vector, t1: float, options: dict):
        """Flow from (t, y) with one solver until a jump (applied) or t1: the new (t, y)."""
        g_old = self.margin(t, y) if self.hybrid else 1.0  # before the first trial step
        solver = solver_cls(self.rhs, t, y, t1, **options)
        while True:
            check_interrupt()  # a Ctrl-C swallowed inside a C callback (numba) stops here
            message = solver.step()
            if solver.status == "failed":
                raise SimulationError(f"the solver failed at t = {solver.t:.6g} s: {message}")
            self.out.n_steps += 1
            t_old, t_new, y_new = solver.t_old, solver.t, solver.y
            if not np.all(np.isfinite(y_new)):
                raise SimulationError(f"the state became non-finite near t = {t_new:.6g} s")
            g_new = self.margin(t_new, y_new) if self.hybrid else 1.0
            event = g_new < 0.0 or (g_new == 0.0 and g_old > 0.0)
            dense = solver.dense_output() if event else None
            t_stop = self.locate_event(dense, t_old, t_new, g_old, g_new) if event else t_new
            self.emit_grid(solver, dense, t_stop, before=event)
            if self.on_progress is not None:
                self.on_progress(t_stop)
            if dense is not None:  # an event
                y_ev, k = self.jump(t_stop, np.asarray(dense(t_stop), dtype=np.float64))
                self.count_jumps(t_stop, k)
                y_ev = self.jump_into_flow_set(t_stop, y_ev)
                self.emit(t_stop, y_ev.copy(), True)
                grid = self.grid
                if self.i_grid < grid.size and grid[self.i_grid] == t_stop:
                    self.i_grid += 1
                return t_stop, y_ev
            if solver.status == "finished":
                return t_new, y_new
            g_old = g_new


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
