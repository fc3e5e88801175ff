"""The stiffness numbers of the sampled-data step and the advice they give.

The observer's fastest error mode decays at the rate φλ_max(T) + λ_max(D); the sampled step
advances it by Heun's rule over a period h, so z = h·(φλ_max(T) + λ_max(D)) decides whether
the discrete observer resembles (19)–(20). This module holds that number
(:func:`sampled_stiffness`), its thresholds, the κ and control rate that keep it small
(:func:`max_stable_kappa`, :func:`damping_rate`, :func:`stiffness_advice`) and the error of a
loop that diverged because of it (:func:`period_too_long`).

**The whole loop** (:func:`loop_rates`, :class:`LoopRates`). The torque is held over the
period, so every term of the law that acts on the momentum estimate acts on the plant
explicitly, like a forward-Euler step. Linearised about a state where p̂ ≈ p, with
∇_{p_e}H̃_e = p_e + αK_p(q_e + αp_e) (33), the input G u = force + ỹ_e of (29), (32), (39)
contains, along the fastest modes of T = M^{-1/2},

* −φT∇_{p_e}H̃_e from ỹ_e: rate φλ_max(T)(1 + α²λ_max(K_p)) (the interconnection (39) injects
  the observer gain φ into the plant's damping);
* −K_d∇_{p_e}H̃_e from (32): rate λ_max(K_d)(1 + α²λ_max(K_p));
* −2αTK_p p_e from the two T∇_{q_e}V_d terms: rate 2αλ_max(K_p)λ_max(T);
* −2TK_p q_e, the position stiffness: with q̇ = Tp it oscillates at
  ω = λ_max(T)√(2λ_max(K_p)), which a held torque resolves only while ωh is small;
* the model's damping D = T D0 T, compensated through the held torque: rate λ_max(D).

Their sum times h is the loop's stiffness number ζ. On a linear 1-DOF model of the step
(Heun observer, mid-period torque, exact zero-order hold) the spectral radius of one period
stays below 1 while the φ, K_d or α·K_p product alone stays below 1.85–1.99, and below
1.3–1.95 for α·K_p when the position stiffness adds ωh = 0.4–1.6; ζ ≤ 1 is the margin the
warning asks for. The sum ζ is not a bound on a real robot: the default loop on
example-robot-data's TIAGo dual diverges from ζ ≈ 0.96 (1.48 kHz; 1.43 at 1 kHz, its largest
term 1.06) and on its Kinova from ζ ≈ 1.0–1.06 (about 470 Hz), below the warning's threshold
on the largest term, while Panda's and Talos's loops hold to ζ ≈ 2.6–2.9 (measured 2026-12-18)
(``benchmarks/sampled_stability.py`` computes these thresholds; ``tests/test_stiffness.py``
runs the library's own loop on a 1-DOF robot across the limit for each gain). The
observer-only z is the first term without the α² factor plus the damping.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..exceptions import ConfigurationError, ControllerError, SampledPeriodTooLongError
from ..geometry.momentum import MomentumGeometry, momentum_geometry
from ..models.base import RobotModel

__all__ = [
    "STIFFNESS_LIMIT",
    "STIFFNESS_THRESHOLD",
    "LoopRates",
    "damping_rate",
    "gain_bounds",
    "loop_advice",
    "loop_ran_away",
    "loop_rates",
    "loop_too_long",
    "max_stable_kappa",
    "min_control_rate",
    "period_too_long",
    "rate_terms",
    "rates_at",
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


class LoopRates(NamedTuple):
    """The rates (1/s) at which the held torque acts on the fastest modes, by the gain
    responsible (see the module docstring); ``h · total`` is the loop's stiffness number ζ."""

    observer: float  # φλ_max(T)(1 + α²λ_max(K_p)): κ (φ is a multiple of κ)
    K_d: float  # λ_max(K_d)(1 + α²λ_max(K_p))
    alpha_K_p: float  # 2αλ_max(K_p)λ_max(T)
    K_p: float  # ω = λ_max(T)√(2λ_max(K_p)), the position loop's natural frequency
    damping: float  # λ_max(D), D = T D0 T (12)

    @property
    def total(self) -> float:
        return sum(self)  # (observer + K_d + α·K_p + K_p + damping, in this order)

    @property
    def tracking_total(self) -> float:
        """The tracking gains' part K_d + α·K_p + K_p: what limits the period once the
        observer and the damping are treated exactly (the exponential scheme)."""
        return self.K_d + self.alpha_K_p + self.K_p

    @property
    def dominant(self) -> str:
        """The name of the largest term: ``"observer"``, ``"K_d"``, ``"alpha_K_p"``, ``"K_p"``
        or ``"damping"``."""
        return max(self._fields, key=lambda name: getattr(self, name))


def gain_bounds(gains: Any) -> tuple[float, float, float]:
    """(α, λ_max(K_p), λ_max(K_d)) of a :class:`~isstrack_pin.control.gains.TrackingGains`."""
    return (
        float(gains.alpha),
        float(np.linalg.eigvalsh(gains.K_p)[-1]),
        float(np.linalg.eigvalsh(gains.K_d)[-1]),
    )


def loop_rates(
    g: MomentumGeometry, phi: float, bounds: tuple[float, float, float], lam_D: float
) -> LoopRates:
    """The :class:`LoopRates` at a sample: geometry g, observer gain φ, ``bounds`` =
    (α, λ_max(K_p), λ_max(K_d)) of :func:`gain_bounds` and λ_max(D) (0 if undamped)."""
    return rates_at(g.lambda_max_T, phi, bounds, lam_D)


def rates_at(
    lam_T: float, phi: float, bounds: tuple[float, float, float], lam_D: float
) -> LoopRates:
    """:func:`loop_rates` from λ_max(T) = λ_min(M)^{-1/2} (9) instead of the geometry."""
    return LoopRates(*rate_terms(lam_T, phi, bounds, lam_D))


def rate_terms(
    lam_T: float, phi: float, bounds: tuple[float, float, float], lam_D: float
) -> tuple[float, float, float, float, float]:
    """:func:`rates_at` as a plain tuple in :class:`LoopRates`' order (what a loop monitor
    needs at every sample, where building the named tuple costs more than the arithmetic);
    ``sum`` of it is :attr:`LoopRates.total`, to the last bit."""
    alpha, kp, kd = bounds
    shaping = 1.0 + alpha * alpha * kp
    return (
        phi * lam_T * shaping,
        kd * shaping,
        2.0 * alpha * kp * lam_T,
        lam_T * math.sqrt(2.0 * kp),
        lam_D,
    )


_GAIN_WORDS = {
    "observer": "the observer gain φ (lower κ)",
    "K_d": "K_d",
    "alpha_K_p": "α·K_p",
    "K_p": "K_p (the position loop's frequency λ_max(T)√(2λ_max(K_p)))",
    "damping": "the model's joint damping D0 (load the model with a smaller damping)",
}


def loop_advice(rates: LoopRates, h: float) -> str:
    """The sentence of the loop-stiffness warning: ζ, the term that dominates it and the rate
    that brings ζ under :data:`STIFFNESS_THRESHOLD`."""
    zeta = h * rates.total
    name = rates.dominant
    return (
        f"the whole-loop stiffness ζ = h·{rates.total:.4g} 1/s = {zeta:.3g} "
        f"(observer {h * rates.observer:.3g}, K_d {h * rates.K_d:.3g}, α·K_p "
        f"{h * rates.alpha_K_p:.3g}, K_p {h * rates.K_p:.3g}, damping {h * rates.damping:.3g}) "
        "is dominated by "
        f"{_GAIN_WORDS[name]}: raise the control rate to at least "
        f"{rates.total / STIFFNESS_THRESHOLD:.3g} Hz or lower that gain"
    )


def loop_too_long(rates: LoopRates, h: float, what: str) -> SampledPeriodTooLongError:
    """The error for a loop that diverged at a whole-loop stiffness ζ = h·rates.total above
    the threshold: it names the period, the gain that dominates ζ and the rate needed."""
    return SampledPeriodTooLongError(
        f"the sampled loop diverged ({what}) at the sample period h = {h:g} s: "
        + loop_advice(rates, h)
    )


def loop_ran_away(t: float, h: float, zeta: float, threshold: float) -> ControllerError:
    """The error for an observer whose φ ran away at time t in a running exponential loop
    whose ζ stayed under the warning's ``threshold`` (:func:`loop_too_long` speaks above it):
    the initial estimate was accepted samples earlier, so the usual cause is the loop's own
    divergence, which ζ does not always foresee (module docstring)."""
    return ControllerError(
        f"the observer gain φ ran away at t = {t:g} s (p̂ grew unreasonably large in a running "
        f"loop): the sampled loop most likely diverged at its sample period h = {h:g} s, "
        f"whose stiffness ζ = {zeta:.2f} is under the warning's threshold {threshold:g} (on "
        "some robots the loop diverges from ζ ≈ 1: TIAGo dual's from 0.96); try a shorter "
        "sample period or lower gains, and check that the measured q did not jump"
    )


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


def min_control_rate(
    model: RobotModel,
    gains: Any,
    *,
    threshold: float = 1.5,
    configurations: ArrayLike | None = None,
    samples: int = 8,
    seed: int = 0,
) -> tuple[float, str]:
    """The lowest control rate in Hz at which the largest tracking-gain term of
    :class:`LoopRates` (K_d, α·K_p, K_p; what limits the exponential scheme) times the period
    stays under ``threshold`` (the loop warning's, 1.5), the worst over the configurations of
    :func:`max_stable_kappa`, and the name of the term that sets it. ``gains`` is a
    :class:`~isstrack_pin.control.gains.TrackingGains`."""
    bounds = gain_bounds(gains)
    worst, name = 0.0, "K_d"
    for q in _rest_configurations(model, configurations, samples, seed):
        rates = loop_rates(momentum_geometry(model, q), 0.0, bounds, 0.0)
        terms = {"K_d": rates.K_d, "alpha_K_p": rates.alpha_K_p, "K_p": rates.K_p}
        top = max(terms, key=terms.__getitem__)
        if terms[top] > worst:
            worst, name = terms[top], top
    return worst / threshold, name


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
