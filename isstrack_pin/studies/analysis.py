"""Stability analysis of the closed loop: dissipation rate (34)–(35), φ of (43), ISS bound (42),
storage functions (21), (33), (40) and the nominal input (57).

These use the plant's true momentum, so they belong to analysis, never to the controller.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector
from ..control.gains import TrackingGains
from ..geometry.momentum import momentum_factors
from ..models.base import RobotModel

__all__ = [
    "decay_rate",
    "dissipation_map",
    "dissipation_rate",
    "dissipation_rate_along",
    "iss_bound",
    "iss_bound_along",
]


def dissipation_rate(T: ArrayLike, D: ArrayLike | None, gains: TrackingGains) -> float:
    """2 λ_min(Q R_cl Q) / λ_max(Q) of eq (34), with Q, R_cl of eq (35).

    Args:
        T: T(q), shape (n, n) (a scalar for n = 1).
        D: D(q) = T D0 T, shape (n, n); ``None`` drops it (R_cl = diag(αT, K_d), Figure 1).
        gains: α, K_p, K_d (κ is not used).
    """
    T = np.atleast_2d(np.asarray(T, dtype=np.float64))
    n = T.shape[0]
    Dm = np.zeros((n, n)) if D is None else np.atleast_2d(np.asarray(D, dtype=np.float64))
    Q = gains.Q()
    R = np.block([[gains.alpha * T, np.zeros((n, n))], [np.zeros((n, n)), Dm + gains.K_d]])
    QRQ = Q @ R @ Q
    lam_min = float(np.linalg.eigvalsh(0.5 * (QRQ + QRQ.T))[0])
    lam_max = float(np.linalg.eigvalsh(Q)[-1])
    return 2.0 * lam_min / lam_max


def dissipation_rate_along(
    model: RobotModel, qs: ArrayLike, gains: TrackingGains, include_D: bool = True
) -> Vector:
    """The rate (34) at each configuration of ``qs`` (shape (N, n)), shape (N,).

    Batched: one stacked eigendecomposition of the M(q) and one of the Q R_cl Q."""
    return _rates_and_mass_eigenvalues(model, qs, gains, include_D)[0]


def _rates_and_mass_eigenvalues(
    model: RobotModel, qs: ArrayLike, gains: TrackingGains, include_D: bool = True
) -> tuple[Vector, np.ndarray]:
    """:func:`dissipation_rate_along` and the eigenvalues of M at the same rows (N, n)."""
    qs = np.atleast_2d(np.asarray(qs, dtype=np.float64))
    T, D, lam_M = _mass_roots(model, qs, include_D)
    n = qs.shape[1]
    Q = gains.Q()
    R = np.zeros((len(qs), 2 * n, 2 * n))
    R[:, :n, :n] = gains.alpha * T
    R[:, n:, n:] = D + gains.K_d
    QRQ = Q @ R @ Q
    lam_min = np.linalg.eigvalsh(0.5 * (QRQ + QRQ.swapaxes(-1, -2)))[:, 0]
    return 2.0 * lam_min / float(np.linalg.eigvalsh(Q)[-1]), lam_M


def _mass_roots(
    model: RobotModel, qs: np.ndarray, include_D: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """T(q), D(q) = T D0 T (zeros without ``include_D``) and the eigenvalues of M(q) at the
    rows of ``qs``, stacked."""
    for q in qs:
        model.check_configuration(q)
    M = np.stack([model.mass_matrix(q) for q in qs])
    lam, _, _, T, _, _ = momentum_factors(M, q=qs)  # T = M^{-1/2} (8), the one plain home
    if include_D:
        constant = model.constant_input_and_damping()
        D0 = (
            constant[1] if constant is not None else np.stack([model.damping_matrix(q) for q in qs])
        )
        D = T @ D0 @ T
    else:
        D = np.zeros_like(T)
    return T, D, lam


def dissipation_map(
    alphas: ArrayLike, K_ps: ArrayLike, K_d: float = 10.0, T: float = 1.0, D: float | None = None
) -> Matrix:
    """The scalar (n = 1) rate of Figure 1 on a grid: shape (len(K_ps), len(alphas)).

    ``D=None`` drops the damping term (R_cl = diag(αT, K_d)), as the paper's printed value
    0.7294 at α = 0.1, K_p = 6, K_d = 10 requires.
    """
    out = np.empty((len(np.atleast_1d(K_ps)), len(np.atleast_1d(alphas))))
    for i, kp in enumerate(np.atleast_1d(K_ps)):
        for j, a in enumerate(np.atleast_1d(alphas)):
            gains = TrackingGains.create(1, float(a), float(kp), K_d, 1.0)
            out[i, j] = dissipation_rate([[T]], None if D is None else [[D]], gains)
    return out


def decay_rate(kappa: float, rate: float) -> float:
    """φ = min{κ, 2λ_min(QR_clQ)/λ_max(Q)} of eq (43) (``rate`` already includes the 2)."""
    return min(float(kappa), float(rate))


def iss_bound(
    t: ArrayLike, W0: float, kappa: float, rate: float, m_min: float, gamma: float
) -> Vector:
    """The ISS bound (42): W(t) ≤ W(0)e^{−φt} + γ²/(2 m̲ κ φ), shape like ``t``.

    Args:
        t: times since the start in s.
        W0: W at the start.
        kappa: observer gain κ.
        rate: the worst dissipation rate (34) met along the run.
        m_min: m̲, the smallest eigenvalue of M met along the run (eq 2).
        gamma: γ = sup ‖δ_{p0}‖ (eq 3).
    """
    phi = decay_rate(kappa, rate)
    t = np.asarray(t, dtype=np.float64)
    return W0 * np.exp(-phi * t) + gamma**2 / (2.0 * m_min * kappa * phi)


def iss_bound_along(
    result, model: RobotModel, gains: TrackingGains, gamma: float, stride: int = 5
) -> tuple[Vector, float, float]:
    """The bound (42) for a simulated run: (bound at result.t, worst rate, m̲).

    The worst dissipation rate (34) and m̲ are taken over every ``stride``-th sample of
    the run's configurations.
    """
    rates, lam_M = _rates_and_mass_eigenvalues(model, result.q[::stride], gains)
    m_min = float(lam_M[:, 0].min())  # (the eigenvalues of the same M's, ascending)
    rate = float(rates.min())
    bound = iss_bound(result.t - result.t[0], float(result.W[0]), gains.kappa, rate, m_min, gamma)
    return bound, rate, m_min
