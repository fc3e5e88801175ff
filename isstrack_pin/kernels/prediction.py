"""The compiled twin of :func:`isstrack_pin.geometry.prediction.predicted_geometry`: T, T⁻¹
and ∇V at q + δq to first order about the sample, from the sample's eigenbasis.
"""

from __future__ import annotations

from ._linalg import jit_kernel as _jit
from ._linalg import mm_to, mv_to

__all__ = ["predicted_to"]


@_jit
def predicted_to(T_m, T_inv_m, grad_V_m, N, tmpM, X, U, Ut, T, T_inv, grad_V, grad_V_jac, dq):
    """T(q + δq) ≈ T − T N T, T⁻¹(q + δq) ≈ T⁻¹ + N and ∇V(q + δq) ≈ ∇V + (∂∇V/∂q) δq into
    ``T_m``, ``T_inv_m`` (n, n) and ``grad_V_m`` (n,), with N = Σᵢ δqᵢ ∂T⁻¹/∂qᵢ = U Ñ Uᵀ,
    Ñ = Σᵢ δqᵢ X[i] formed in ``N``; ``tmpM`` (n, n) is scratch."""
    n = dq.shape[0]
    N[:, :] = 0.0
    for i in range(n):
        dqi = dq[i]
        Xi = X[i]
        for a in range(n):
            for b in range(n):
                N[a, b] += dqi * Xi[a, b]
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
