"""Closed-loop hybrid simulation: true plant (eq 1), measured q, a position-feedback controller.

The plant is integrated in (q, q̇) with the plant model's own forward dynamics (Pinocchio's
ABA for URDF robots), independently of the controller's formulas:

    M(q) q̈ + C(q, q̇) q̇ + ∇V(q) = G0(q) u − D0(q) q̇ − δ_{p0}(t),

which is eq (1) with p0 = M(q)q̇ and the disturbance entering as −δ, as the paper writes it.
The controller receives only t and q + noise(t). Observer jumps are located by scipy's
event detection on the flow margin, and the solver restarts after each jump.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from ._validation import Vector, as_positive, as_vector
from .analysis import nominal_input
from .exceptions import ConfigurationError, SimulationError, TooManyJumpsError
from .geometry import momentum_geometry
from .interface import PositionFeedbackController
from .models.base import RobotModel
from .result import SimulationResult
from .trajectories import check_joint_limits

__all__ = ["MeasurementNoise", "simulate"]

Signal = Callable[[float], ArrayLike]


@dataclass
class MeasurementNoise:
    """Smooth Gaussian noise on q: a cubic spline through i.i.d. samples at ``rate`` Hz.

    Args:
        std: standard deviation in rad (scalar or per joint).
        n: number of joints.
        t_span: (t0, t1) the noise must cover.
        rate: sample rate of the underlying white sequence in Hz.
        seed: random seed (runs are reproducible).
    """

    std: ArrayLike
    n: int
    t_span: tuple[float, float]
    rate: float = 1000.0
    seed: int = 0

    def __post_init__(self) -> None:
        std = np.broadcast_to(np.asarray(self.std, dtype=np.float64), (self.n,))
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ConfigurationError(f"noise std must be finite and non-negative, got {self.std!r}")
        rate = as_positive(self.rate, "noise rate")
        t0, t1 = self.t_span
        times = np.arange(t0, t1 + 2.0 / rate, 1.0 / rate)
        samples = np.random.default_rng(self.seed).standard_normal((times.size, self.n)) * std
        self._spline = CubicSpline(times, samples, axis=0)

    def __call__(self, t: float) -> Vector:
        return self._spline(t)


def _signal(value: Signal | ArrayLike | None, n: int, name: str) -> Callable[[float], Vector]:
    if value is None:
        zero = np.zeros(n)
        return lambda t: zero
    if callable(value):
        return lambda t: as_vector(value(t), n, f"{name}(t)")
    const = as_vector(value, n, name)
    return lambda t: const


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
            :class:`MeasurementNoise`).
        controller_init: keyword arguments for ``controller.reset`` (e.g. ``p_hat0``).
        t_eval: output times; default a uniform grid at ``sample_rate`` Hz. Jump times are
            always added.
        rtol, atol, method, max_step: passed to :func:`scipy.integrate.solve_ivp`.
        max_jumps: raise :class:`TooManyJumpsError` beyond this many observer jumps.
        progress: show a tqdm progress bar over simulated time.
        callback: called as ``callback(t, q, jumped)`` with the plant's configuration at each
            output sample (and after each jump) as soon as it is computed, e.g. to stream
            the run to a :class:`~isstrack_pin.visualization.LiveViewer`.
        chunk: integrate in pieces of this many simulated seconds, restarting the solver
            between them (the state is continuous there), so that progress and callbacks
            come while the run goes on. Default: 1/50 of the span when ``progress`` or
            ``callback`` is set, else one piece.
        oracle_velocity: the explicit opt-in that lets a controller with
            ``uses_true_velocity`` (the velocity oracle of the comparison study) receive the
            plant's true q̇ before every evaluation. Position-feedback controllers never see it.

    Returns:
        A :class:`SimulationResult`; W, H_o, H̃_e are filled for an ISSTrackingController.
    """
    model = getattr(controller, "model", None)
    plant = plant if plant is not None else model
    if plant is None:
        raise ConfigurationError("pass plant=... : the controller has no model to simulate")
    n = plant.nv
    if controller.nv != n:
        raise ConfigurationError(f"the controller has {controller.nv} joints, the plant {n}")
    q0 = plant.check_configuration(q0, "q0")
    p0 = as_vector(p0, n, "p0")
    t0, t1 = (float(t_span[0]), float(t_span[1]))
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ConfigurationError(f"t_span must be finite with t_end > t0, got {t_span!r}")
    if int(max_jumps) < 0:
        raise ConfigurationError("max_jumps must be non-negative")
    oracle = _check_oracle(controller, oracle_velocity)
    delta = _signal(disturbance, n, "disturbance")
    meas = _signal(noise, n, "noise")
    grid = (
        np.linspace(t0, t1, max(2, round((t1 - t0) * sample_rate) + 1))
        if t_eval is None
        else np.sort(np.asarray(t_eval, float))
    )

    traj = getattr(controller, "trajectory", None)
    if traj is not None:
        check_joint_limits(traj, plant, t0, t1)  # warns, naming the joint and the time
    v0 = np.linalg.solve(plant.mass_matrix(q0), p0)
    x0 = controller.reset(t0, q0 + meas(t0), **(controller_init or {}))
    y = np.concatenate([q0, v0, x0])

    def rhs(t: float, y: Vector) -> Vector:
        q, v, x_c = y[:n], y[n : 2 * n], y[2 * n :]
        if oracle:
            controller.observe_true_velocity(v)
        u, xc_dot = controller.evaluate(t, q + meas(t), x_c)
        tau = plant.input_matrix(q) @ u - plant.damping_matrix(q) @ v - delta(t)
        return np.concatenate([v, plant.forward_dynamics(q, v, tau), xc_dot])

    def margin(t: float, y: Vector) -> float:
        return controller.flow_margin(t, y[:n] + meas(t), y[2 * n :])

    margin.terminal = True  # type: ignore[attr-defined]
    margin.direction = -1  # type: ignore[attr-defined]
    events = [margin] if controller.is_hybrid else None

    seg_t: list[np.ndarray] = []
    seg_y: list[np.ndarray] = []
    seg_state: list[dict] = []
    jump_times: list[float] = []
    if chunk is None and (progress or callback is not None):
        chunk = (t1 - t0) / 50.0
    elif chunk is not None:
        chunk = as_positive(chunk, "chunk")
    bar = _progress(t1 - t0) if progress else None
    t_now, wall, first = t0, time.perf_counter(), True
    while True:
        t_stop = t1 if chunk is None else min(t1, t_now + chunk)
        # output samples of this piece (t_now was recorded already, except at the start)
        sel = grid[((grid >= t_now) if first else (grid > t_now)) & (grid <= t_stop)]
        first = False
        t_out = sel if sel.size and sel[-1] == t_stop else np.append(sel, t_stop)
        sol = solve_ivp(
            rhs,
            (t_now, t_stop),
            y,
            method=method,
            t_eval=t_out,
            events=events,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
        )
        if sol.status == -1:
            raise SimulationError(
                f"the solver failed at t = {sol.t[-1] if sol.t.size else t_now:.6g} s: "
                f"{sol.message}"
            )
        ts = np.asarray(sol.t, dtype=np.float64)
        ys = np.asarray(sol.y, dtype=np.float64).reshape(y.size, -1).T  # (0, m) if no output
        if not np.all(np.isfinite(ys)):
            raise SimulationError(f"the state became non-finite near t = {ts[-1]:.6g} s")
        jumped = sol.status == 1 and sol.t_events[0].size > 0
        t_end = float(sol.t_events[0][0]) if jumped else t_stop
        y_end = sol.y_events[0][0].copy() if jumped else ys[-1].copy()
        keep = np.isin(ts, sel) & (ts < t_end if jumped else True)
        _store(seg_t, seg_y, seg_state, ts[keep], ys[keep], controller, callback, n, False)
        if bar is not None:
            bar.update(t_end - t_now)
        t_now, y = t_end, y_end
        if jumped:
            y[2 * n :], k = controller.jump(t_now, y[:n] + meas(t_now), y[2 * n :])
            if len(jump_times) + k > max_jumps:
                raise TooManyJumpsError(
                    f"more than max_jumps = {max_jumps} observer jumps by t = {t_now:.6g} s; "
                    "raise max_jumps or check the initial estimate and gains"
                )
            jump_times.extend([t_now] * k)
            _store(
                seg_t,
                seg_y,
                seg_state,
                np.array([t_now]),
                y[None, :],
                controller,
                callback,
                n,
                True,
            )
        if t_now >= t1:
            break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - wall
    result = _record(
        controller, plant, seg_t, seg_y, seg_state, np.array(jump_times), n, meas, oracle
    )
    result.meta.update(wall_time=wall, rtol=rtol, atol=atol, method=method, t_span=[t0, t1])
    return result


def _store(seg_t, seg_y, seg_state, ts, ys, controller, callback, n, jumped) -> None:
    """Keep one piece of samples (with the discrete state they belong to) and stream it."""
    if not ts.size:
        return
    seg_t.append(ts)
    seg_y.append(ys)
    seg_state.append(controller.discrete_state())
    if callback is not None:
        for t, y in zip(ts, ys, strict=True):
            callback(float(t), y[:n].copy(), jumped)


def _progress(total: float):
    from tqdm import tqdm

    return tqdm(
        total=total,
        unit="s",
        delay=1.0,
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]",
    )


def _check_oracle(controller: PositionFeedbackController, oracle_velocity: bool) -> bool:
    """Whether to pass the true velocity: only to an oracle controller, only when asked."""
    wants = bool(getattr(controller, "uses_true_velocity", False))
    if wants and not oracle_velocity:
        raise ConfigurationError(
            f"{type(controller).__name__} uses the plant's true velocity: pass "
            "oracle_velocity=True to simulate it (as a reference, not a position-only controller)"
        )
    if oracle_velocity and not wants:
        raise ConfigurationError(
            f"oracle_velocity=True, but {type(controller).__name__} is a position-feedback "
            "controller and takes no velocity"
        )
    return wants


def _record(
    controller, plant, seg_t, seg_y, seg_state, jump_times, n, meas, oracle=False
) -> SimulationResult:
    """Evaluate the controller's outputs and the storage functions at every output sample."""
    saved = controller.discrete_state()
    cmodel = getattr(controller, "model", plant)
    traj = getattr(controller, "trajectory", None)
    nan_vec = np.full(n, np.nan)
    rows: dict[str, list] = {
        k: [] for k in ("t", "q", "qdot", "p", "p_hat", "phi", "u", "u_o", "q_d", "H_e")
    }
    for ts, ys, state in zip(seg_t, seg_y, seg_state, strict=True):
        controller.set_discrete_state(state)
        for t, y in zip(ts, ys, strict=True):
            q, v, x_c = y[:n], y[n : 2 * n], y[2 * n :]
            q_m = q + meas(t)
            if oracle:
                controller.observe_true_velocity(v)
            diag = controller.diagnostics(t, q_m, x_c)
            u = diag["u"] if "u" in diag else controller.evaluate(t, q_m, x_c)[0]
            rows["t"].append(t)
            rows["q"].append(q)
            rows["qdot"].append(v)
            # p = T(q)p0 = T⁻¹(q)q̇ (10), in the controller model's coordinates
            rows["p"].append(momentum_geometry(cmodel, q).T_inv @ v)
            rows["u"].append(u)
            rows["p_hat"].append(diag.get("p_hat", nan_vec))
            rows["u_o"].append(diag.get("u_o", np.zeros(n)))
            rows["H_e"].append(diag.get("H_e", np.nan))
            rows["q_d"].append(
                diag.get("q_d", traj.evaluate(t)[0] if traj is not None else nan_vec)
            )
            rows["phi"].append(state.get("phi", np.nan))
    controller.set_discrete_state(saved)
    arr = {k: np.array(v, dtype=np.float64) for k, v in rows.items()}
    p_tilde = arr["p_hat"] - arr["p"]
    H_o = 0.5 * np.einsum("ij,ij->i", p_tilde, p_tilde)  # (21)
    u_d = (
        nominal_input(cmodel, traj, arr["t"])
        if traj is not None
        else np.full_like(arr["q"], np.nan)
    )
    return SimulationResult(
        t=arr["t"],
        q=arr["q"],
        q_d=arr["q_d"],
        p=arr["p"],
        p_hat=arr["p_hat"],
        phi=arr["phi"],
        u=arr["u"],
        H_o=H_o,
        H_e=arr["H_e"],
        W=H_o + arr["H_e"],  # (40)
        qdot=arr["qdot"],
        u_o=arr["u_o"],
        u_d=u_d,
        jump_times=jump_times,
        joint_names=tuple(plant.joint_names),
        meta={},
    )
