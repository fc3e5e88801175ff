"""Stability analysis: the dissipation rate (34)-(35), φ (43), the ISS bound (42)."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import momentum_geometry
from isstrack_pin.control.iss_controller import TrackingGains
from isstrack_pin.studies.analysis import (
    decay_rate,
    dissipation_map,
    dissipation_rate,
    dissipation_rate_along,
    iss_bound,
)

# Table 2
M1 = M2 = 3.0
L1 = L2 = 1.0
J1 = J2 = 3.0 / 12.0
D1 = D2 = 1.0
G = 9.8


def gains(alpha, kp, kd, n=1, kappa=1.0):
    return TrackingGains.create(n, alpha, kp, kd, kappa)


def sym2_eigs(a: float, b: float, c: float) -> tuple[float, float]:
    """Eigenvalues (min, max) of the symmetric 2x2 matrix [[a, b], [b, c]], by formula."""
    mid, rad = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    return mid - rad, mid + rad


def scalar_extremes(alpha: float, kp: float, kd: float, T: float = 1.0, D: float = 0.0):
    """(λ_min(Q R_cl Q), λ_max(Q)) for n = 1, with Q and R_cl of eq (35) written out."""
    q11, q12, q22 = kp, alpha * kp, 1.0 + alpha**2 * kp
    r1, r2 = alpha * T, D + kd
    # Q R Q for R = diag(r1, r2)
    a = r1 * q11**2 + r2 * q12**2
    b = r1 * q11 * q12 + r2 * q12 * q22
    c = r1 * q12**2 + r2 * q22**2
    return sym2_eigs(a, b, c)[0], sym2_eigs(q11, q12, q22)[1]


def scalar_rate(alpha: float, kp: float, kd: float, T: float = 1.0, D: float = 0.0) -> float:
    """2 λ_min(Q R_cl Q)/λ_max(Q) for n = 1."""
    lam_min, lam_max = scalar_extremes(alpha, kp, kd, T, D)
    return 2.0 * lam_min / lam_max


def numpy_rate(T, D, alpha, Kp, Kd):
    """The same quantity for any n, with numpy eigenvalues of hand-built Q and R_cl."""
    n = T.shape[0]
    Q = np.block([[Kp, alpha * Kp], [alpha * Kp, np.eye(n) + alpha**2 * Kp]])
    R = np.block([[alpha * T, np.zeros((n, n))], [np.zeros((n, n)), D + Kd]])
    QRQ = Q @ R @ Q
    return 2.0 * np.linalg.eigvalsh(0.5 * (QRQ + QRQ.T))[0] / np.linalg.eigvalsh(Q)[-1]


# ---- dissipation_rate --------------------------------------------------------------------
def test_printed_rate_0_7294_with_D_dropped():
    """Section 5.2: 2λ_min(QR_clQ)/λ_max(Q) = 0.7294 for T = 1, α = 0.1, K_p = 6, K_d = 10."""
    rate = dissipation_rate(1.0, None, gains(0.1, 6.0, 10.0))
    assert round(rate, 4) == 0.7294
    assert rate == pytest.approx(scalar_rate(0.1, 6.0, 10.0), rel=1e-12)


def test_rate_with_D_equal_one_is_0_7361():
    """Figure 1's caption says D = 1; that gives 0.7361, not the printed 0.7294."""
    rate = dissipation_rate([[1.0]], [[1.0]], gains(0.1, 6.0, 10.0))
    assert round(rate, 4) == 0.7361
    assert rate == pytest.approx(scalar_rate(0.1, 6.0, 10.0, D=1.0), rel=1e-12)


@pytest.mark.parametrize(
    "alpha, kp, kd, T, D",
    [
        (0.01, 0.1, 10.0, 1.0, 0.0),
        (0.5, 25.0, 10.0, 1.0, 0.0),
        (0.25, 3.0, 10.0, 1.0, 0.0),
        (0.18, 1.4, 0.3, 1.0, 0.0),  # section 5.4's second tuning
        (0.1, 6.0, 10.0, 0.7, 0.4),
        (0.3, 12.0, 2.0, 2.5, 1.5),
    ],
)
def test_scalar_rate_against_closed_form(alpha, kp, kd, T, D):
    rate = dissipation_rate([[T]], None if D == 0.0 else [[D]], gains(alpha, kp, kd))
    expected = scalar_rate(alpha, kp, kd, T=T, D=D)
    assert rate == pytest.approx(expected, rel=1e-10)
    assert rate == pytest.approx(
        numpy_rate(np.array([[T]]), np.array([[D]]), alpha, np.array([[kp]]), np.array([[kd]])),
        rel=1e-10,
    )
    assert rate > 0


def test_rate_does_not_depend_on_kappa():
    a = dissipation_rate(1.0, None, gains(0.1, 6.0, 10.0, kappa=0.3))
    b = dissipation_rate(1.0, None, gains(0.1, 6.0, 10.0, kappa=50.0))
    assert a == b


def test_diagonal_case_decouples_into_scalar_problems():
    """With T, D, K_p, K_d diagonal, QR_clQ and Q are per-joint 2x2 blocks after a permutation."""
    T = np.diag([0.8, 1.3])
    D = np.diag([0.5, 2.0])
    kp, kd = np.array([6.0, 2.0]), np.array([10.0, 4.0])
    rate = dissipation_rate(T, D, TrackingGains.create(2, 0.2, kp, kd, 1.0))
    ext = [scalar_extremes(0.2, kp[i], kd[i], T[i, i], D[i, i]) for i in range(2)]
    lam_min, lam_max = min(e[0] for e in ext), max(e[1] for e in ext)
    assert rate == pytest.approx(2 * lam_min / lam_max, rel=1e-10)


def test_matrix_rate_against_numpy_construction():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(3, 3))
    T = A @ A.T + 0.5 * np.eye(3)
    B = rng.normal(size=(3, 3))
    D = B @ B.T
    Kp = np.diag([6.0, 3.0, 9.0])
    Kd = np.array([[10.0, 1.0, 0.0], [1.0, 8.0, 0.5], [0.0, 0.5, 5.0]])
    rate = dissipation_rate(T, D, TrackingGains.create(3, 0.1, Kp, Kd, 1.0))
    assert rate == pytest.approx(numpy_rate(T, D, 0.1, Kp, Kd), rel=1e-10)
    # D ⪰ 0 only adds dissipation
    assert rate >= dissipation_rate(T, None, TrackingGains.create(3, 0.1, Kp, Kd, 1.0))


# ---- dissipation_map ---------------------------------------------------------------------
def test_dissipation_map_shape_and_entries():
    alphas = np.array([0.01, 0.1, 0.3])
    kps = np.array([0.1, 6.0, 12.0, 25.0])
    grid = dissipation_map(alphas, kps, K_d=10.0)
    assert grid.shape == (4, 3)
    for i, kp in enumerate(kps):
        for j, a in enumerate(alphas):
            assert grid[i, j] == pytest.approx(
                dissipation_rate(1.0, None, gains(a, kp, 10.0)), rel=1e-14
            )
            assert grid[i, j] == pytest.approx(scalar_rate(a, kp, 10.0), rel=1e-10)
    assert round(grid[1, 1], 4) == 0.7294


def test_dissipation_map_with_T_and_D():
    alphas, kps = [0.05, 0.2], [1.0, 4.0, 8.0]
    grid = dissipation_map(alphas, kps, K_d=3.0, T=0.6, D=1.0)
    assert grid.shape == (3, 2)
    for i, kp in enumerate(kps):
        for j, a in enumerate(alphas):
            assert grid[i, j] == pytest.approx(scalar_rate(a, kp, 3.0, T=0.6, D=1.0), rel=1e-10)


# ---- decay_rate and iss_bound ------------------------------------------------------------
@pytest.mark.parametrize(
    "kappa, rate, phi", [(5.0, 0.7294, 0.7294), (0.3, 0.7294, 0.3), (1.0, 1.0, 1.0)]
)
def test_decay_rate_is_min(kappa, rate, phi):
    assert decay_rate(kappa, rate) == phi


@pytest.mark.parametrize("kappa, rate", [(5.0, 0.7294), (0.3, 0.7294)])
def test_iss_bound_formula(kappa, rate):
    t = np.linspace(0.0, 10.0, 41)
    W0, m_min, gamma = 12.0, 0.38, np.sqrt(2.0)
    phi = min(kappa, rate)
    expected = W0 * np.exp(-phi * t) + gamma**2 / (2.0 * m_min * kappa * phi)
    bound = iss_bound(t, W0, kappa, rate, m_min, gamma)
    assert bound.shape == t.shape
    np.testing.assert_allclose(bound, expected, rtol=1e-14)
    # asymptote: γ²/(2 m̲ κ φ), decreasing with κ
    assert bound[-1] == pytest.approx(expected[-1], rel=1e-14)


def test_iss_bound_without_disturbance_is_exponential():
    t = np.array([0.0, 1.0, 2.0])
    np.testing.assert_allclose(
        iss_bound(t, 3.0, 5.0, 0.7, 0.4, 0.0), 3.0 * np.exp(-0.7 * t), rtol=1e-15
    )
    assert iss_bound(0.0, 3.0, 5.0, 0.7, 0.4, 0.0) == pytest.approx(3.0)


def test_iss_bound_attenuates_with_kappa():
    """κ in the denominator of (42): larger κ, smaller steady-state bound (section 5.3)."""
    tail = [float(iss_bound(100.0, 1.0, k, 0.7294, 0.38, np.sqrt(2))) for k in (1.0, 5.0, 10.0)]
    assert tail[0] > tail[1] > tail[2]
    assert tail[2] == pytest.approx(2.0 / (2 * 0.38 * 10.0 * 0.7294), rel=1e-12)


# ---- dissipation_rate_along ----------------------------------------------------------------
def test_dissipation_rate_along_paper_arm(get_model):
    arm = get_model("paper_arm")
    g = TrackingGains.create(2, 0.1, 6.0, 10.0, 1.0)
    qs = np.array([[0.0, 0.0], [0.8, 1.0], [-1.2, 0.3], [np.pi / 2, -np.pi / 2]])
    rates = dissipation_rate_along(arm, qs, g)
    assert rates.shape == (4,)
    assert np.all(rates > 0)
    for q, r in zip(qs, rates, strict=True):
        # T = M^{-1/2}, D = T D0 T, built here from M directly
        lam, U = np.linalg.eigh(arm.mass_matrix(q))
        T = (U / np.sqrt(lam)) @ U.T
        D = T @ arm.damping_matrix(q) @ T
        assert r == pytest.approx(numpy_rate(T, D, 0.1, g.K_p, g.K_d), rel=1e-10)
        assert r == pytest.approx(dissipation_rate(momentum_geometry(arm, q).T, D, g), rel=1e-10)
    without_D = dissipation_rate_along(arm, qs, g, include_D=False)
    assert np.all(without_D > 0)
    assert np.all(rates >= without_D)
    assert np.any(rates > without_D * (1 + 1e-6))
