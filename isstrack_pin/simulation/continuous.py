"""Closed-loop hybrid simulation: true plant (eq 1), measured q, a position-feedback controller.

The plant is integrated in (q, q̇) with the plant model's own forward dynamics (Pinocchio's
ABA for URDF robots), independently of the controller's formulas:

    M(q) q̈ + C(q, q̇) q̇ + ∇V(q) = G0(q) u − D0(q) q̇ − δ_{p0}(t),

which is eq (1) with p0 = M(q)q̇ and the disturbance entering as −δ, as the paper writes it.
Where the plant is the controller's model, a small kinematic tree, the whole right-hand side
is one compiled call (:mod:`isstrack_pin.simulation.one_call_flow`), its q̈ from the same
model's M, ∂M/∂q and ∇V, checked equal to ABA's at the initial state before it is used.
The controller receives only t and q + noise(t). Observer jumps are located on the solver's
dense output (:mod:`isstrack_pin.simulation.hybrid_integration`), and the solver restarts after each
jump; the samples are recorded afterwards in batches (:mod:`isstrack_pin.simulation.recording`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import MAX_SAMPLES, Matrix, Vector, as_positive, sample_count
from ..control.interface import PositionFeedbackController, reset_for_simulation
from ..exceptions import ConfigurationError, SimulationInterrupted
from ..interrupts import is_interrupt, sticky_interrupts
from ..models.base import RobotModel
from .hybrid_integration import HybridSystem, Samples, integrate_hybrid, wall_clock_progress
from .one_call_flow import OneCallFlow, one_call_flow
from .recording import record
from .result import SimulationResult
from .setup import RunSetup, Signal, default_plant
from .solver_stiffness import SLOW_STEPS, observer_stiffness, warn_if_stiff

__all__ = ["SLOW_STEPS", "observer_stiffness", "simulate", "warn_if_stiff"]


def simulate(
    controller: PositionFeedbackController,
    *,
    q0: ArrayLike,
    p0: ArrayLike,
    t_span: tuple[float, float] = (0.0, 20.0),
    plant: RobotModel | None = None,
    disturbance: Signal | ArrayLike | None = None,
    noise: Signal | None = None,
    controller_init: dict | None = None,
    t_eval: ArrayLike | None = None,
    sample_rate: float = 100.0,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    method: str = "RK45",
    max_step: float = np.inf,
    max_jumps: int = 10_000,
    max_samples: int | None = MAX_SAMPLES,
    progress: bool = False,
    callback: Callable[[float, Vector, bool], None] | None = None,
    chunk: float | None = None,
    oracle_velocity: bool = False,
) -> SimulationResult:
    """Simulate plant + controller as a hybrid system and return the sampled run.

    Args:
        controller: a position-feedback controller (e.g. :class:`ISSTrackingController`).
        q0: initial configuration, shape (n,).
        p0: initial canonical momentum p0(0) = M(q0)q̇(0), shape (n,).
        t_span: (t0, t_end) in s.
        plant: the simulated robot; default the controller's model (use another model for
            model error, e.g. an unmodelled payload).
        disturbance: δ_{p0}(t) of eq (1), entering the plant as −δ: a constant vector or a
            function of t. Pass −f for an external generalised force +f.
        noise: measurement noise n(t) added to q before the controller sees it (e.g.
            :class:`~isstrack_pin.simulation.noise.MeasurementNoise`).
        controller_init: keyword arguments for ``controller.reset`` (e.g. ``p_hat0``).
        t_eval: output times; default a uniform grid at ``sample_rate`` Hz. Jump times are
            always added.
        rtol, atol, method, max_step: of the scipy solver (``RK45``, ``RK23``, ``DOP853``,
            ``Radau``, ``BDF``, ``LSODA``), stepped directly from one jump to the next.
        max_jumps: raise :class:`TooManyJumpsError` beyond this many observer jumps.
        max_samples: refuse a default grid of more output samples (``sample_rate`` ×
            duration) than this, before it is allocated (:class:`ConfigurationError`); None
            for no bound.
        progress: show a tqdm progress bar; it appears once the run has taken a second of
            wall time.
        callback: called as ``callback(t, q, jumped)`` with the plant's configuration at each
            output sample (and after each jump) as soon as it is computed, e.g. to stream
            the run to a :class:`~isstrack_pin.visualization.LiveViewer`.
        chunk: accepted for compatibility and checked; it has no effect any more, since
            samples stream after every solver step without restarting the solver.
        oracle_velocity: the explicit opt-in that lets a controller with
            ``uses_true_velocity`` (the velocity oracle of the comparison study) receive the
            plant's true q̇ before every evaluation. Position-feedback controllers never see it.

    Returns:
        A :class:`SimulationResult`; W, H_o, H̃_e are filled for an ISSTrackingController.
        ``meta`` holds the wall time and the solver's counts (``n_rhs``, ``n_steps``).

    Raises:
        SimulationInterrupted: on Ctrl-C, with ``partial``, the result of the samples
            computed so far (``meta["partial"] = True``).

    Warns:
        SlowSimulationWarning: the observer stiffness makes an explicit method very slow.

    Before integrating, and after each jump, the jump rule (19) is applied until the observer
    state is strictly inside the flow set C (e.g. for ``controller_init={"phi0": 0.0}``).
    """
    setup = RunSetup.validate(
        controller,
        default_plant(controller, plant),
        q0=q0,
        p0=p0,
        t_span=t_span,
        disturbance=disturbance,
        noise=noise,
        controller_init=controller_init,
        oracle_velocity=oracle_velocity,
        max_jumps=max_jumps,
        continuous=True,
    )
    if chunk is not None:
        as_positive(chunk, "chunk")
    grid = _output_grid(setup, t_eval, sample_rate, max_samples)
    setup.warn_about_reference()  # names the joint and the time
    loop = _ClosedLoop(setup)
    samples = Samples()
    on_sample = None
    if callback is not None:
        n = setup.n

        def on_sample(t: float, y: Vector, jumped: bool) -> None:
            callback(t, y[:n].copy(), jumped)

    close_bar = _no_bar
    wall = time.perf_counter()
    with sticky_interrupts():  # a Ctrl-C swallowed while numba compiles still stops the run
        try:
            y0 = _initial_state(setup)  # the first kernel calls (compile)
            loop.flow = one_call_flow(setup, loop.general_rhs, y0)
            warn_if_stiff(controller, setup.q0, setup.t1 - setup.t0, method)
            on_progress, close_bar = wall_clock_progress(setup.t1 - setup.t0, setup.t0, progress)
            wall = time.perf_counter()
            integrate_hybrid(
                loop.system(),
                y0,
                (setup.t0, setup.t1),
                grid,
                method=method,
                rtol=rtol,
                atol=atol,
                max_step=max_step,
                max_jumps=setup.max_jumps,
                on_sample=on_sample,
                on_progress=on_progress,
                samples=samples,
            )
        except (KeyboardInterrupt, Exception) as exc:  # Exception: see is_interrupt
            if not is_interrupt(exc):
                raise
            close_bar()
            partial = None
            t_last = samples.t[-1] if samples.t else setup.t0
            try:  # the samples so far; none if recording them fails too (a compile cut short)
                if samples.t:
                    wall = time.perf_counter() - wall
                    partial = _result(setup, samples, wall, rtol, atol, method)
                    partial.meta.update(partial=True, t_span=[setup.t0, t_last])  # where it stopped
            except Exception:
                partial = None
            raise SimulationInterrupted(
                f"simulation interrupted at t = {t_last:.6g} s of {setup.t1:.6g} s", partial
            ) from None
        close_bar()
        return _result(setup, samples, time.perf_counter() - wall, rtol, atol, method)


def _no_bar() -> None:
    """No progress bar to close."""


def _output_grid(
    setup: RunSetup, t_eval: ArrayLike | None, sample_rate: float, max_samples: int | None
) -> np.ndarray:
    """The output times: ``t_eval`` sorted and cut to [t0, t1], or a uniform grid at
    ``sample_rate`` Hz (t0 and t1 included) of at most ``max_samples`` samples."""
    t0, t1 = setup.t0, setup.t1
    if t_eval is None:
        rate = as_positive(sample_rate, "sample_rate")
        n_grid = sample_count(t1 - t0, rate, max_samples, "output samples", "sample_rate")
        return np.linspace(t0, t1, max(2, n_grid + 1))
    grid = np.sort(np.asarray(t_eval, dtype=np.float64).reshape(-1))
    if not np.all(np.isfinite(grid)):
        raise ConfigurationError("t_eval must be finite")
    return grid[(grid >= t0) & (grid <= t1)]


def _initial_state(setup: RunSetup) -> Vector:
    """[q0, q̇0, x_c(0)] with q̇0 = M(q0)⁻¹p0 and the controller reset at the measured q0."""
    c, plant = setup.controller, setup.plant_model
    q0_meas = setup.q0 if setup.noise is None else setup.q0 + setup.noise(setup.t0)
    x0 = reset_for_simulation(c, setup.t0, q0_meas, dict(setup.controller_init))
    known = getattr(c, "cached_terms", None)
    shares = plant is getattr(c, "model", None)
    terms = known(setup.q0) if known is not None and shares else None
    M0 = terms.M if terms is not None else plant.mass_matrix(setup.q0)
    v0 = np.linalg.solve(M0, setup.p0)
    return np.concatenate([setup.q0, v0, np.asarray(x0, dtype=np.float64)])


class _ClosedLoop:
    """The flow, margin and jump of plant + controller on the state y = [q, q̇, x_c].

    Nothing is validated here (the arguments were, at the boundary); the controller's
    geometry at the measured q is computed once per (t, y) and, when the plant is the
    controller's model and there is no noise, lent to the plant's forward dynamics.
    """

    def __init__(self, setup: RunSetup) -> None:
        self.s = setup
        c, plant = setup.controller, setup.plant_model
        constant = plant.constant_input_and_damping()
        self.G0: Matrix | None = None if constant is None else constant[0]
        self.D0: Matrix | None = None if constant is None else constant[1]
        self.unit_input = self.G0 is not None and np.array_equal(self.G0, np.eye(setup.n))
        self.undamped = self.D0 is not None and not np.any(self.D0)
        shares = setup.noise is None and plant is getattr(c, "model", None)
        self.shared_terms = getattr(c, "cached_terms", None) if shares else None
        self.flow: OneCallFlow | None = None  # set by ``simulate`` where it applies

    def measured(self, t: float, q: Vector) -> Vector:
        return q if self.s.noise is None else q + self.s.noise(t)

    def rhs(self, t: float, y: Vector) -> Vector:
        """ẏ at (t, y): the one-call flow where it applies and answers, else
        :meth:`general_rhs`."""
        if self.flow is not None:
            y_dot = self.flow(t, y)
            if y_dot is not None:
                return y_dot
        return self.general_rhs(t, y)

    def general_rhs(self, t: float, y: Vector) -> Vector:
        """ẏ from the controller's evaluation and the plant model's forward dynamics."""
        n, s = self.s.n, self.s
        q, v, x_c = y[:n].copy(), y[n : 2 * n], y[2 * n :]
        if s.oracle:
            s.controller.observe_true_velocity(v)
        u, xc_dot = s.controller.evaluate(t, self.measured(t, q), x_c)
        plant = s.plant_model
        tau: Vector
        if self.G0 is None or self.D0 is None:  # not constant: from the plant model at q
            tau = plant.input_matrix(q) @ u - plant.damping_matrix(q) @ v
        else:
            tau = u if self.unit_input else self.G0 @ u
            if not self.undamped:
                tau = tau - self.D0 @ v
        if s.disturbance is not None:
            tau = tau - s.disturbance(t)
        terms = self.shared_terms(q) if self.shared_terms is not None else None
        return np.concatenate((v, plant._forward_dynamics(q, v, tau, terms), xc_dot))

    def margin(self, t: float, y: Vector) -> float:
        n = self.s.n
        return self.s.controller.flow_margin(t, self.measured(t, y[:n].copy()), y[2 * n :])

    def jump(self, t: float, y: Vector) -> tuple[Vector, int]:
        n = self.s.n
        y = y.copy()
        y[2 * n :], k = self.s.controller.jump(t, self.measured(t, y[:n].copy()), y[2 * n :])
        return y, k

    def jumps_needed(self, t: float, y: Vector) -> int:
        n, c = self.s.n, self.s.controller
        if hasattr(c, "jumps_needed"):
            return c.jumps_needed(t, self.measured(t, y[:n].copy()), y[2 * n :])
        return int(c.flow_margin(t, self.measured(t, y[:n].copy()), y[2 * n :]) < 0.0)

    def known_terms(self, t: float, y: Vector) -> object:
        cached = getattr(self.s.controller, "cached_terms", None)
        return cached(self.measured(t, y[: self.s.n])) if cached is not None else None

    def system(self) -> HybridSystem:
        c = self.s.controller
        return HybridSystem(
            rhs=self.rhs,
            margin=self.margin if c.is_hybrid else None,
            jump=self.jump,
            jumps_needed=self.jumps_needed,
            state=c.discrete_state,
            known_terms=self.known_terms,
        )


def _result(
    setup: RunSetup, samples: Samples, wall: float, rtol: float, atol: float, method: str
) -> SimulationResult:
    """Record the samples (outputs, storage functions) into a :class:`SimulationResult`."""
    t, Y = samples.arrays(2 * setup.n + setup.controller.n_states)
    rec = time.perf_counter()
    result = record(
        setup.controller,
        setup.plant_model,
        t,
        Y,
        samples.state,
        np.array(samples.jump_times, dtype=np.float64),
        setup.noise,
        setup.oracle,
        samples.terms,
    )
    result.meta.update(
        wall_time=wall,
        record_time=time.perf_counter() - rec,
        rtol=rtol,
        atol=atol,
        method=method,
        t_span=[setup.t0, setup.t1],
        n_rhs=samples.n_rhs,
        n_steps=samples.n_steps,
    )
    return result
