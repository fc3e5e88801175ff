"""The compiled twin of the flow margin of :mod:`isstrack_pin.control.observer`:
λ_min(φT − symm S̄(q, p̂)) − κ (20), from the geometry's eigenbasis.
"""

from __future__ import annotations

import numpy as np

from ._eigen import lambda_min_warm
from ._linalg import eig_rows_to, mm_to, mv_to
from ._linalg import jit_kernel as _jit

__all__ = [
    "flow_margin_kernel",
    "flow_margin_rows_to",
    "flow_margin_to",
    "state_flow_margin_kernel",
]


@_jit
def flow_margin_to(V, Ms, X, F, s, p_hat, phi, kappa, v, v_out):
    """λ_min(φT − symm S̄(q, p̂)) − κ (20) from its rotation by U, which has the same
    eigenvalues: Uᵀ(φT)U = φ diag(1/s), Uᵀ S̄ U = diag(1/s)[Uᵀ R(w) − Ñ(w)], w = Tp̂ (18).
    ``F`` = [Uᵀ, T, T⁻¹]; ``V`` (≥ 2, n) and ``Ms`` (≥ 2, n, n) are scratch. ``v``: the
    rotated matrix's eigenvector of λ_min at the last sample (a warm start,
    :func:`._eigen.lambda_min_warm`; empty: none), ``v_out`` receives this one's (empty:
    not kept)."""
    n = p_hat.shape[0]
    Ut, T = F[0], F[1]
    w, pe, R, B = V[0], V[1], Ms[0], Ms[1]
    mv_to(w, T, p_hat)
    mv_to(pe, Ut, w)
    N = np.zeros((n, n))  # Ñ(w) = Σᵢ wᵢ X[i], with R[i] = X[i] p̃ in the same pass over X
    eig_rows_to(R, R, N, X, pe, np.empty(0), w)
    return flow_margin_rows_to(B, R, N, F, s, phi, kappa, v, v_out)


@_jit
def flow_margin_rows_to(B, R, N, F, s, phi, kappa, v, v_out):
    """:func:`flow_margin_to` from its pass over X made already: R[i] = X[i] Uᵀw and
    Ñ(w) = Σᵢ wᵢ X[i] for w = Tp̂ (n, n each, not changed), the rotated matrix formed in the
    scratch ``B`` (n, n). The sampled step makes that pass together with its law's
    (:func:`._linalg.eig_rows3_to`) and reuses it at every jump (φ changes, p̂ does not)."""
    n = R.shape[0]
    mm_to(B, F[0], R)
    for a in range(n):
        for b in range(n):
            B[a, b] -= N[a, b]
    for a in range(n):  # B = −symm(diag(1/s) B) + φ diag(1/s), in place
        for b in range(a + 1, n):
            x = -0.5 * (B[a, b] / s[a] + B[b, a] / s[b])
            B[a, b] = x
            B[b, a] = x
        B[a, a] = -0.5 * (B[a, a] / s[a] + B[a, a] / s[a]) + phi / s[a]
    return lambda_min_warm(B, v, v_out) - kappa


@_jit
def flow_margin_kernel(X, F, s, p_hat, phi, kappa):
    """:func:`flow_margin_to` with its own scratch: the twin of
    :meth:`isstrack_pin.control.observer.HybridMomentumObserver.flow_margin_plain`."""
    n = p_hat.shape[0]
    e = np.empty(0)
    return flow_margin_to(np.empty((2, n)), np.empty((2, n, n)), X, F, s, p_hat, phi, kappa, e, e)


@_jit
def state_flow_margin_kernel(X, F, s, x_p, q, phi, kappa):
    """:func:`flow_margin_kernel` at the observer's state, p̂ = x_p + φq (19) formed here (what
    a simulator's event function and the sampled step ask, without a numpy call for p̂)."""
    n = q.shape[0]
    V = np.empty((3, n))
    p_hat = V[2]
    for a in range(n):
        p_hat[a] = x_p[a] + phi * q[a]
    e = np.empty(0)
    return flow_margin_to(V, np.empty((2, n, n)), X, F, s, p_hat, phi, kappa, e, e)
