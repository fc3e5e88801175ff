"""The compiled twin of :func:`isstrack_pin.geometry.prediction.predicted_geometry`: T, T⁻¹
and ∇V at q + δq to first order about the sample, from the sample's eigenbasis, as matrices
(:func:`predicted_to`) or, for the law to apply without forming them, in that basis
(:func:`predicted_eig_to`).
"""

from __future__ import annotations

import numpy as np

from ._linalg import SMALL, mm_to, mv_to
from ._linalg import jit_kernel as _jit

__all__ = ["predicted_eig_to", "predicted_to"]


@_jit
def _n_tilde_to(N, X, dq):
    """Ñ = Σᵢ δqᵢ X[i] into ``N`` (n, n)."""
    n = dq.shape[0]
    N[:, :] = 0.0
    for i in range(n):
        dqi = dq[i]
        Xi = X[i]
        for a in range(n):
            for b in range(n):
                N[a, b] += dqi * Xi[a, b]


@_jit
def predicted_to(
    T_m, T_inv_m, grad_V_m, N, tmpM, X, U, Ut, T, T_inv, grad_V, grad_V_jac, dq, s, formed
):  # fmt: skip
    """T(q + δq) ≈ T − T N T, T⁻¹(q + δq) ≈ T⁻¹ + N and ∇V(q + δq) ≈ ∇V + (∂∇V/∂q) δq into
    ``T_m``, ``T_inv_m`` (n, n) and ``grad_V_m`` (n,), with N = Σᵢ δqᵢ ∂T⁻¹/∂qᵢ = U Ñ Uᵀ,
    Ñ = Σᵢ δqᵢ X[i] formed in ``N`` (or, with ``formed``, already there:
    :func:`.law.law_sum_to` forms it in the law's pass over X); ``tmpM`` (n, n) is scratch.
    ``s`` = √λ(M): T N T = U diag(1/s) Ñ diag(1/s) Uᵀ, so above ``SMALL`` the four products
    are two of twice the size (U [Ñ | DÑD], then both halves times Uᵀ); ``s`` empty: the four
    products."""
    n = dq.shape[0]
    if not formed:
        _n_tilde_to(N, X, dq)
    if n > SMALL and s.shape[0] == n:
        Z = np.empty((n, 2 * n))
        for a in range(n):
            for b in range(n):
                Z[a, b] = N[a, b]
                Z[a, n + b] = N[a, b] / (s[a] * s[b])
        Y = U @ Z
        Y2 = np.empty((2 * n, n))
        for a in range(n):
            for b in range(n):
                Y2[a, b] = Y[a, b]
                Y2[n + a, b] = Y[a, n + b]
        P = Y2 @ Ut
        for a in range(n):
            for b in range(n):
                T_m[a, b] = T[a, b] - P[n + a, b]
                T_inv_m[a, b] = T_inv[a, b] + P[a, b]
    else:
        mm_to(tmpM, U, N)
        mm_to(N, tmpM, Ut)
        mm_to(tmpM, T, N)
        mm_to(T_m, tmpM, T)
        for a in range(n):
            for b in range(n):
                T_m[a, b] = T[a, b] - T_m[a, b]
                T_inv_m[a, b] = T_inv[a, b] + N[a, b]
    mv_to(grad_V_m, grad_V_jac, dq)
    for a in range(n):
        grad_V_m[a] += grad_V[a]


@_jit
def predicted_eig_to(T_eig, grad_V_m, N, X, U, Ut, grad_V, grad_V_jac, dq, s, formed):
    """:func:`predicted_to` with T and T⁻¹ at q + δq left in M's eigenbasis: ``T_eig``
    (4, n, n) = [U, Uᵀ, UᵀT(q + δq)U, UᵀT⁻¹(q + δq)U] with UᵀTU ≈ diag(1/s) − diag(1/s) Ñ
    diag(1/s) and UᵀT⁻¹U ≈ diag(s) + Ñ, the form :func:`.law.law_sum_to` applies without
    the matrices (a robot above ``SMALL`` joints: O(n²) products with vectors in place of
    predicted_to's O(n³) products). Ñ = Σᵢ δqᵢ X[i] in ``N`` as for :func:`predicted_to`;
    ``s`` = √λ(M) (n,)."""
    n = dq.shape[0]
    if not formed:
        _n_tilde_to(N, X, dq)
    T_eig[0] = U
    T_eig[1] = Ut
    Tm, Tim = T_eig[2], T_eig[3]
    for a in range(n):
        for b in range(n):
            Tm[a, b] = -N[a, b] / (s[a] * s[b])
            Tim[a, b] = N[a, b]
        Tm[a, a] += 1.0 / s[a]
        Tim[a, a] += s[a]
    mv_to(grad_V_m, grad_V_jac, dq)
    for a in range(n):
        grad_V_m[a] += grad_V[a]
