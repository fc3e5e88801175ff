"""The second-order sampled-data form of the ISS controller (``ISSTrackingController.step``).

The scheme (documented in full on :meth:`~isstrack_pin.controller.ISSTrackingController.step`)
advances the observer (19)–(20) over each period by Heun's rule with q linear between the
samples and u held, applies the jump rule at the sample, and computes the torque for the
*middle* of the coming hold period from the observer's own prediction
q + (h/2)T p̂, x_p + (h/2)ẋ_p. This module holds what that needs besides the control law:

* :func:`predicted_geometry`: the momentum geometry at q + δq to first order about the
  sample (T⁻¹ + Σᵢ δqᵢ ∂T⁻¹/∂qᵢ, ∂T/∂qᵢ = −T (∂T⁻¹/∂qᵢ) T, ∇V + (∂∇V/∂q) δq), so that a step
  costs one model evaluation;
* :func:`potential_hessian`: ∂∇V/∂q (Pinocchio's ``computeGeneralizedGravityDerivatives``);
* :func:`sampled_stiffness`, :data:`STIFFNESS_THRESHOLD`, :data:`STIFFNESS_LIMIT`,
  :func:`max_stable_kappa`: the sampled-loop stiffness number h·(φλ_max(T) + λ_max(D)) and
  the κ advice;
* :class:`SampledStep`: the record ``ctrl.last`` of what a robot program logs;
* :func:`controller_torque_limits`: the optional output saturation.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._validation import Matrix, Vector
from .exceptions import ConfigurationError, ControllerError, IsstrackWarning
from .geometry import MomentumGeometry, momentum_geometry, symmetric_eigvalsh
from .models.base import RobotModel

if TYPE_CHECKING:
    from .controller import ISSTrackingController

__all__ = [
    "GEOMETRY_PREDICTIONS",
    "STIFFNESS_LIMIT",
    "STIFFNESS_THRESHOLD",
    "LoopMemory",
    "SampledLoopStiffnessWarning",
    "SampledPeriodTooLongError",
    "SampledStep",
    "advance_sample",
    "controller_torque_limits",
    "lambda_max_D",
    "lambda_max_T",
    "max_stable_kappa",
    "period_too_long",
    "potential_hessian",
    "predicted_geometry",
    "sampled_stiffness",
]

#: Warning threshold of the stiffness number z = h·(φλ_max(T) + λ_max(D)). The observer's
#: fastest error mode decays like e^{−z} per period; Heun's rule maps it to
#: R(z) = 1 − z + z²/2, which is monotone and well damped (R ≤ 0.5) up to z = 1 and only
#: marginally stable (|R| → 1) at z = 2, the real-axis limit of explicit second-order
#: Runge–Kutta. Beyond z = 1 the discrete observer stops resembling (19)–(20) (its fastest
#: mode is damped less per period than the continuous one would be) and the held torque adds
#: phase lag on top, so `step` warns there.
STIFFNESS_THRESHOLD = 1.0
#: Heun's real-axis stability limit: with z above it the fastest discrete mode grows
#: (|R(z)| > 1). φ never decreases, so a loop whose stiffness passes it while the observer keeps
#: jumping cannot recover; :class:`SampledPeriodTooLongError` is raised.
STIFFNESS_LIMIT = 2.0

#: ``geometry_prediction`` choices: first-order expansion about the sample (one model
#: evaluation per step), the model evaluated at the predicted configuration (two), or the
#: sample's geometry reused (no prediction of the geometry).
GEOMETRY_PREDICTIONS = ("expand", "exact", "sample")
#: Samples with jumps at a stiffness above :data:`STIFFNESS_LIMIT` that count as a runaway.
_RUNAWAY_SAMPLES = 3


class SampledLoopStiffnessWarning(IsstrackWarning):
    """The sampled-loop stiffness h·(φλ_max(T) + λ_max(D)) passed :data:`STIFFNESS_THRESHOLD`."""


class SampledPeriodTooLongError(ControllerError):
    """The sampled loop diverged because the sample period is too long for κ on this model."""


@dataclass(frozen=True)
class SampledStep:
    """What :meth:`ISSTrackingController.step` logs at one sample (``ctrl.last``), no recomputation.

    Attributes:
        t: sample time in s.
        p_hat: momentum estimate p̂ = x_p + φq (19) at the sample, after any jump, shape (n,).
        qdot_hat: velocity estimate q̇̂ = T(q)p̂ (rad/s or m/s), shape (n,).
        phi: observer gain φ after the jumps of this sample.
        jumps: number of jumps (19) applied at this sample.
        flow_margin: λ_min(φT − symm S̄(q, p̂)) − κ after the jumps (> 0 inside C).
        stiffness: h·(φλ_max(T) + λ_max(D)) with h the last sample period (0 at the first
            sample); compare with :data:`STIFFNESS_THRESHOLD`.
        u: the returned torque (after the optional saturation), shape (n,), N·m or N.
        saturated: whether a torque limit clipped u at this sample.
        saturated_samples: samples clipped since :meth:`reset`.
    """

    t: float
    p_hat: Vector
    qdot_hat: Vector
    phi: float
    jumps: int
    flow_margin: float
    stiffness: float
    u: Vector
    saturated: bool
    saturated_samples: int


def potential_hessian(model: RobotModel, q: Vector) -> Matrix:
    """∂∇V/∂q at q, shape (n, n): Pinocchio's gravity derivatives for URDF models, the chain
    rule for a reparametrized model, central differences of ∇V otherwise."""
    from .models.pinocchio_model import PinocchioModel
    from .models.reparametrize import ReparametrizedModel

    if isinstance(model, PinocchioModel):
        import pinocchio as pin

        return np.array(pin.computeGeneralizedGravityDerivatives(model.model, model.data, q))
    if isinstance(model, ReparametrizedModel):
        P = model.P
        return P.T @ potential_hessian(model.base, P @ q) @ P
    n = q.shape[0]
    eps = 1e-6 * max(1.0, float(np.max(np.abs(q))))
    H = np.empty((n, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = eps
        H[:, i] = (model.potential_gradient(q + dq) - model.potential_gradient(q - dq)) / (2 * eps)
    return 0.5 * (H + H.T)


def predicted_geometry(
    g: MomentumGeometry, dq: Vector, grad_V_jac: Matrix, dT_inv: np.ndarray | None = None
) -> MomentumGeometry:
    """The momentum geometry at q + δq to first order in δq, from the one at q.

    T⁻¹(q + δq) ≈ T⁻¹ + N, N = Σᵢ δqᵢ ∂T⁻¹/∂qᵢ; T(q + δq) ≈ T − T N T (since
    ∂T/∂qᵢ = −T (∂T⁻¹/∂qᵢ) T); ∇V(q + δq) ≈ ∇V + (∂∇V/∂q) δq; D = T D0 T and G = T G0 with
    the predicted T. ∂T⁻¹/∂q is ``dT_inv`` if given (the step extrapolates it linearly from
    the previous sample, as second derivatives of M are not at hand), else kept from q; M,
    D0, G0 and the eigenvalues are kept from q (constant D0, G0 for URDF models). Errors are
    O(‖δq‖²); with δq = (h/2)q̇̂ they are O(h²).
    """
    N = g.N(dq)
    T_inv = g.T_inv + N
    T = g.T - g.T @ N @ g.T
    terms = dataclasses.replace(g.terms, q=g.q + dq, grad_V=g.grad_V + grad_V_jac @ dq)
    # no eigenbasis (U, X): the law takes its numpy path with these T, T⁻¹, ∂T⁻¹/∂q
    return MomentumGeometry(terms, T, T_inv, g.dT_inv if dT_inv is None else dT_inv, g.eigenvalues)


def lambda_max_T(g: MomentumGeometry) -> float:
    """λ_max(T) = λ_min(M)^{-1/2} (eq 9) from the geometry's eigenvalues of M."""
    return 1.0 / math.sqrt(float(g.eigenvalues[0]))


def lambda_max_D(g: MomentumGeometry) -> float:
    """λ_max(D), D = T D0 T (eq 12); 0 without damping."""
    if not np.any(g.terms.D0):
        return 0.0
    return float(symmetric_eigvalsh(g.D)[-1])


def sampled_stiffness(g: MomentumGeometry, phi: float, h: float) -> float:
    """The sampled-loop stiffness number h·(φλ_max(T) + λ_max(D)) at one sample (dimensionless)."""
    return h * (phi * lambda_max_T(g) + lambda_max_D(g))


def max_stable_kappa(
    model: RobotModel,
    rate: float,
    *,
    threshold: float = STIFFNESS_THRESHOLD,
    configurations: ArrayLike | None = None,
    samples: int = 8,
    seed: int = 0,
) -> float:
    """The largest κ keeping the stiffness number under ``threshold`` at ``rate`` Hz, at rest.

    At rest (p̂ = 0) the flow set (20) needs φλ_min(T) > κ, and φ is a multiple of κ, so
    φ = jκ with j = ⌊√λ_max(M)⌋ + 1 (the initial gain of section 5.1). The stiffness
    h·(jκλ_max(T) + λ_max(D)) ≤ threshold gives κ ≤ (threshold/h − λ_max(D)) / (jλ_max(T)),
    taken as the worst over ``configurations`` (default: the neutral one and ``samples``
    random ones inside the joint limits, ±π where unbounded). Motion raises φ (S̄ grows with
    p̂), so keep a margin. Returns 0 when damping alone passes the threshold.
    """
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigurationError(f"the control rate must be positive, got {rate!r}")
    h = 1.0 / float(rate)
    if configurations is None:
        lo, hi = model.position_limits
        lo = np.where(np.isfinite(lo), lo, -np.pi)
        hi = np.where(np.isfinite(hi), hi, np.pi)
        rng = np.random.default_rng(seed)
        qs = [model.neutral()] + [rng.uniform(lo, hi) for _ in range(samples)]
    else:
        qs = list(np.atleast_2d(np.asarray(configurations, dtype=np.float64)))
    best = math.inf
    for q in qs:
        g = momentum_geometry(model, q)
        j = math.floor(math.sqrt(float(g.eigenvalues[-1]))) + 1
        best = min(best, (threshold / h - lambda_max_D(g)) / (j * lambda_max_T(g)))
    return max(0.0, best)


def controller_torque_limits(
    model: RobotModel,
    limits: ArrayLike | str | None,
    error: type[Exception] = ControllerError,
) -> Vector | None:
    """|u| limits, shape (n,) (N·m or N): None, ``"urdf"`` or numbers.

    ``"urdf"`` takes the URDF's ``<limit effort>``; a joint without a positive limit is an
    error (pass numbers then). Used for the controller's output saturation and, with
    ``error=ConfigurationError``, for the actuator limits of the sampled loop.
    """
    if limits is None:
        return None
    n = model.nv
    if isinstance(limits, str):
        if limits != "urdf":
            raise error(f"torque limits must be None, 'urdf' or numbers, got {limits!r}")
        effort = getattr(model, "effort_limits", None)
        if effort is None:
            raise error(
                f"{type(model).__name__} has no URDF effort limits; pass torque limits as numbers"
            )
        lim = np.array(effort, dtype=np.float64)
        bad = [model.joint_names[i] for i in np.flatnonzero(~(np.isfinite(lim) & (lim > 0)))]
        if bad:
            raise error(
                f"the URDF gives no positive effort limit for joint(s) {', '.join(bad)}; "
                "pass torque limits as numbers"
            )
        return lim
    try:
        lim = np.broadcast_to(np.asarray(limits, dtype=np.float64), (n,)).copy()
    except (TypeError, ValueError) as exc:
        raise error(f"torque limits must be {n} positive numbers: {exc}") from exc
    if not np.all(np.isfinite(lim) & (lim > 0)):
        raise error(f"torque limits must be finite and positive, got {limits!r}")
    return lim


@dataclass
class LoopMemory:
    """What :func:`advance_sample` keeps between samples.

    Attributes:
        t: time of the last sample (s).
        delay: whole samples between a measurement and the step that receives it.
        xp_free: ẋ_p − G u at the last measurement, i.e. (20) without the torque.
        G: G(q) at the last measurement.
        t_meas: time of the last measurement (s).
        times: the last ``delay + 1`` sample times; applied: the torques returned there.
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
    t_meas: float | None = None
    times: deque = dataclasses.field(default_factory=deque)
    applied: deque = dataclasses.field(default_factory=deque)
    h: float = 0.0
    saturated_samples: int = 0
    warned: bool = False
    geometry: MomentumGeometry | None = None
    runaway: int = 0
    worst: tuple[float, float] = (0.0, 0.0)


def _safe_kappa(kappa: float, g: MomentumGeometry, h: float, z: float) -> float:
    """The κ that brings the stiffness z to the threshold (φ ∝ κ at a given state)."""
    lam_D = lambda_max_D(g)
    return kappa * max(0.0, STIFFNESS_THRESHOLD - h * lam_D) / max(z - h * lam_D, 1e-300)


def period_too_long(
    ctrl: ISSTrackingController, g: MomentumGeometry, h: float, z: float, what: str
) -> SampledPeriodTooLongError:
    """The error for a loop that diverged at stiffness z > :data:`STIFFNESS_THRESHOLD`: it
    names the sample period, κ, λ_max(T) and the κ that keeps the stiffness under the
    threshold."""
    lam_T = lambda_max_T(g)
    safe = _safe_kappa(ctrl.gains.kappa, g, h, z)
    bound = STIFFNESS_LIMIT if z > STIFFNESS_LIMIT else STIFFNESS_THRESHOLD
    return SampledPeriodTooLongError(
        f"the sampled loop diverged ({what}): the sample period h = {h:g} s is too long for "
        f"κ = {ctrl.gains.kappa:g} on this model (λ_max(T) = {lam_T:.4g}, stiffness "
        f"h·(φλ_max(T) + λ_max(D)) = {z:.3g} > {bound:g}). Raise the control rate "
        f"or lower κ (≤ {safe:.3g} keeps the stiffness under {STIFFNESS_THRESHOLD:g})"
    )


def advance_sample(ctrl: ISSTrackingController, t: float, q_measured: ArrayLike) -> Vector:
    """The second-order sampled-data step of :meth:`ISSTrackingController.step` (see there)."""
    mem = ctrl._loop
    if mem is None:
        raise ControllerError("call reset(t0, q0) before step()")
    q = ctrl.model.check_configuration(q_measured, "q_measured")
    t = float(t)
    h = t - mem.t
    if not np.isfinite(t) or h < 0:
        raise ControllerError(f"step() needs increasing finite times: got t = {t} after {mem.t}")
    kappa, obs = ctrl.gains.kappa, ctrl.observer
    if h > 0.0:
        mem.h = h
    hp = mem.h
    if mem.times.maxlen != mem.delay + 1:
        mem.times, mem.applied = deque(maxlen=mem.delay + 1), deque(maxlen=mem.delay + 1)
    mem.times.append(t)
    t_m = mem.times[0]  # when q was measured (``delay`` samples ago; the first sample before)
    h_m = 0.0 if mem.t_meas is None else t_m - mem.t_meas
    g = ctrl.geometry(q)
    x = ctrl.x_p
    if h_m > 0.0 and mem.xp_free is not None and len(mem.applied) == mem.applied.maxlen:
        # 1. Heun over the last measurement interval: q linear, u held (the torque returned
        # at its start), u_o evaluated at each point
        u_int = mem.applied[0]
        f1 = mem.xp_free + mem.G @ u_int
        x_pred = x + h_m * f1
        out_pred = ctrl.output(t_m, q, x_pred)
        f2 = out_pred.xp_dot + g.G @ (u_int - out_pred.u)
        x = x + 0.5 * h_m * (f1 + f2)
    # 2. jump rule (19) at the sample, repeated until strictly inside C
    p_hat = x + ctrl.phi * q
    margin = ctrl.flow_margin(t_m, q, x)
    jumps = 0
    if margin < 0.0 or not np.isfinite(margin):
        try:
            jumps = max(1, obs.jumps_to_flow_set(g, p_hat, ctrl.phi))
        except ControllerError as exc:
            z, h_z = max((sampled_stiffness(g, ctrl.phi, hp), hp), mem.worst)
            if h_z > 0.0 and z > STIFFNESS_THRESHOLD:
                raise period_too_long(ctrl, g, h_z, z, "φ ran away") from exc
            raise
        ctrl.phi += jumps * kappa
        x = x - jumps * kappa * q
        margin = ctrl.flow_margin(t_m, q, x)
    ctrl.x_p = x
    z = sampled_stiffness(g, ctrl.phi, hp)
    mem.worst = max(mem.worst, (z, hp))
    # 3. torque for the middle of the coming hold period, t + h/2, predicted from t_m
    out = ctrl.output(t_m, q, x)
    qdot_hat = g.T @ p_hat
    tau = (t - t_m) + 0.5 * hp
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
    else:
        u = out.u
    if not np.all(np.isfinite(u)):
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
        lam_D = lambda_max_D(g)
        safe = _safe_kappa(kappa, g, hp, z)
        warnings.warn(
            f"sample period h = {hp:g} s: the sampled-loop stiffness h·(φλ_max(T) + λ_max(D))"
            f" = {z:.3g} exceeds {STIFFNESS_THRESHOLD:g} (φ = {ctrl.phi:.4g}, λ_max(T) = "
            f"{lambda_max_T(g):.4g}, λ_max(D) = {lam_D:.4g}); the loop may diverge. Keep "
            f"κ ≤ {safe:.3g} at this rate, or raise the rate",
            SampledLoopStiffnessWarning,
            stacklevel=3,
        )
    # (20) at this measurement without the torque: the held one is added over the interval
    mem.xp_free, mem.G = out.xp_dot - g.G @ out.u, g.G
    mem.applied.append(u)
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
