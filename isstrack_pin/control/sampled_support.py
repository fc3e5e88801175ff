"""What the second-order sampled-data step of the ISS controller needs besides the law.

The scheme (documented in full on
:meth:`~isstrack_pin.control.iss_controller.ISSTrackingController.step`,
carried out by :mod:`isstrack_pin.control.sampled_step`) advances the observer (19)–(20) over each
period by Heun's rule with q linear between the
samples and u held, applies the jump rule at the sample, and computes the torque for the
*middle* of the coming hold period from the observer's own prediction
q + (h/2)T p̂, x_p + (h/2)ẋ_p. This module holds:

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
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector
from ..exceptions import (
    ConfigurationError,
    ControllerError,
    SampledPeriodTooLongError,
)
from ..geometry.momentum import MomentumGeometry, momentum_geometry, symmetric_eigvalsh
from ..models.base import RobotModel
from ..models.pinocchio_model import PinocchioModel
from ..models.reparametrize import ReparametrizedModel

if TYPE_CHECKING:
    from .iss_controller import ISSTrackingController

__all__ = [
    "GEOMETRY_PREDICTIONS",
    "STIFFNESS_LIMIT",
    "STIFFNESS_THRESHOLD",
    "SampledStep",
    "controller_torque_limits",
    "damping_rate",
    "lambda_max_D",
    "lambda_max_T",
    "max_stable_kappa",
    "period_too_long",
    "potential_hessian",
    "potential_hessian_function",
    "predicted_geometry",
    "sampled_stiffness",
    "stiffness_advice",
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


class SampledStep(NamedTuple):
    """What :meth:`ISSTrackingController.step` logs at one sample (``ctrl.last``), no recomputation.

    An immutable record, new at each sample (a named tuple: a frozen dataclass would cost a
    robot loop over a microsecond per sample to build).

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
        saturated: whether a torque limit clipped u at this sample (u_o (39) is then
            suspended over the period it is held: docs/saturation.md).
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
    return potential_hessian_function(model)(q)


def potential_hessian_function(model: RobotModel) -> Callable[[Vector], Matrix]:
    """q ↦ ∂∇V/∂q for ``model``: the dispatch of :func:`potential_hessian` done once, for
    the sampled step's hot path (a picklable object, as controllers are pickled for sweeps)."""
    return _PotentialHessian(model)


class _PotentialHessian:
    """∂∇V/∂q of one model (see :func:`potential_hessian`)."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.base = None
        self.pinocchio = isinstance(model, PinocchioModel)
        if isinstance(model, ReparametrizedModel):
            self.base = _PotentialHessian(model.base)

    def __call__(self, q: Vector) -> Matrix:
        model = self.model
        if self.pinocchio:
            return np.array(pin.computeGeneralizedGravityDerivatives(model.model, model.data, q))
        if self.base is not None:
            P = model.P
            return model._PT @ self.base(P @ q) @ P
        return _finite_difference_hessian(model, q)


def _finite_difference_hessian(model: RobotModel, q: Vector) -> Matrix:
    """Central differences of ∇V, symmetrised."""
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
    terms = dataclasses.replace(
        g.terms, q=g.q + dq, grad_V=g.grad_V + grad_V_jac @ dq, grad_V_jac=None
    )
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


def _rest_configurations(
    model: RobotModel, configurations: ArrayLike | None, samples: int, seed: int
) -> list[Vector]:
    """``configurations``, or the neutral one and ``samples`` random ones inside the joint
    limits (±π where unbounded)."""
    if configurations is not None:
        return list(np.atleast_2d(np.asarray(configurations, dtype=np.float64)))
    lo, hi = model.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(seed)
    return [model.neutral()] + [rng.uniform(lo, hi) for _ in range(samples)]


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
    p̂), so keep a margin. Returns 0 when damping alone passes the threshold (see
    :func:`damping_rate`).
    """
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigurationError(f"the control rate must be positive, got {rate!r}")
    h = 1.0 / float(rate)
    best = math.inf
    for q in _rest_configurations(model, configurations, samples, seed):
        g = momentum_geometry(model, q)
        j = math.floor(math.sqrt(float(g.eigenvalues[-1]))) + 1
        best = min(best, (threshold / h - lambda_max_D(g)) / (j * lambda_max_T(g)))
    return max(0.0, best)


def damping_rate(
    model: RobotModel,
    *,
    threshold: float = STIFFNESS_THRESHOLD,
    configurations: ArrayLike | None = None,
    samples: int = 8,
    seed: int = 0,
) -> float:
    """The control rate in Hz below which the joint damping alone passes ``threshold``:
    λ_max(D)/threshold (D = T D0 T, eq 12), the worst over the configurations of
    :func:`max_stable_kappa`. Above it some κ > 0 is safe; 0 for an undamped model."""
    return max(
        lambda_max_D(momentum_geometry(model, q)) / threshold
        for q in _rest_configurations(model, configurations, samples, seed)
    )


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


def _safe_kappa(kappa: float, g: MomentumGeometry, h: float, z: float) -> float:
    """The κ that brings the stiffness z to the threshold (φ ∝ κ at a given state)."""
    lam_D = lambda_max_D(g)
    return kappa * max(0.0, STIFFNESS_THRESHOLD - h * lam_D) / max(z - h * lam_D, 1e-300)


def stiffness_advice(kappa: float, g: MomentumGeometry, h: float, z: float) -> str:
    """What brings the stiffness z = h·(φλ_max(T) + λ_max(D)) under :data:`STIFFNESS_THRESHOLD`
    (a sentence): the control rate that does at this φ and the largest κ that does at this
    rate, or, when the joint damping alone passes the threshold (D0 large against a small
    inertia, as in some third-party URDFs), the rate the damping needs or a smaller damping."""
    lam_D = lambda_max_D(g)
    if h * lam_D >= STIFFNESS_THRESHOLD:
        return (
            f"The joint damping alone gives h·λ_max(D) = {h * lam_D:.3g}, which no κ lowers: "
            f"raise the control rate well above {lam_D / STIFFNESS_THRESHOLD:.3g} Hz, or load "
            "the model with a smaller damping (load_robot(..., damping=...), or --damping)"
        )
    return (
        f"Raise the control rate to at least {z / (h * STIFFNESS_THRESHOLD):.3g} Hz, or lower "
        f"κ (≤ {_safe_kappa(kappa, g, h, z):.3g} keeps the stiffness under {STIFFNESS_THRESHOLD:g})"
    )


def period_too_long(
    ctrl: ISSTrackingController, g: MomentumGeometry, h: float, z: float, what: str
) -> SampledPeriodTooLongError:
    """The error for a loop that diverged at stiffness z > :data:`STIFFNESS_THRESHOLD`: it
    names the sample period, κ, λ_max(T) and what brings the stiffness under the threshold
    (:func:`stiffness_advice`)."""
    lam_T = lambda_max_T(g)
    bound = STIFFNESS_LIMIT if z > STIFFNESS_LIMIT else STIFFNESS_THRESHOLD
    return SampledPeriodTooLongError(
        f"the sampled loop diverged ({what}): the sample period h = {h:g} s is too long for "
        f"κ = {ctrl.gains.kappa:g} on this model (λ_max(T) = {lam_T:.4g}, stiffness "
        f"h·(φλ_max(T) + λ_max(D)) = {z:.3g} > {bound:g}). "
        + stiffness_advice(ctrl.gains.kappa, g, h, z)
    )
