"""Fixed-step closed-loop simulation of a continuous-time controller (classical RK4).

For control laws whose right-hand side is discontinuous (the sliding mode of ref. [19]) an
adaptive solver shrinks its step at every switch: scipy's RK45 needs about 250 s for the
paper's 10 s run and Radau does not finish in 300 s. A fixed step bounds the cost
(10 s at h = 10⁻⁴ s is 4·10⁵ evaluations) while resolving the switching as long as the
relay's own oscillation period stays well above h. No events are located: a hybrid
controller's flow condition is checked after each step and its jump applied there.

The plant is the same as :func:`isstrack_pin.simulation.continuous.simulate`'s:
M(q)q̈ + C(q, q̇)q̇ + ∇V(q) = G0(q)u − D0(q)q̇ − δ_{p0}(t), integrated in (q, q̇, x_c) with the
plant model's forward dynamics; the controller sees only t and q + noise(t).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector, as_positive
from ..control.feedforward import nominal_input
from ..control.interface import PositionFeedbackController, reset_for_simulation
from ..exceptions import SimulationError
from ..interrupts import check_interrupt, sticky_interrupts
from ..models.base import RobotModel
from .result import SimulationResult
from .setup import RunSetup, default_plant

__all__ = ["simulate_fixed_step"]


def simulate_fixed_step(
    controller: PositionFeedbackController,
    *,
    q0: ArrayLike,
    p0: ArrayLike,
    t_span: tuple[float, float],
    step: float = 1e-4,
    plant: RobotModel | None = None,
    disturbance: Callable[[float], ArrayLike] | ArrayLike | None = None,
    noise: Callable[[float], ArrayLike] | None = None,
    controller_init: dict | None = None,
    t_eval: ArrayLike | None = None,
    sample_rate: float = 100.0,
    oracle_velocity: bool = False,
) -> SimulationResult:
    """Integrate plant + controller with RK4 at step ``step`` (s) and record at ``t_eval``.

    Steps are shortened to land exactly on every output time (default: a uniform grid at
    ``sample_rate`` Hz, always including t0 and t_end). Arguments as in
    :func:`~isstrack_pin.simulation.continuous.simulate`; the result has t, q, q̇, q_d, u and u_d
    (eq 57)
    filled (observer fields are NaN) and ``meta["n_steps"]``.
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
        continuous=True,
    )
    h = as_positive(step, "step")
    n, plant, oracle = setup.n, setup.plant_model, setup.oracle
    q0, p0, t0, t1 = setup.q0, setup.p0, setup.t0, setup.t1
    zero = np.zeros(n)
    delta = setup.disturbance or (lambda t: zero)
    meas = setup.noise or (lambda t: zero)
    if t_eval is None:
        grid = np.linspace(t0, t1, max(2, round((t1 - t0) * sample_rate) + 1))
    else:
        grid = np.unique(np.clip(np.asarray(t_eval, dtype=np.float64), t0, t1))
        grid = np.union1d(grid, [t0, t1])

    with sticky_interrupts():  # a Ctrl-C swallowed while numba compiles still stops the run
        v0 = np.linalg.solve(plant.mass_matrix(q0), p0)
        x0 = reset_for_simulation(controller, t0, q0 + meas(t0), dict(setup.controller_init))
        y = np.concatenate([q0, v0, np.asarray(x0, dtype=np.float64)])

        def rhs(t: float, y: Vector) -> Vector:
            q, v, x_c = y[:n], y[n : 2 * n], y[2 * n :]
            if oracle:
                controller.observe_true_velocity(v)
            u, xc_dot = controller.evaluate(t, q + meas(t), x_c)
            tau = plant.input_matrix(q) @ u - plant.damping_matrix(q) @ v - delta(t)
            return np.concatenate([v, plant.forward_dynamics(q, v, tau), xc_dot])

        rows_t, rows_y = [t0], [y.copy()]
        t, n_steps, wall = t0, 0, time.perf_counter()
        for t_next in grid[1:]:
            while t < t_next:
                check_interrupt()
                hk = min(h, t_next - t)
                if t_next - (t + hk) < 1e-12 * max(1.0, abs(t_next)):
                    hk = t_next - t
                k1 = rhs(t, y)
                k2 = rhs(t + 0.5 * hk, y + 0.5 * hk * k1)
                k3 = rhs(t + 0.5 * hk, y + 0.5 * hk * k2)
                k4 = rhs(t + hk, y + hk * k3)
                y = y + hk / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                t = t_next if hk == t_next - t else t + hk
                n_steps += 1
                if not np.all(np.isfinite(y)):
                    raise SimulationError(f"the state became non-finite near t = {t:.6g} s")
                if (
                    controller.is_hybrid
                    and controller.flow_margin(t, y[:n] + meas(t), y[2 * n :]) < 0
                ):
                    y[2 * n :], _ = controller.jump(t, y[:n] + meas(t), y[2 * n :])
            rows_t.append(t)
            rows_y.append(y.copy())
    wall = time.perf_counter() - wall
    return _result(setup, meas, np.array(rows_t), np.array(rows_y), wall, h, n_steps)


def _result(
    setup: RunSetup,
    meas: Callable[[float], Vector],
    ts: np.ndarray,
    ys: np.ndarray,
    wall: float,
    h: float,
    n_steps: int,
) -> SimulationResult:
    """The run at the output times ``ts`` (states ``ys``, rows [q, q̇, x_c]): u and q_d from
    the controller's diagnostics at the measured q, u_d (57) along the reference."""
    controller, plant, n, oracle = setup.controller, setup.plant_model, setup.n, setup.oracle
    traj = getattr(controller, "trajectory", None)
    us, qds = [], []
    for t, y in zip(ts, ys, strict=True):
        if oracle:
            controller.observe_true_velocity(y[n : 2 * n])
        diag = controller.diagnostics(t, y[:n] + meas(t), y[2 * n :])
        us.append(
            diag["u"] if "u" in diag else controller.evaluate(t, y[:n] + meas(t), y[2 * n :])[0]
        )
        qds.append(diag.get("q_d", traj.evaluate(t)[0] if traj is not None else np.full(n, np.nan)))
    N = ts.size
    nan_v, nan_s = np.full((N, n), np.nan), np.full(N, np.nan)
    u_d = (
        nominal_input(getattr(controller, "model", plant), traj, ts) if traj is not None else nan_v
    )
    result = SimulationResult(
        t=ts,
        q=ys[:, :n],
        q_d=np.array(qds),
        p=nan_v.copy(),
        p_hat=nan_v.copy(),
        phi=nan_s.copy(),
        u=np.array(us),
        H_o=nan_s.copy(),
        H_e=nan_s.copy(),
        W=nan_s.copy(),
        qdot=ys[:, n : 2 * n],
        u_o=np.zeros((N, n)),
        u_d=u_d,
        jump_times=np.zeros(0),
        joint_names=tuple(plant.joint_names),
        meta={},
    )
    result.meta.update(
        wall_time=wall,
        method=f"RK4, fixed step {h:g} s",
        step=h,
        n_steps=n_steps,
        t_span=[float(ts[0]), float(ts[-1])],
    )
    return result
