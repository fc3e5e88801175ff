"""One sample of the second-order sampled-data step, :meth:`ISSTrackingController.step`.

:func:`advance_sample` carries out the scheme documented on
:meth:`~isstrack_pin.control.iss_controller.ISSTrackingController.step`: Heun's rule for the
observer
(19)–(20) over the last period, the jump rule at the sample, and the torque for the middle of
the coming hold period. With the compiled kernels (the ``fast`` extra) the arithmetic of a
sample is one kernel call, two at a sample with jumps (:mod:`isstrack_pin.kernels.sampled_step`);
the numpy path below (:func:`_numpy_heun`, :func:`_numpy_torque`) is the reference they are
tested against to 1e-12. :func:`warm_up_step` loads those kernels at ``reset``.
What the step needs besides the law (predicted geometry, stiffness number, errors) is in
:mod:`isstrack_pin.control.sampled_support`.
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector
from ..exceptions import ControllerError, SampledLoopStiffnessWarning
from ..geometry.momentum import MomentumGeometry, momentum_geometry
from ..interrupts import is_interrupt
from .sampled_support import (
    STIFFNESS_LIMIT,
    STIFFNESS_THRESHOLD,
    SampledStep,
    lambda_max_D,
    lambda_max_T,
    period_too_long,
    potential_hessian,
    predicted_geometry,
    stiffness_advice,
)

if TYPE_CHECKING:
    from .iss_controller import ISSTrackingController

__all__ = ["LoopMemory", "advance_sample", "warm_up_step"]

#: Samples with jumps at a stiffness above :data:`STIFFNESS_LIMIT` that count as a runaway.
_RUNAWAY_SAMPLES = 3


@dataclass
class LoopMemory:
    """What :func:`advance_sample` keeps between samples.

    Attributes:
        t: time of the last sample (s).
        delay: whole samples between a measurement and the step that receives it.
        xp_free: ẋ_p − G u at the last measurement, i.e. (20) without the torque.
        G: G(q) at the last measurement.
        y_e: ỹ_e (33) at the last measurement (G u_o = −ỹ_e, taken out of ``xp_free`` over
            a period whose torque was clipped).
        t_meas: time of the last measurement (s).
        times: the last ``delay + 1`` sample times; applied: the torques returned there;
            clipped: whether the torque limits clipped each of them (u_o suspended then).
        h: the last sample period (s).
        saturated_samples: samples clipped by the torque limits so far.
        warned: whether the stiffness warning was given.
        geometry: the momentum geometry at the last sample.
        runaway: samples with jumps since the stiffness passed :data:`STIFFNESS_LIMIT`.
        worst: the largest stiffness met since reset and the sample period it came with, so
            that a runaway found later (the observer state a long period left behind) still
            blames the period.
    """

    t: float
    delay: int = 0
    xp_free: Vector | None = None
    G: Matrix | None = None
    y_e: Vector | None = None
    t_meas: float | None = None
    times: deque = field(default_factory=deque)
    applied: deque = field(default_factory=deque)
    clipped: deque = field(default_factory=deque)
    h: float = 0.0
    saturated_samples: int = 0
    warned: bool = False
    geometry: MomentumGeometry | None = None
    runaway: int = 0
    worst: tuple[float, float] = (0.0, 0.0)


def _numpy_heun(ctrl, mem, g, t_m, q, x, u_held, h_m, suspend) -> Vector:
    """Heun over the last measurement interval: q linear, u held, u_o at each point (or, with
    ``suspend``, u_o = 0: G u_o = −ỹ_e is taken out of both slopes)."""
    f1 = mem.xp_free + mem.G @ u_held
    if suspend:
        f1 = f1 + mem.y_e
    x_pred = x + h_m * f1
    out_pred = ctrl.output(t_m, q, x_pred)
    f2 = out_pred.xp_dot + g.G @ (u_held - out_pred.u)
    if suspend:
        f2 = f2 + out_pred.y_e
    return x + 0.5 * h_m * (f1 + f2)


def _numpy_torque(ctrl, mem, g, t_m, q, x, tau, h_m) -> tuple:
    """(u at t_m + τ, ẋ_p − G u at the sample, G, q̇̂, ỹ_e at the sample) by the numpy path."""
    out = ctrl.output(t_m, q, x)
    qdot_hat = g.T @ out.p_hat
    u = out.u
    if tau > 0.0:
        dq = tau * qdot_hat
        x_mid = x + tau * out.xp_dot
        mode = ctrl.geometry_prediction
        if mode == "expand":
            dT = None
            if mem.geometry is not None and h_m > 0.0:  # ∂T⁻¹/∂q extrapolated linearly
                dT = g.dT_inv + (tau / h_m) * (g.dT_inv - mem.geometry.dT_inv)
            g_mid = predicted_geometry(g, dq, potential_hessian(ctrl.model, q), dT)
        elif mode == "exact":
            g_mid = momentum_geometry(ctrl.model, q + dq)
        else:
            g_mid = g
        u = ctrl.output(t_m + tau, q + dq, x_mid, geometry=g_mid).u
    return u, out.xp_dot - g.G @ out.u, g.G, qdot_hat, out.y_e


def _compiled_step(
    ctrl, mem, g, t_m, q, x, tau, h_m, heun, suspend=False, torque_only=False
) -> tuple:
    """Heun, the flow margin (20) and, when no jump is due, the torque in one kernel call:
    (x_p, margin, p̂, torque outputs or ``None``). With ``torque_only`` (after jumps), the
    torque outputs of :func:`_kernels.torque_kernel` at ``x``."""
    expand = ctrl.geometry_prediction == "expand"
    X_prev, U_prev_t, extrapolate = g.X, g.Ut, 0.0
    if expand and h_m > 0.0 and tau > 0.0 and mem.geometry is not None:
        X_prev, U_prev_t = _eigenbasis(mem.geometry)  # ∂T⁻¹/∂q extrapolated linearly
        extrapolate = tau / h_m
    Qd = ctrl.trajectory.evaluate_stacked(t_m, t_m + max(tau, 0.0))  # q_d, q̇_d, q̈_d twice
    n = q.shape[0]
    tm = g.terms
    if expand and tau > 0.0:  # ∂∇V/∂q: from the model terms when the model gave it
        H = ctrl._grad_V_jac(q) if tm.grad_V_jac is None else tm.grad_V_jac
    else:
        H = np.zeros((n, n))
    C, alpha, phi = ctrl._constants(tm), ctrl.gains.alpha, ctrl.phi
    mode = 0 if expand else 1
    if torque_only:
        return _kernels.torque_kernel(
            g.X, g.factors, g.U, C, tm.G0, q, x, phi, alpha, ctrl._undamped, ctrl._unit_input,
            Qd, tm.grad_V, H, X_prev, U_prev_t, extrapolate, tau, mode,
        )  # fmt: skip
    xp_free = x
    if heun:  # (20) without the torque at the last measurement; without G u_o if suspended
        xp_free = mem.xp_free + mem.y_e if suspend else mem.xp_free
    r = _kernels.step_kernel(
        g.X, g.factors, g.s, g.U, C, tm.G0, q, x, phi, ctrl.gains.kappa, alpha, ctrl._undamped,
        ctrl._unit_input, Qd, tm.grad_V, xp_free, mem.G if heun else g.T,
        mem.applied[0] if heun else x, h_m, heun, suspend, H, X_prev, U_prev_t, extrapolate,
        tau, mode,
    )  # fmt: skip
    return r[0], r[1], r[2], r[4:] if r[3] else None


def _eigenbasis(g: MomentumGeometry) -> tuple[np.ndarray, Matrix]:
    """(X, Uᵀ) of a geometry: X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U, formed from ∂T⁻¹/∂q when the geometry
    came from the numpy path (a sample where the compiled kernel declined M)."""
    if g.X is not None:
        return g.X, g.Ut
    return np.ascontiguousarray(g.Ut @ g.dT_inv @ g.U), g.Ut


def advance_sample(ctrl: ISSTrackingController, t: float, q_measured: ArrayLike) -> Vector:
    """The second-order sampled-data step of :meth:`ISSTrackingController.step` (see there)."""
    mem = ctrl._loop
    if mem is None:
        raise ControllerError("call reset(t0, q0) before step()")
    q = ctrl.model.check_configuration(q_measured, "q_measured")
    t = float(t)
    h = t - mem.t
    if not math.isfinite(t) or h < 0:
        raise ControllerError(f"step() needs increasing finite times: got t = {t} after {mem.t}")
    kappa, obs = ctrl.gains.kappa, ctrl.observer
    if h > 0.0:
        mem.h = h
    hp = mem.h
    if mem.times.maxlen != mem.delay + 1:
        d = mem.delay + 1
        mem.times, mem.applied, mem.clipped = deque(maxlen=d), deque(maxlen=d), deque(maxlen=d)
    mem.times.append(t)
    t_m = mem.times[0]  # when q was measured (``delay`` samples ago; the first sample before)
    h_m = 0.0 if mem.t_meas is None else t_m - mem.t_meas
    g = ctrl.geometry(q)
    x = ctrl.x_p
    heun = h_m > 0.0 and mem.xp_free is not None and len(mem.applied) == mem.applied.maxlen
    suspend = heun and mem.clipped[0]  # the torque held over the interval was clipped: u_o = 0
    compiled = g.X is not None and ctrl.geometry_prediction != "exact"
    # 1. Heun over the last measurement interval, then the flow margin (20) at the sample
    tau = (t - t_m) + 0.5 * hp  # the torque is for t + h/2, predicted from t_m (step 3)
    torque = None
    if compiled:
        x, margin, p_hat, torque = _compiled_step(ctrl, mem, g, t_m, q, x, tau, h_m, heun, suspend)
    else:
        if heun:
            x = _numpy_heun(ctrl, mem, g, t_m, q, x, mem.applied[0], h_m, suspend)
        margin = ctrl.flow_margin(t_m, q, x)
        p_hat = x + ctrl.phi * q
    # 2. jump rule (19) at the sample, repeated until strictly inside C
    jumps = 0
    if margin < 0.0 or not math.isfinite(margin):
        try:
            jumps = max(1, obs.jumps_to_flow_set(g, p_hat, ctrl.phi))
        except ControllerError as exc:
            z = hp * (ctrl.phi * lambda_max_T(g) + lambda_max_D(g))
            z, h_z = max((z, hp), mem.worst)
            if h_z > 0.0 and z > STIFFNESS_THRESHOLD:
                raise period_too_long(ctrl, g, h_z, z, "φ ran away") from exc
            raise
        ctrl.phi += jumps * kappa
        x = x - jumps * kappa * q
        margin = ctrl.flow_margin(t_m, q, x)
    ctrl.x_p = x
    # 3. torque for the middle of the coming hold period
    if compiled:
        if torque is None:  # after jumps: the law with the new (x_p, φ)
            torque = _compiled_step(ctrl, mem, g, t_m, q, x, tau, h_m, heun, torque_only=True)
        u, xp_free, G, qdot_hat, lam_D, y_e = torque
    else:
        u, xp_free, G, qdot_hat, y_e = _numpy_torque(ctrl, mem, g, t_m, q, x, tau, h_m)
        lam_D = 0.0 if ctrl._undamped else lambda_max_D(g)
    z = hp * (ctrl.phi / math.sqrt(g.eigenvalues[0]) + lam_D)  # the stiffness number
    mem.worst = max(mem.worst, (z, hp))
    if not np.isfinite(u).all():
        if z > STIFFNESS_THRESHOLD:
            raise period_too_long(ctrl, g, hp, z, "the torque is not finite")
        raise ControllerError(f"the control law returned a non-finite torque at t = {t:g} s")
    saturated = False
    lim = ctrl.torque_limits
    if lim is not None:
        saturated = bool(np.any(np.abs(u) > lim))
        if saturated:
            u = np.clip(u, -lim, lim)
            mem.saturated_samples += 1
    # runaway: z beyond Heun's limit while φ (which never decreases) keeps jumping
    mem.runaway = mem.runaway + (jumps > 0) if z > STIFFNESS_LIMIT else 0
    if mem.runaway >= _RUNAWAY_SAMPLES:
        raise period_too_long(ctrl, g, hp, z, f"φ = {ctrl.phi:.4g} still jumping")
    if z > STIFFNESS_THRESHOLD and not mem.warned:
        mem.warned = True
        warnings.warn(
            f"sample period h = {hp:g} s: the sampled-loop stiffness h·(φλ_max(T) + λ_max(D))"
            f" = {z:.3g} exceeds {STIFFNESS_THRESHOLD:g} (φ = {ctrl.phi:.4g}, λ_max(T) = "
            f"{lambda_max_T(g):.4g}, λ_max(D) = {lam_D:.4g}); the loop may diverge. "
            + stiffness_advice(kappa, g, hp, z),
            SampledLoopStiffnessWarning,
            stacklevel=3,
        )
    # (20) at this measurement without the torque: the held one is added over the interval
    mem.xp_free, mem.G, mem.y_e = xp_free, G, y_e
    mem.applied.append(u)
    mem.clipped.append(saturated)
    mem.t, mem.t_meas, mem.geometry = t, t_m, g
    ctrl.last = SampledStep(
        t=t,
        p_hat=p_hat,
        qdot_hat=qdot_hat,
        phi=ctrl.phi,
        jumps=jumps,
        flow_margin=margin,
        stiffness=z,
        u=u,
        saturated=saturated,
        saturated_samples=mem.saturated_samples,
    )
    return u.copy()


def warm_up_step(ctrl: ISSTrackingController, t0: float, q0: Vector) -> None:
    """Run the compiled step's kernels once on a scratch copy of the loop state (two samples
    and a torque after a jump), so that numba has loaded them before a real-time loop's
    first sample; the controller's observer state, loop memory and record are restored."""
    saved = (ctrl.x_p.copy(), ctrl.phi, ctrl._loop, ctrl.last)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ctrl._loop = mem = LoopMemory(t0)
            advance_sample(ctrl, t0, q0)
            advance_sample(ctrl, t0 + 1e-3, q0)
            g = ctrl.geometry(q0)
            _compiled_step(ctrl, mem, g, t0, q0, ctrl.x_p, 5e-4, 1e-3, True, torque_only=True)
    except Exception as exc:  # a scratch run: the first real sample raises instead
        if is_interrupt(exc):  # Ctrl-C inside numba's loading arrives as a SystemError
            raise
    finally:
        ctrl.x_p, ctrl.phi, ctrl._loop, ctrl.last = saved
