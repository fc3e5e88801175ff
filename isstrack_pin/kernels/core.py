"""The numba kernels behind :mod:`isstrack_pin.kernels` (imported on first use only).

They work in M's eigenbasis: with M = U diag(s²) Uᵀ, the geometry keeps
X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U = (Uᵀ ∂M/∂qᵢ U) / (s_a + s_b) (eq 14 is diagonal there) and never
rotates it back, so the only O(n⁴) work is the two products per i of that rotation.
"""

from __future__ import annotations

import numpy as np

from .cache import jit

__all__ = [
    "congruence_kernel",
    "flow_margin_kernel",
    "geometry_kernel",
    "law_kernel",
    "sinusoid_kernel",
]

#: numba.njit with the cache keyed on the version and every kernel file (:mod:`._kernel_cache`)
_jit = jit(nogil=True, error_model="numpy")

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
    """(λ, U, F, X, s) from M (n, n) and ∂M/∂q (n, n, n): (8) and (14) in M's eigenbasis,
    with the factors F = [Uᵀ, T, T⁻¹] stacked, shape (3, n, n), X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U and
    s = √λ. The rotation Uᵀ (∂M/∂qᵢ) U of all i is two matrix products (BLAS) for small n,
    two per i above :data:`_SMALL` (where the stacked operands would leave the cache)."""
    n = M.shape[0]
    lam, U0 = np.linalg.eigh(M)
    U = np.ascontiguousarray(U0)
    Ut = np.ascontiguousarray(U.T)
    s = np.sqrt(lam)
    F = np.empty((3, n, n))
    F[0] = Ut
    for a in range(n):  # T = U diag(1/s) Uᵀ and T⁻¹ = U diag(s) Uᵀ, symmetric
        for b in range(a, n):
            t1 = 0.0
            t2 = 0.0
            for k in range(n):
                x = U[a, k] * U[b, k]
                t1 += x / s[k]
                t2 += x * s[k]
            F[1, a, b] = t1
            F[1, b, a] = t1
            F[2, a, b] = t2
            F[2, b, a] = t2
    X = np.empty((n, n, n))
    if n > _SMALL:  # per i, on operands that stay in cache
        for i in range(n):
            Xi = _mm(_mm(Ut, dM[i]), U)
            for d in range(n):
                for c in range(n):
                    X[i, d, c] = Xi[d, c] / (s[d] + s[c])
        return lam, U, F, X, s
    B = np.dot(dM.reshape(n * n, n), U)  # B[i n + a, c] = (∂M/∂qᵢ U)[a, c]
    Bp = np.empty((n, n * n))
    for i in range(n):
        for a in range(n):
            for c in range(n):
                Bp[a, i * n + c] = B[i * n + a, c]
    Xr = np.dot(Ut, Bp)  # Xr[d, i n + c] = (Uᵀ ∂M/∂qᵢ U)[d, c]
    for i in range(n):
        for d in range(n):
            for c in range(n):
                X[i, d, c] = Xr[d, i * n + c] / (s[d] + s[c])
    return lam, U, F, X, s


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
def _mv_to(out, A, x):
    """out = A x, in place."""
    n, m = A.shape
    for a in range(n):
        acc = 0.0
        for b in range(m):
            acc += A[a, b] * x[b]
        out[a] = acc


@_jit
def _mtv_to(out, A, x):
    """out = Aᵀ x, in place."""
    n, m = A.shape
    out[:] = 0.0
    for a in range(n):
        xa = x[a]
        for b in range(m):
            out[b] += A[a, b] * xa


@_jit
def _mm_to(out, A, B):
    """out = A B, in place (loops for small matrices, BLAS above :data:`_SMALL`)."""
    n, k = A.shape
    m = B.shape[1]
    if n > _SMALL or m > _SMALL:
        out[:, :] = A @ B
        return
    out[:, :] = 0.0
    for a in range(n):
        for c in range(k):
            x = A[a, c]
            for b in range(m):
                out[a, b] += x * B[c, b]


@_jit
def _R_to(out, X, p_eig):
    """out[i] = X[i] p̃: row i is Uᵀ (∂T⁻¹/∂qᵢ) p for p̃ = Uᵀ p (one BLAS product above
    :data:`_SMALL`)."""
    n = p_eig.shape[0]
    if n > _SMALL:
        out[:, :] = np.dot(X.reshape(n * n, n), p_eig).reshape(n, n)
        return
    for i in range(n):
        _mv_to(out[i], X[i], p_eig)


#: Scratch sizes of :func:`law_to` (vectors, matrices) and :func:`flow_margin_to`.
LAW_VECTORS, LAW_MATRICES = 9, 4


@_jit
def flow_margin_to(V, Ms, X, F, s, p_hat, phi, kappa):
    """λ_min(φT − symm S̄(q, p̂)) − κ (20) from its rotation by U, which has the same
    eigenvalues: Uᵀ(φT)U = φ diag(1/s), Uᵀ S̄ U = diag(1/s)[Uᵀ R(w) − Ñ(w)], w = Tp̂ (18).
    ``F`` = [Uᵀ, T, T⁻¹]; ``V`` (≥ 2, n) and ``Ms`` (≥ 2, n, n) are scratch."""
    n = p_hat.shape[0]
    Ut, T = F[0], F[1]
    w, pe, R, B = V[0], V[1], Ms[0], Ms[1]
    _mv_to(w, T, p_hat)
    _mv_to(pe, Ut, w)
    _R_to(R, X, pe)
    _mm_to(B, Ut, R)
    if n > _SMALL:  # − Ñ(w) = − Σᵢ wᵢ X[i], one BLAS product
        B -= np.dot(w, X.reshape(n, n * n)).reshape(n, n)
    else:
        for i in range(n):
            wi = w[i]
            Xi = X[i]
            for a in range(n):
                for b in range(n):
                    B[a, b] -= wi * Xi[a, b]
    damping = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            damping[a, b] = -0.5 * (B[a, b] / s[a] + B[b, a] / s[b])
        damping[a, a] += phi / s[a]
    return np.linalg.eigvalsh(damping)[0] - kappa


@_jit
def flow_margin_kernel(X, F, s, x_p, q, phi, kappa):
    """:func:`flow_margin_to` at p̂ = x_p + φq (19), with its own scratch."""
    n = q.shape[0]
    V = np.empty((3, n))
    p_hat = V[2]
    for a in range(n):
        p_hat[a] = x_p[a] + phi * q[a]
    return flow_margin_to(V, np.empty((2, n, n)), X, F, s, p_hat, phi, kappa)


@_jit
def law_to(
    out, V, Ms, X, F, C, q, x_p, qd, qd_dot, qd_ddot, grad_V, phi, alpha, undamped, unit_input
):  # fmt: skip
    """:func:`law_kernel` into ``out`` (9, n), with scratch ``V`` (:data:`LAW_VECTORS`, n)
    and ``Ms`` (:data:`LAW_MATRICES`, n, n): no allocation for n ≤ :data:`_SMALL`."""
    n = q.shape[0]
    Ut, T, T_inv = F[0], F[1], F[2]
    D0, G0_inv, K_p, K_d = C[0], C[1], C[2], C[3]
    p_hat, p_d, p_e, q_e, s, z, grad_p = out[3], out[4], out[6], out[5], V[0], V[1], V[2]
    w, ue, tmp, tmp2, common, force, y_e = V[3], V[4], V[5], V[6], V[7], V[8], out[7]
    Rd, Rp, SD, tmpM = Ms[0], Ms[1], Ms[2], Ms[3]
    for a in range(n):
        p_hat[a] = x_p[a] + phi * q[a]  # (19)
        q_e[a] = q[a] - qd[a]
    _mv_to(p_d, T_inv, qd_dot)  # (27)
    for a in range(n):
        p_e[a] = p_hat[a] - p_d[a]
        s[a] = q_e[a] + alpha * p_e[a]
    _mv_to(z, K_p, s)
    for a in range(n):
        grad_p[a] = p_e[a] + alpha * z[a]
    _mv_to(w, T, p_hat)
    _mv_to(ue, Ut, qd_dot)
    _R_to(Rd, X, ue)  # A(q̇_d)ᵀ = Rd Uᵀ
    _mv_to(ue, Ut, p_hat)
    _R_to(Rp, X, ue)
    _mm_to(tmpM, Rp, Ut)  # A(p̂)ᵀ
    for a in range(n):
        for b in range(n):
            Rp[a, b] = tmpM[a, b] - tmpM[b, a]
    _mm_to(tmpM, T, Rp)
    _mm_to(SD, tmpM, T)  # S(q, p̂) (16)
    if not undamped:
        _mm_to(tmpM, T, D0)
        _mm_to(Rp, tmpM, T)
        for a in range(n):
            for b in range(n):
                SD[a, b] -= Rp[a, b]  # − D (12)
    # common = SD∇p − T z − K_d ∇p + A(q̇_d) w + T⁻¹ q̈_d, with A(q̇_d) w = U Rdᵀ w
    _mtv_to(tmp, Rd, w)
    _mtv_to(common, Ut, tmp)
    _mv_to(tmp, SD, grad_p)
    _mv_to(tmp2, T, z)
    for a in range(n):
        common[a] += tmp[a] - tmp2[a]
    _mv_to(tmp, K_d, grad_p)
    _mv_to(tmp2, T_inv, qd_ddot)
    for a in range(n):
        common[a] += tmp2[a] - tmp[a]
    _mv_to(tmp, SD, p_hat)
    _mv_to(tmp2, T, grad_V)
    for a in range(n):
        force[a] = common[a] - tmp[a] + tmp2[a]
    # ỹ_e = T (A(q̇_d)ᵀ ∇p − z − φ ∇p) (33)
    _mv_to(tmp, Ut, grad_p)
    _mv_to(tmp2, Rd, tmp)
    for a in range(n):
        tmp2[a] -= z[a] + phi * grad_p[a]
    _mv_to(y_e, T, tmp2)
    for a in range(n):
        tmp2[a] = force[a] + y_e[a]
    if unit_input:
        _mv_to(out[1], T_inv, y_e)
        _mv_to(out[0], T_inv, tmp2)
    else:
        _mv_to(tmp, T_inv, y_e)
        _mv_to(out[1], G0_inv, tmp)
        _mv_to(tmp, T_inv, tmp2)
        _mv_to(out[0], G0_inv, tmp)
    hs = 0.0
    for a in range(n):
        out[1, a] = -out[1, a]
        out[2, a] = common[a] - phi * w[a]
        hs += p_e[a] * p_e[a] + s[a] * z[a]
    out[8, :] = 0.0
    out[8, 0] = 0.5 * hs


@_jit
def law_kernel(X, F, C, q, x_p, Qd, grad_V, phi, alpha, undamped, unit_input):
    """The rearranged law of :meth:`ISSTrackingController._law`, with ``F`` = [Uᵀ, T, T⁻¹],
    ``C`` = [D0, G0⁻¹, K_p, K_d] and ``Qd`` = [q_d, q̇_d, q̈_d] stacked (D = T D0 T and
    G⁻¹ = G0⁻¹T⁻¹ (12) are formed here). Returns rows (u, u_o, ẋ_p, p̂, p_d, q_e, p_e, ỹ_e,
    [H̃_e, 0, …]), shape (9, n).

    A(q, p)ᵀ = R(p̃) Uᵀ, so S(q, p̂) = T (A(p̂)ᵀ − A(p̂)) T and the products with
    A(q, q̇_d) go through the eigenbasis without ∂T⁻¹/∂q itself."""
    n = q.shape[0]
    out = np.empty((9, n))
    V = np.empty((LAW_VECTORS, n))
    Ms = np.empty((LAW_MATRICES, n, n))
    law_to(
        out, V, Ms, X, F, C, q, x_p, Qd[0], Qd[1], Qd[2], grad_V, phi, alpha, undamped,
        unit_input,
    )  # fmt: skip
    return out


@_jit
def _congruent_to(out, P, A, transpose_sum):
    """out = Pᵀ A P, or Pᵀ (A + Aᵀ) P with ``transpose_sum``, by loops (n is small here)."""
    n = P.shape[0]
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for c in range(n):
                for d in range(n):
                    x = A[c, d] + A[d, c] if transpose_sum else A[c, d]
                    acc += P[c, a] * x * P[d, b]
            out[a, b] = acc


@_jit
def sinusoid_kernel(P, times):
    """Rows q_d, q̇_d, q̈_d at each time, shape (3k, n), of q_d = offset + a sin(ωt + φ)
    with P = [ω, φ, offset, a], shape (4, n)."""
    n = P.shape[1]
    out = np.empty((3 * times.shape[0], n))
    for j in range(times.shape[0]):
        row, t = 3 * j, times[j]
        for i in range(n):
            w, a = P[0, i], P[3, i]
            arg = w * t + P[1, i]
            s, c = np.sin(arg), np.cos(arg)
            out[row, i] = P[2, i] + a * s
            out[row + 1, i] = a * w * c
            out[row + 2, i] = -a * w * w * s
    return out


@_jit
def _congruent(P, A):
    """PᵀAP, shape (n, n) (a Hessian in coordinates θ with r = Pθ)."""
    n = P.shape[0]
    if n > _SMALL:
        return _mm(_mm(np.ascontiguousarray(P.T), A), P)
    out = np.empty((n, n))
    _congruent_to(out, P, A, False)
    return out


@_jit
def congruence_kernel(P, M, dM, grad_V, coriolis, H):
    """The terms in coordinates θ with r = Pθ: (PᵀMP, ∂M_θ/∂θ, Pᵀ∇V, PᵀHP), where
    ∂M_θ/∂θᵢ = Σⱼ Pⱼᵢ Pᵀ(∂M/∂rⱼ)P and H = ∂∇V/∂r (an empty H gives an empty PᵀHP). With
    ``coriolis``, ``dM`` holds Pinocchio's Coriolis matrices C(q, e_j) instead, and
    ∂M/∂rⱼ = C(q, e_j) + C(q, e_j)ᵀ is formed here."""
    n = M.shape[0]
    H_theta = _congruent(P, H) if H.shape[0] == n else np.zeros((0, 0))
    if n > _SMALL:
        Pt = np.ascontiguousarray(P.T)
        congruent = np.empty((n, n, n))
        for j in range(n):
            Y = _mm(_mm(Pt, dM[j]), P)
            congruent[j] = Y + Y.T if coriolis else Y
        dM_theta = (Pt @ congruent.reshape(n, n * n)).reshape(n, n, n)
        return _mm(_mm(Pt, M), P), dM_theta, _mtv(P, grad_V), H_theta
    congruent = np.empty((n, n, n))
    for j in range(n):
        _congruent_to(congruent[j], P, dM[j], coriolis)
    dM_theta = np.zeros((n, n, n))
    for i in range(n):
        for j in range(n):
            c = P[j, i]
            if c != 0.0:
                for a in range(n):
                    for b in range(n):
                        dM_theta[i, a, b] += c * congruent[j, a, b]
    M_theta = np.empty((n, n))
    _congruent_to(M_theta, P, M, False)
    return M_theta, dM_theta, _mtv(P, grad_V), H_theta
