"""The numba kernels behind :mod:`isstrack_pin._kernels` (imported on first use only).

They work in M's eigenbasis: with M = U diag(s²) Uᵀ, the geometry keeps
X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U = (Uᵀ ∂M/∂qᵢ U) / (s_a + s_b) (eq 14 is diagonal there) and never
rotates it back, so the only O(n⁴) work is the two products per i of that rotation.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["congruence_kernel", "flow_margin_kernel", "geometry_kernel", "law_kernel"]

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")

#: Below this size, matrix products are loops (BLAS's per-call cost dominates there).
_SMALL = 16


@_jit
def _mm(A, B):
    """A @ B: loops for small matrices, BLAS above :data:`_SMALL`."""
    n, k = A.shape
    m = B.shape[1]
    if n > _SMALL or m > _SMALL:
        return A @ B
    out = np.zeros((n, m))
    for a in range(n):
        for c in range(k):
            x = A[a, c]
            for b in range(m):
                out[a, b] += x * B[c, b]
    return out


@_jit
def geometry_kernel(M, dM):
    """(λ, U, F, X) from M (n, n) and ∂M/∂q (n, n, n): (8) and (14) in M's eigenbasis, with
    the factors F = [Uᵀ, T, T⁻¹] stacked, shape (3, n, n), and X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U."""
    n = M.shape[0]
    lam, U = np.linalg.eigh(M)
    U = np.ascontiguousarray(U)
    F = np.empty((3, n, n))
    Ut = np.ascontiguousarray(U.T)
    F[0] = Ut
    s = np.sqrt(lam)
    Us = np.empty((n, n))
    Ui = np.empty((n, n))
    for a in range(n):
        for k in range(n):
            Us[a, k] = U[a, k] * s[k]
            Ui[a, k] = U[a, k] / s[k]
    F[1] = _mm(Ui, Ut)
    F[2] = _mm(Us, Ut)
    X = np.empty((n, n, n))
    for i in range(n):
        Xi = _mm(_mm(Ut, dM[i]), U)
        for a in range(n):
            for b in range(n):
                Xi[a, b] /= s[a] + s[b]
        X[i] = Xi
    return lam, U, F, X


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
def _R(X, p_eig):
    """R[i] = X[i] p̃: row i is Uᵀ (∂T⁻¹/∂qᵢ) p for p̃ = Uᵀ p."""
    n = p_eig.shape[0]
    out = np.empty((n, n))
    for i in range(n):
        out[i] = _mv(X[i], p_eig)
    return out


@_jit
def _N_eig(X, w):
    """Uᵀ N(w) U = Σᵢ wᵢ X[i] (w in the original coordinates)."""
    n = w.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        out += w[i] * X[i]
    return out


@_jit
def flow_margin_kernel(X, F, s, p_hat, phi, kappa):
    """λ_min(φT − symm S̄(q, p̂)) − κ (20) from its rotation by U, which has the same
    eigenvalues: Uᵀ(φT)U = φ diag(1/s), Uᵀ S̄ U = diag(1/s)[Uᵀ R(w) − Ñ(w)], w = Tp̂ (18).
    ``F`` = [Uᵀ, T, T⁻¹]."""
    n = p_hat.shape[0]
    Ut, T = F[0], F[1]
    w = _mv(T, p_hat)
    B = _mm(Ut, _R(X, _mv(Ut, w))) - _N_eig(X, w)
    damping = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            damping[a, b] = -0.5 * (B[a, b] / s[a] + B[b, a] / s[b])
        damping[a, a] += phi / s[a]
    return np.linalg.eigvalsh(damping)[0] - kappa


@_jit
def law_kernel(X, F, C, q, x_p, qd, qd_dot, qd_ddot, grad_V, phi, alpha, undamped, unit_input):
    """The rearranged law of :meth:`ISSTrackingController._law`, with ``F`` = [Uᵀ, T, T⁻¹]
    and ``C`` = [D0, G0⁻¹, K_p, K_d] stacked (D = T D0 T and G⁻¹ = G0⁻¹T⁻¹ (12) are formed
    here). Returns rows (u, u_o, ẋ_p, p̂, p_d, q_e, p_e, ỹ_e, [H̃_e, 0, …]), shape (9, n).

    A(q, p)ᵀ = R(p̃) Uᵀ, so S(q, p̂) = T (A(p̂)ᵀ − A(p̂)) T and the products with
    A(q, q̇_d) go through the eigenbasis without ∂T⁻¹/∂q itself."""
    n = q.shape[0]
    Ut, T, T_inv = F[0], F[1], F[2]
    D0, G0_inv, K_p, K_d = C[0], C[1], C[2], C[3]
    out = np.zeros((9, n))
    p_hat = x_p + phi * q
    p_d = _mv(T_inv, qd_dot)
    p_e = p_hat - p_d
    q_e = q - qd
    s = q_e + alpha * p_e
    z = _mv(K_p, s)
    grad_p = p_e + alpha * z
    w = _mv(T, p_hat)
    Rd = _R(X, _mv(Ut, qd_dot))  # A(q̇_d)ᵀ = Rd Uᵀ
    Ap_T = _mm(_R(X, _mv(Ut, p_hat)), Ut)  # A(p̂)ᵀ
    K = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            K[a, b] = Ap_T[a, b] - Ap_T[b, a]
    SD = _mm(_mm(T, K), T)
    if not undamped:
        SD -= _mm(_mm(T, D0), T)
    # A(q̇_d) w = U Rdᵀ w and A(q̇_d)ᵀ g = Rd Uᵀ g
    Ad_w = _mtv(Ut, _mtv(Rd, w))
    common = _mv(SD, grad_p) - _mv(T, z) - _mv(K_d, grad_p) + Ad_w + _mv(T_inv, qd_ddot)
    force = common - _mv(SD, p_hat) + _mv(T, grad_V)
    y_e = _mv(T, _mv(Rd, _mv(Ut, grad_p)) - z - phi * grad_p)
    if unit_input:
        out[1] = -_mv(T_inv, y_e)
        out[0] = _mv(T_inv, force + y_e)
    else:
        out[1] = -_mv(G0_inv, _mv(T_inv, y_e))
        out[0] = _mv(G0_inv, _mv(T_inv, force + y_e))
    out[2] = common - phi * w
    out[3] = p_hat
    out[4] = p_d
    out[5] = q_e
    out[6] = p_e
    out[7] = y_e
    out[8, 0] = 0.5 * (np.dot(p_e, p_e) + np.dot(s, z))
    return out


@_jit
def congruence_kernel(P, M, dM, grad_V):
    """The terms in coordinates θ with r = Pθ: (PᵀMP, ∂M_θ/∂θ, Pᵀ∇V), where
    ∂M_θ/∂θᵢ = Σⱼ Pⱼᵢ Pᵀ(∂M/∂rⱼ)P."""
    n = M.shape[0]
    Pt = np.ascontiguousarray(P.T)
    congruent = np.empty((n, n, n))
    for j in range(n):
        congruent[j] = _mm(_mm(Pt, dM[j]), P)
    dM_theta = np.zeros((n, n, n))
    for i in range(n):
        for j in range(n):
            dM_theta[i] += P[j, i] * congruent[j]
    return _mm(_mm(Pt, M), P), dM_theta, _mtv(P, grad_V)
