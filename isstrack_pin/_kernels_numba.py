"""The numba kernels behind :mod:`isstrack_pin._kernels` (imported on first use only)."""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["flow_margin_kernel", "geometry_kernel", "law_kernel"]

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def geometry_kernel(M, dM):
    """(λ, U, T, T⁻¹, ∂T⁻¹/∂q) from M (n, n) and ∂M/∂q (n, n, n): (8) and (14)."""
    n = M.shape[0]
    lam, U = np.linalg.eigh(M)
    U = np.ascontiguousarray(U)
    Ut = np.ascontiguousarray(U.T)
    s = np.sqrt(lam)
    Us = np.empty((n, n))
    Ui = np.empty((n, n))
    for a in range(n):
        for k in range(n):
            Us[a, k] = U[a, k] * s[k]
            Ui[a, k] = U[a, k] / s[k]
    T = Ui @ Ut
    T_inv = Us @ Ut
    dT = np.empty((n, n, n))
    for i in range(n):
        X = Ut @ np.ascontiguousarray(dM[i]) @ U
        for a in range(n):
            for b in range(n):
                X[a, b] /= s[a] + s[b]
        dT[i] = U @ X @ Ut
    return lam, U, T, T_inv, dT


@_jit
def _mv(A, x):
    """A x by loops (no BLAS call overhead on the small matrices of a robot)."""
    n, m = A.shape
    out = np.zeros(n)
    for a in range(n):
        acc = 0.0
        for b in range(m):
            acc += A[a, b] * x[b]
        out[a] = acc
    return out


@_jit
def _mtv(A, x):
    """Aᵀ x by loops."""
    n, m = A.shape
    out = np.zeros(m)
    for a in range(n):
        xa = x[a]
        for b in range(m):
            out[b] += A[a, b] * xa
    return out


@_jit
def _A_T(dT, p):
    """A(q, p)ᵀ: row i is (∂T⁻¹/∂qᵢ) p."""
    n = p.shape[0]
    out = np.empty((n, n))
    for i in range(n):
        out[i] = _mv(dT[i], p)
    return out


@_jit
def flow_margin_kernel(T, dT, p_hat, phi, kappa):
    """λ_min(φT − symm S̄(q, p̂)) − κ (20), with S̄ = T [A(Tp̂)ᵀ − N(Tp̂)] (18)."""
    n = p_hat.shape[0]
    w = _mv(T, p_hat)
    R = _A_T(dT, w)
    for i in range(n):  # R − N(w), N(w) = Σᵢ wᵢ ∂T⁻¹/∂qᵢ
        R -= w[i] * dT[i]
    B = T @ R
    damping = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            damping[a, b] = phi * T[a, b] - 0.5 * (B[a, b] + B[b, a])
    return np.linalg.eigvalsh(damping)[0] - kappa


@_jit
def law_kernel(
    T,
    T_inv,
    dT,
    D0,
    G0_inv,
    grad_V,
    q,
    x_p,
    phi,
    qd,
    qd_dot,
    qd_ddot,
    alpha,
    K_p,
    K_d,
    undamped,
    unit_input,
):
    """The rearranged law of :meth:`ISSTrackingController._law`: (u, u_o, ẋ_p, p̂, p_d,
    q_e, p_e, ỹ_e, H̃_e), with D = T D0 T and G⁻¹ = G0⁻¹T⁻¹ (12) formed here."""
    n = q.shape[0]
    p_hat = x_p + phi * q
    p_d = _mv(T_inv, qd_dot)
    p_e = p_hat - p_d
    q_e = q - qd
    s = q_e + alpha * p_e
    z = _mv(K_p, s)
    grad_p = p_e + alpha * z
    w = _mv(T, p_hat)
    Ad_T = _A_T(dT, qd_dot)
    Ap_T = _A_T(dT, p_hat)
    K = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            K[a, b] = Ap_T[a, b] - Ap_T[b, a]
    SD = T @ K @ T
    if not undamped:
        SD -= T @ D0 @ T
    common = _mv(SD, grad_p) - _mv(T, z) - _mv(K_d, grad_p) + _mtv(Ad_T, w)
    common += _mv(T_inv, qd_ddot)
    xp_dot = common - phi * w
    force = common - _mv(SD, p_hat) + _mv(T, grad_V)
    y_e = _mv(T, _mv(Ad_T, grad_p) - z - phi * grad_p)
    if unit_input:
        u_o = -_mv(T_inv, y_e)
        u = _mv(T_inv, force + y_e)
    else:
        u_o = -_mv(G0_inv, _mv(T_inv, y_e))
        u = _mv(G0_inv, _mv(T_inv, force + y_e))
    H_e = 0.5 * (np.dot(p_e, p_e) + np.dot(s, z))
    return u, u_o, xp_dot, p_hat, p_d, q_e, p_e, y_e, H_e
