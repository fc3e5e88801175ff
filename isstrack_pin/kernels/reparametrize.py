"""The compiled twin of :mod:`isstrack_pin.models.reparametrize`: the model terms in
coordinates θ with r = Pθ (congruences PᵀAP and the chain rule of ∂M/∂θ).
"""

from __future__ import annotations

import numpy as np

from ._linalg import SMALL, congruence, congruent_to, mm, mtv
from ._linalg import jit_kernel as _jit

__all__ = ["congruence_kernel"]


@_jit
def congruence_kernel(P, M, dM, grad_V, coriolis, H):
    """The terms in coordinates θ with r = Pθ: (PᵀMP, ∂M_θ/∂θ, Pᵀ∇V, PᵀHP), where
    ∂M_θ/∂θᵢ = Σⱼ Pⱼᵢ Pᵀ(∂M/∂rⱼ)P and H = ∂∇V/∂r (an empty H gives an empty PᵀHP). With
    ``coriolis``, ``dM`` holds Pinocchio's Coriolis matrices C(q, e_j) instead, and
    ∂M/∂rⱼ = C(q, e_j) + C(q, e_j)ᵀ is formed here."""
    n = M.shape[0]
    H_theta = congruence(P, H) if H.shape[0] == n else np.zeros((0, 0))
    if n > SMALL:
        Pt = np.ascontiguousarray(P.T)
        congruent = np.empty((n, n, n))
        for j in range(n):
            Y = mm(mm(Pt, dM[j]), P)
            congruent[j] = Y + Y.T if coriolis else Y
        dM_theta = (Pt @ congruent.reshape(n, n * n)).reshape(n, n, n)
        return mm(mm(Pt, M), P), dM_theta, mtv(P, grad_V), H_theta
    congruent = np.empty((n, n, n))
    for j in range(n):
        congruent_to(congruent[j], P, dM[j], coriolis)
    dM_theta = np.zeros((n, n, n))
    for i in range(n):
        for j in range(n):
            c = P[j, i]
            if c != 0.0:
                for a in range(n):
                    for b in range(n):
                        dM_theta[i, a, b] += c * congruent[j, a, b]
    M_theta = np.empty((n, n))
    congruent_to(M_theta, P, M, False)
    return M_theta, dM_theta, mtv(P, grad_V), H_theta
