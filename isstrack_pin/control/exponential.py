"""The exponential (L-stable) parts of the sampled-data step: the observer update over a
period and the fast part of the held torque.

**The observer over a period** (19)–(20). Between two measurements q is linear in t and the
observer flow is ẋ_p = f(t, x_p) with its stiff linear part −L p̂, L = φT(q) + D(q)
(symmetric positive definite; p̂ = x_p + φq). Frozen at the sample's q, write
f(t, x) = −Lx + N(t, x). The exponential Runge–Kutta method ETD2RK (Cox and Matthews 2002)

    a  = e^{−hL} x + h φ₁(−hL) N(t, x)
    x⁺ = a + h φ₂(−hL) [N(t + h, a) − N(t, x)],    φ₁(−z) = (1 − e^{−z})/z,
                                                    φ₂(−z) = (z − 1 + e^{−z})/z²

is exact for the linear part whatever h, second order in h for smooth N (error ×¼ per halving
of h), and its factor on a mode of L alone is e^{−z}: ≤ 1 for every z = hλ(L) > 0 and → 0
as z → ∞ (L-stable), where Heun's 1 − z + z²/2 passes 1 at z = 2. L's eigenbasis is M's
(T = U diag(1/√λ) Uᵀ) when D0 = d·I (D = d M⁻¹, d = 0 without damping); with any other
damping it is one more symmetric eigendecomposition (:func:`stiff_basis`). The mid-period
state the torque is computed from is x + τẋ_p, where the φ-terms of dp̂/dt cancel
(q̇̂ = Tp̂), with the damping part −D∇_{p_e}H̃_e taken by implicit Euler over τ (explicitly it
overshoots once τλ_max(D) > 2).

**The held torque's fast part.** Through ỹ_e (33) the input G u of (29), (32), (39) holds
−φT∇_{p_e}H̃_e: the interconnection injects the observer gain into the plant's damping, and
u_o = −G⁻¹ỹ_e gives the observer the opposite +φT∇_{p_e}H̃_e. In continuous time the two
cancel in u + u_o; with u held and u_o evaluated along the period they do not, and the
observer's flow loses its −φTp̂ damping (its Jacobian in x_p then has eigenvalues of order
+φα²λ(TK_p): measured +45 1/s on Panda at κ = 5). With p̂ ≈ p this part alone makes, per mode
c = φ/√λᵢ of φT, the fast subsystem ṗ = −c p̂, dp̂/dt = −c(p̂ − p), i.e. (p, p̂)˙ = cA(p, p̂)
with A = [[0, −1], [1, −1]] (A³ = I: the eigenvalues are the cube roots e^{±2πi/3}). The torque
that reproduces it over a hold of length h is the average (1/h)∫ −c p̂ dt = −(1 − r(hc))/h p̂
from p = p̂, with r(z) = [e^{zA}(1, 1)ᵀ]₁ = e^{−z/2}(cos(√3z/2) − sin(√3z/2)/√3)
= 1 − z + z³/3! − z⁴/4! + z⁶/6! − …, bounded by 1/h as c → ∞ where the held c·p̂ is
not. The step replaces c by (1 − r(hc))/h in the held torque, and gives the observer's u_o
the same held +Φ_h∇_{p_e}H̃_e (Φ_h = U diag((1 − r(hc))/h) Uᵀ) in place of its live
+φT∇_{p_e}H̃_e, so that the observer sees the input the plant gets (the held u) and its stiff
part is exactly −Lp̂. :func:`fast_hold_weights` gives the difference
c − (1 − r(hc))/h = c(z²/6 − z³/24 + z⁵/6! − …): zero to second order, so the
small-h accuracy of the mid-period rule is kept.

On a 1-DOF linear model of the step (exact zero-order-hold plant) this observer update and
torque keep the spectral radius of one period below 1 for every z = hφλ_max(T) from 5e-3 to
1e5 and every h·λ_max(D) from 0 to 500, equal to Heun's at small z, where Heun and the plain
mid-period torque diverge beyond z ≈ 2 (``benchmarks/sampled_stability.py``); what still
limits the period is physical: the tracking gains through the hold
(:func:`~isstrack_pin.control.stiffness.loop_rates`). On the library's own loop the error
against the continuous one still halves per halving of h (the loop is first order overall,
as with Heun: the observer update is second order, tests/test_exponential.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import cast

import numpy as np

from .._validation import Matrix, Vector
from ..geometry.linalg import symmetric_eigh
from ..geometry.momentum import MomentumGeometry

__all__ = ["etd2_step", "etd_coefficients", "fast_hold_weights", "fast_mode_sum", "stiff_basis"]

#: Below this z the closed forms lose digits to cancellation: their Taylor series instead.
_SERIES_BELOW = 0.1


#: 1/(k + 1)! and 1/(k + 2)! for k = 0 … 7: the series of φ₁(−z) and φ₂(−z) below 0.1
_SERIES_1 = tuple(1.0 / math.factorial(k + 1) for k in range(8))
_SERIES_2 = tuple(1.0 / math.factorial(k + 2) for k in range(8))


def etd_coefficients(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e^{−z}, φ₁(−z), φ₂(−z)) elementwise for z ≥ 0 (shape of z): φ₁(−z) = (1 − e^{−z})/z,
    φ₂(−z) = (z − 1 + e^{−z})/z², by their series Σ (−z)ᵏ/(k + j)! (j = 1, 2; to k = 7,
    relative error < 1e-13) below z = 0.1."""
    return _etd_weights(np.asarray(z, dtype=np.float64), 1.0)


def _etd_weights(mu: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e^{−z}, h φ₁(−z), h φ₂(−z)) at z = hμ (:func:`etd_coefficients`; the h-scaled forms
    ETD2 multiplies by). A loop over Python floats: for the n ≤ a few dozen modes of a robot
    it costs a third of the dozen numpy calls (masks, ``where``, the powers' outer product)
    of the array form."""
    zs = mu.ravel().tolist()
    k = len(zs)
    out = [0.0] * (3 * k)  # e, hφ₁, hφ₂ one after the other: one array at the end
    a0, a1, a2, a3, a4, a5, a6, a7 = _SERIES_1
    b0, b1, b2, b3, b4, b5, b6, b7 = _SERIES_2
    for i, mi in enumerate(zs):
        zi = h * mi
        ei = math.exp(-zi)
        out[i] = ei
        if zi < _SERIES_BELOW:  # the series by Horner's rule in x = −z (inline: no calls)
            x = -zi
            s1 = a0 + x * (a1 + x * (a2 + x * (a3 + x * (a4 + x * (a5 + x * (a6 + x * a7))))))
            s2 = b0 + x * (b1 + x * (b2 + x * (b3 + x * (b4 + x * (b5 + x * (b6 + x * b7))))))
            out[k + i], out[2 * k + i] = h * s1, h * s2
        else:
            out[k + i], out[2 * k + i] = h * ((1.0 - ei) / zi), h * ((zi - 1.0 + ei) / (zi * zi))
    e, phi1, phi2 = np.array(out).reshape((3, *mu.shape))
    return e, phi1, phi2


_SQRT3 = math.sqrt(3.0)


def fast_mode_sum(z: float) -> float:
    """r(z) = [e^{zA}(1, 1)ᵀ]₁ for A = [[0, −1], [1, −1]]: p/p₀ of the fast subsystem after a
    time z/c from p = p̂ = p₀ (module docstring)."""
    wz = 0.5 * _SQRT3 * z
    return math.exp(-0.5 * z) * (math.cos(wz) - math.sin(wz) / _SQRT3)


def fast_hold_weights(c: np.ndarray, h: float) -> np.ndarray:
    """c − (1 − r(hc))/h elementwise (1/s), c of shape (n,): what the held torque takes off
    the fast damping c·∇_{p_e}H̃_e along each mode c = φ/√λᵢ of φT (module docstring);
    c(z²/6 − z³/24 + z⁵/720 − z⁶/5040) by the series below z = hc = 0.1 (a loop over
    Python floats, as :func:`etd_coefficients`)."""
    out = []
    for ci in np.asarray(c, dtype=np.float64).tolist():
        z = h * ci
        if z < _SERIES_BELOW:
            poly = 1.0 / 6.0 + z * (z * z * (1.0 / 720.0 - z / 5040.0) - 1.0 / 24.0)  # Horner
            out.append(ci * z * z * poly)
        else:
            out.append(ci - (1.0 - fast_mode_sum(z)) / h)
    return np.array(out)


def etd2_step(
    x: Vector,
    f1: Vector,
    flow_at_end: Callable[[Vector], Vector],
    mu: Vector,
    V: Matrix,
    Vt: Matrix,
    h: float,
) -> Vector:
    """One ETD2RK step of ẋ = f(t, x) = −Lx + N(t, x) over h (module docstring), with
    L = V diag(μ) Vᵀ, f1 = f(t, x) and ``flow_at_end(a)`` = f(t + h, a): shape (n,)."""
    e, h_phi1, h_phi2 = _etd_weights(mu, h)
    y = Vt.dot(x)
    n1 = Vt.dot(f1) + mu * y  # N = f + Lx, in L's eigenbasis
    a = e * y + h_phi1 * n1
    n2 = Vt.dot(flow_at_end(V.dot(a))) + mu * a
    return V.dot(a + h_phi2 * (n2 - n1))


def stiff_basis(
    g: MomentumGeometry, phi: float, damping_scale: float | None
) -> tuple[Vector, Matrix, Matrix]:
    """The eigendecomposition (μ, V, Vᵀ) of the observer's stiff part
    L = φT + D (20), shape (n,), (n, n), (n, n) (μ in no particular order).

    ``damping_scale``: d when D0 = d·I (0 when undamped), else ``None``. With D0 = d·I,
    D = T D0 T = d M⁻¹ (12) shares M's eigenbasis U: μ = φ/√λ + d/λ and no
    eigendecomposition is needed; otherwise L takes one symmetric eigendecomposition."""
    if damping_scale is not None:
        U, Ut = cast(Matrix, g.U), cast(Matrix, g.Ut)
        if damping_scale == 0.0:
            return phi / g.s, U, Ut
        return phi / g.s + damping_scale / g.eigenvalues, U, Ut
    mu, V = symmetric_eigh(phi * g.T + g.D)
    V = np.ascontiguousarray(V)
    return mu, V, np.ascontiguousarray(V.T)
