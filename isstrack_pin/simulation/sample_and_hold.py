"""The sampled control loop: a plant integrated between samples, a controller called once per
sample with what an encoder reads, the torque held over the period.

At every sample t_k = t0 + k/rate the plant's configuration is measured (Gaussian noise,
then quantisation to whole encoder counts, then a delay of whole samples), the controller's
:meth:`~isstrack_pin.control.interface.PositionFeedbackController.step` returns u_k, actuator limits
clip it, and the plant advances to t_{k+1} with u_k and δ_{p0}(t_k) held (zero-order hold).
This is the loop a 1 kHz robot or a physics engine runs;
:func:`~isstrack_pin.simulation.continuous.simulate`
is what it converges to as the rate grows.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import MAX_SAMPLES, Vector, as_positive, sample_count
from ..control.interface import PositionFeedbackController
from ..control.iss_controller import ISSTrackingController
from ..control.sampled_step import LOOP_STIFFNESS_THRESHOLD
from ..control.stiffness import STIFFNESS_THRESHOLD, loop_too_long, period_too_long
from ..control.torque_limits import controller_torque_limits
from ..exceptions import (
    ConfigurationError,
    SimulationError,
    SimulationInterrupted,
    TooManyJumpsError,
)
from ..interrupts import check_interrupt, is_interrupt, sticky_interrupts
from ..models.base import RobotModel
from ..plants import ModelPlant, Plant
from .encoder import Encoder
from .recording import storage_functions
from .result import SimulationResult
from .setup import RunSetup, default_plant

__all__ = ["actuator_limits", "simulate_sampled"]


def actuator_limits(model: RobotModel, limits: ArrayLike | str | None) -> Vector | None:
    """|u| limits of the actuators, shape (n,) (N·m or N): numbers, ``"urdf"`` (the URDF
    effort limits) or None; the same rule as the controller's ``torque_limits``."""
    return controller_torque_limits(model, limits, error=ConfigurationError)


def simulate_sampled(
    controller: PositionFeedbackController,
    *,
    q0: ArrayLike,
    p0: ArrayLike,
    t_span: tuple[float, float] = (0.0, 20.0),
    rate: float = 1000.0,
    plant: Plant | RobotModel | None = None,
    disturbance: Callable[[float], ArrayLike] | ArrayLike | None = None,
    encoder: Encoder | None = None,
    noise_std: ArrayLike | None = None,
    encoder_counts: int | None = None,
    delay: int = 0,
    torque_limits: ArrayLike | str | None = None,
    controller_init: dict | None = None,
    record_rate: float | None = None,
    oracle_velocity: bool = False,
    seed: int = 0,
    max_jumps: int = 10_000,
    max_samples: int | None = MAX_SAMPLES,
    progress: bool = False,
    callback: Callable[[float, Vector, bool], None] | None = None,
) -> SimulationResult:
    """Run the sampled loop and return the recorded samples.

    Args:
        controller: any position-feedback controller (its :meth:`step` is called per sample).
        q0: initial configuration, shape (n,).
        p0: initial canonical momentum M(q0)q̇(0), shape (n,).
        t_span: (t0, t_end) in s.
        rate: control rate in Hz (the period h = 1/rate).
        plant: a :class:`~isstrack_pin.plants.Plant` (e.g. ``MujocoPlant``), a
            :class:`RobotModel` (wrapped in an RK4 :class:`ModelPlant`), or None for the
            controller's own model.
        disturbance: δ_{p0} of eq (1), entering as −δ, held over each period: a vector or a
            function of t.
        encoder: the measurement chain; or give ``noise_std`` (rad), ``encoder_counts`` (per
            revolution) and ``delay`` (whole samples) with ``seed``.
        torque_limits: actuator limits on |u| applied at the plant: numbers, ``"urdf"``, None.
        controller_init: keyword arguments for ``controller.reset`` (e.g. ``p_hat0``).
        record_rate: samples recorded per second (default: every control sample).
        oracle_velocity: explicit opt-in passing the true q̇ to a controller with
            ``uses_true_velocity`` (the comparison's oracle) before each step.
        max_jumps: raise :class:`TooManyJumpsError` beyond this many observer jumps.
        max_samples: refuse a run of more control samples (rate × duration) than this, before
            it starts (:class:`ConfigurationError`); None for no bound.
        progress: a tqdm progress bar over the samples.
        callback: ``callback(t, q, jumped)`` at every recorded sample.

    Returns:
        A :class:`SimulationResult`: ``u`` is what the controller commanded, ``u_applied`` the
        torque held on the plant (after the limits); ``meta["saturated_samples"]`` counts the
        samples where a limit was active.
    """
    plant = _as_plant(default_plant(controller, plant))
    setup = RunSetup.validate(
        controller,
        plant.model,
        q0=q0,
        p0=p0,
        t_span=t_span,
        disturbance=disturbance,  # checked at t0; the plant's step checks each held value
        controller_init=controller_init,
        oracle_velocity=oracle_velocity,
        max_jumps=max_jumps,
    )
    n, t0, t1 = setup.n, setup.t0, setup.t1
    rate = as_positive(rate, "rate")
    h = 1.0 / rate
    n_steps = sample_count(t1 - t0, rate, max_samples, "control samples", "control rate")
    if n_steps < 1:
        raise ConfigurationError(f"t_span {t_span!r} is shorter than one period at {rate:g} Hz")
    if encoder is None:
        encoder = (
            Encoder.from_counts(n, encoder_counts, noise_std=noise_std, delay=delay, seed=seed)
            if encoder_counts is not None
            else Encoder(n, noise_std=noise_std, delay=delay, seed=seed)
        )
    elif noise_std is not None or encoder_counts is not None or delay:
        raise ConfigurationError("pass either encoder= or noise_std/encoder_counts/delay")
    limits = actuator_limits(plant.model, torque_limits)
    every = (
        1 if record_rate is None else max(1, round(rate / as_positive(record_rate, "record_rate")))
    )
    setup.warn_about_reference()
    traj = getattr(controller, "trajectory", None)

    rec = _Recorder(n)
    bar = None
    loop = _Loop(setup, plant, encoder, rec, h, every, limits, callback)
    with sticky_interrupts():  # a Ctrl-C swallowed while numba compiles still stops the run
        try:
            plant.reset(setup.q0, np.linalg.solve(plant.model.mass_matrix(setup.q0), setup.p0))
            # reset loads the step's kernels (numba compiles them on a first install)
            controller.reset(t0, encoder.read(plant.q), **setup.controller_init)
            bar = _progress(n_steps + 1) if progress else None
            wall = time.perf_counter()
            for k in range(n_steps + 1):
                check_interrupt()
                loop.sample(k, t0 + k * h, last=k == n_steps)
                if bar is not None:
                    bar.update(1)
        except (KeyboardInterrupt, Exception) as exc:  # Exception: see is_interrupt
            if not is_interrupt(exc):
                raise
            try:  # the samples so far; none if recording them fails too (a compile cut short)
                partial = rec.result(controller, plant, traj) if rec.rows["t"] else None
            except Exception:
                partial = None
            if partial is not None:
                partial.meta.update(partial=True, t_span=[t0, rec.rows["t"][-1]])
            raise SimulationInterrupted(
                f"interrupted at t = {rec.rows['t'][-1] if rec.rows['t'] else t0:.4g} s", partial
            ) from None
        finally:
            if bar is not None:
                bar.close()
    wall = time.perf_counter() - wall
    result = rec.result(controller, plant, traj)
    result.meta.update(
        wall_time=wall,
        t_span=[t0, t1],
        control_rate=rate,
        sampled=True,
        plant=type(plant).__name__,
        plant_integrator=getattr(plant, "integrator", None),
        saturated_samples=loop.saturated,
        encoder_resolution=None if encoder._res is None else encoder._res.tolist(),
        noise_std=None if encoder._std is None else encoder._std.tolist(),
        delay=int(encoder.delay),
    )
    return result


@dataclass
class _Loop:
    """The fixed pieces of one sampled run (the validated setup, the plant, the encoder, the
    recorder, the period h, every how many samples to record, the actuator limits, the
    callback) and its counters."""

    setup: RunSetup
    plant: Plant
    encoder: Encoder
    rec: _Recorder
    h: float
    every: int
    limits: Vector | None
    callback: Callable[[float, Vector, bool], None] | None
    jumps: int = 0
    saturated: int = 0

    def sample(self, k: int, t: float, last: bool) -> None:
        """Sample k at t: measure, step the controller, clip, record, hold u over the period."""
        ctrl, plant = self.setup.controller, self.plant
        q = plant.q
        if self.setup.oracle:
            ctrl.observe_true_velocity(plant.v)
        q_m = self.encoder.read(q)
        phi_before = ctrl.discrete_state().get("phi")
        u = np.asarray(ctrl.step(t, q_m), dtype=np.float64)
        if not np.all(np.isfinite(u)):
            raise SimulationError(
                f"the controller returned a non-finite input at t = {t:.6g} s "
                f"(sample period {self.h:g} s): the loop diverged"
            )
        jumps = _jumps(ctrl, phi_before)
        self.jumps += jumps
        if self.jumps > self.setup.max_jumps:
            raise TooManyJumpsError(
                f"more than max_jumps = {self.setup.max_jumps} observer jumps by t = {t:.6g} s"
            )
        u_applied = u if self.limits is None else np.clip(u, -self.limits, self.limits)
        self.saturated += int(self.limits is not None and np.any(np.abs(u) > self.limits))
        if k % self.every == 0 or last or jumps:
            self.rec.add(ctrl, t, q, plant.v, q_m, u, u_applied, jumps)
            if self.callback is not None:
                self.callback(t, q.copy(), jumps > 0)
        if not last:
            delta = self.setup.disturbance
            try:
                plant.step(u_applied, self.h, None if delta is None else delta(t))
                q_next = plant.q
                if not (np.all(np.isfinite(q_next)) and np.max(np.abs(q_next)) < DIVERGED_Q):
                    raise SimulationError(
                        f"the plant's configuration left |q| < {DIVERGED_Q:g} after "
                        f"t = {t:.6g} s (sample period {self.h:g} s): the loop diverged"
                    )
            except SimulationError as exc:  # the plant blew up: say why if the period is
                if not isinstance(ctrl, ISSTrackingController):
                    raise
                z = getattr(ctrl.last, "stiffness", 0.0)
                what = f"the plant's state became non-finite after t = {t:.6g} s"
                if z > STIFFNESS_THRESHOLD and ctrl.sampled.scheme == "heun":
                    raise period_too_long(ctrl, ctrl.geometry(q_m), self.h, z, what) from exc
                if getattr(ctrl.last, "loop_stiffness", 0.0) > LOOP_STIFFNESS_THRESHOLD:  # ζ
                    rates = ctrl.loop_rates(q_m)
                    if ctrl.sampled.scheme == "exponential":  # φ and D do not limit it
                        rates = rates._replace(observer=0.0, damping=0.0)
                    raise loop_too_long(rates, self.h, what) from exc
                raise


#: A joint coordinate beyond this (rad or m) means the loop diverged: no robot gets there.
DIVERGED_Q = 1e6


def _as_plant(plant: Plant | RobotModel) -> Plant:
    """A :class:`Plant` as it is, a model as an RK4 :class:`ModelPlant`."""
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, RobotModel):
        return ModelPlant(plant)
    raise ConfigurationError(f"plant must be a Plant or a RobotModel, got {type(plant).__name__}")


def _jumps(controller: PositionFeedbackController, phi_before) -> int:
    """Observer jumps the last step made (hybrid controllers report them in ``last``)."""
    last = getattr(controller, "last", None)
    if last is not None and hasattr(last, "jumps"):
        return int(last.jumps)
    kappa = getattr(getattr(controller, "gains", None), "kappa", None)
    phi_after = controller.discrete_state().get("phi")
    if kappa and phi_before is not None and phi_after is not None:
        return round((phi_after - phi_before) / kappa)
    return 0


def _progress(total: int):
    from tqdm import tqdm

    return tqdm(total=total, unit="sample", delay=1.0, mininterval=0.5)


class _Recorder:
    """Rows of the result at recorded samples (controller signals via ``diagnostics``)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "t",
                "q",
                "qdot",
                "q_m",
                "p_hat",
                "phi",
                "u",
                "u_applied",
                "u_o",
                "q_d",
                "H_e",
            )
        }
        self.jump_times: list[float] = []

    def add(self, controller, t, q, v, q_m, u, u_applied, jumps) -> None:
        r = self.rows
        diag = controller.diagnostics(t, q_m, controller.sampled_state)
        nan = np.full(self.n, np.nan)
        r["t"].append(t)
        r["q"].append(q)
        r["qdot"].append(v)
        r["q_m"].append(q_m)
        r["u"].append(u)
        r["u_applied"].append(u_applied)
        r["p_hat"].append(diag.get("p_hat", nan))
        r["u_o"].append(diag.get("u_o", np.zeros(self.n)))
        r["H_e"].append(diag.get("H_e", np.nan))
        r["q_d"].append(diag.get("q_d", nan))
        r["phi"].append(controller.discrete_state().get("phi", np.nan))
        self.jump_times.extend([t] * jumps)

    def result(self, controller, plant: Plant, traj) -> SimulationResult:
        a = {k: np.array(v, dtype=np.float64) for k, v in self.rows.items()}
        cmodel = getattr(controller, "model", plant.model)
        if traj is not None and np.isnan(a["q_d"]).all():
            a["q_d"] = np.array([traj.evaluate(t)[0] for t in a["t"]])
        # p = T(q)p0 = T⁻¹(q)q̇ (10), H_o, W and u_d, in the controller model's coordinates
        st = storage_functions(cmodel, traj, a["t"], a["q"], a["qdot"], a["p_hat"], a["H_e"])
        return SimulationResult(
            t=a["t"],
            q=a["q"],
            q_d=a["q_d"],
            p=st["p"],
            p_hat=a["p_hat"],
            phi=a["phi"],
            u=a["u"],
            H_o=st["H_o"],
            H_e=a["H_e"],
            W=st["W"],
            qdot=a["qdot"],
            u_o=a["u_o"],
            u_d=st["u_d"],
            jump_times=np.array(self.jump_times),
            joint_names=tuple(plant.joint_names),
            meta={},
            u_applied=a["u_applied"],
            q_measured=a["q_m"],
        )
