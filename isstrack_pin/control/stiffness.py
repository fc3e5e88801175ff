"""The stiffness number of the sampled-data step and the advice it gives.

The observer's fastest error mode decays at the rate φλ_max(T) + λ_max(D); the sampled step
advances it by Heun's rule over a period h, so z = h·(φλ_max(T) + λ_max(D)) decides whether
the discrete observer resembles (19)–(20). This module holds that number
(:func:`sampled_stiffness`), its thresholds, the κ and control rate that keep it small
(:func:`max_stable_kappa`, :func:`damping_rate`, :func:`stiffness_advice`) and the error of a
loop that diverged because of it (:func:`period_too_long`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..exceptions import ConfigurationError, SampledPeriodTooLongError
from ..geometry.momentum import MomentumGeometry, momentum_geometry
from ..models.base import RobotModel

__all__ = [
    "STIFFNESS_LIMIT",
    "STIFFNESS_THRESHOLD",
    "damping_rate",
    "max_stable_kappa",
    "period_too_long",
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


def sampled_stiffness(g: MomentumGeometry, phi: float, h: float) -> float:
    """The sampled-loop stiffness number h·(φλ_max(T) + λ_max(D)) at one sample (dimensionless)."""
    return h * (phi * g.lambda_max_T + g.lambda_max_D)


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
        best = min(best, (threshold / h - g.lambda_max_D) / (j * g.lambda_max_T))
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
        momentum_geometry(model, q).lambda_max_D / threshold
        for q in _rest_configurations(model, configurations, samples, seed)
    )


def _safe_kappa(kappa: float, g: MomentumGeometry, h: float, z: float) -> float:
    """The κ that brings the stiffness z to the threshold (φ ∝ κ at a given state)."""
    lam_D = g.lambda_max_D
    return kappa * max(0.0, STIFFNESS_THRESHOLD - h * lam_D) / max(z - h * lam_D, 1e-300)


def stiffness_advice(kappa: float, g: MomentumGeometry, h: float, z: float) -> str:
    """What brings the stiffness z = h·(φλ_max(T) + λ_max(D)) under :data:`STIFFNESS_THRESHOLD`
    (a sentence): the control rate that does at this φ and the largest κ that does at this
    rate, or, when the joint damping alone passes the threshold (D0 large against a small
    inertia, as in some third-party URDFs), the rate the damping needs or a smaller damping."""
    lam_D = g.lambda_max_D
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
    kappa: float | Any, g: MomentumGeometry, h: float, z: float, what: str
) -> SampledPeriodTooLongError:
    """The error for a loop that diverged at stiffness z > :data:`STIFFNESS_THRESHOLD`: it
    names the sample period, κ, λ_max(T) and what brings the stiffness under the threshold
    (:func:`stiffness_advice`). ``kappa`` is κ, or a controller (its ``gains.kappa``)."""
    if not isinstance(kappa, (int, float)):
        kappa = kappa.gains.kappa
    bound = STIFFNESS_LIMIT if z > STIFFNESS_LIMIT else STIFFNESS_THRESHOLD
    return SampledPeriodTooLongError(
        f"the sampled loop diverged ({what}): the sample period h = {h:g} s is too long for "
        f"κ = {kappa:g} on this model (λ_max(T) = {g.lambda_max_T:.4g}, stiffness "
        f"h·(φλ_max(T) + λ_max(D)) = {z:.3g} > {bound:g}). " + stiffness_advice(kappa, g, h, z)
    )
