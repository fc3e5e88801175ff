"""The compiled twin of :mod:`isstrack_pin.geometry.momentum`: T = M^{-1/2}, T⁻¹ and ∂T⁻¹/∂q
(8), (14) in M's eigenbasis.

With M = U diag(s²) Uᵀ the kernel keeps X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U = (Uᵀ ∂M/∂qᵢ U) / (s_a + s_b)
(eq 14 is diagonal there) and never rotates it back. From an explicit ∂M/∂q
(:func:`geometry_warm`) the rotation is the only O(n⁴) work, two products per i; from a
kinematic tree's state (:func:`geometry_tree_to`) it is O(n³) and ∂M/∂q is never formed.
:func:`tree_geometry_to` is the whole geometry at q from a kinematic tree in one call, the
model's terms included (the evaluation path's, :mod:`isstrack_pin.geometry.tree_geometry`).
"""

from __future__ import annotations

import numpy as np

from ._eigen import eigh_warm
from ._linalg import SMALL, all_finite, mm
from ._linalg import jit_kernel as _jit
from .kinematic_tree import rotated_mass_derivatives_to, tree_model_terms

__all__ = [
    "geometry_kernel",
    "geometry_tree_kernel",
    "geometry_tree_to",
    "geometry_warm",
    "tree_geometry_to",
]


@_jit
def geometry_kernel(M, dM):
    """:func:`geometry_warm` without a starting basis."""
    return geometry_warm(M, dM, np.empty((0, 0)))


@_jit
def _factors(M, W):
    """(λ, U, F = [Uᵀ, T, T⁻¹], s = √λ) of M (8), its eigensolver started from ``W``."""
    n = M.shape[0]
    lam, U = eigh_warm(M, W)
    Ut = np.ascontiguousarray(U.T)
    s = np.sqrt(lam)
    F = np.empty((3, n, n))
    F[0] = Ut
    if n > SMALL:  # two BLAS products, made exactly symmetric as the loops' are
        for k, A in enumerate((np.dot(U / s, Ut), np.dot(U * s, Ut))):
            for a in range(n):
                for b in range(a, n):
                    F[1 + k, a, b] = F[1 + k, b, a] = 0.5 * (A[a, b] + A[b, a])
        return lam, U, F, s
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
    return lam, U, F, s


@_jit
def geometry_tree_to(X, M, S, Y, F_tree, parents, W):
    """(λ, U, F, s) as :func:`geometry_warm` returns them, with X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U written
    into ``X`` (n, n, n) from the kinematic tree's state (S, Y, F_tree) at q
    (:func:`.kinematic_tree.rotated_mass_derivatives_to`: 6 n³ multiply-adds, no ∂M/∂q)."""
    lam, U, F, s = _factors(M, W)
    rotated_mass_derivatives_to(X, S, Y, F_tree, parents, U, s)
    return lam, U, F, s


@_jit
def geometry_tree_kernel(X, M, S, Y, F_tree, parents):
    """:func:`geometry_tree_to` without a starting basis (the general path's geometry)."""
    return geometry_tree_to(X, M, S, Y, F_tree, parents, np.empty((0, 0)))


@_jit
def geometry_warm(M, dM, W):
    """(λ, U, F, X, s) from M (n, n) and ∂M/∂q (n, n, n): (8) and (14) in M's eigenbasis,
    with the factors F = [Uᵀ, T, T⁻¹] stacked, shape (3, n, n), X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U and
    s = √λ. The rotation Uᵀ (∂M/∂qᵢ) U of all i is two matrix products (BLAS) for small n,
    two per i above ``SMALL`` (where the stacked operands would leave the cache). ``W``
    (n, n): the last sample's U, from which M's eigensolver starts (:func:`._eigen.
    eigh_warm`; another shape: no start)."""
    n = M.shape[0]
    lam, U, F, s = _factors(M, W)
    Ut = F[0]
    X = np.empty((n, n, n))
    if n > SMALL:  # per i, on operands that stay in cache
        for i in range(n):
            Xi = mm(mm(Ut, dM[i]), U)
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
def tree_geometry_to(
    q, links, parents, prismatic, ancestor, gravity, armature, P, M, dM, H, grad_V, lam, U, F,
    X, s,
):  # fmt: skip
    """The model's terms at q from its kinematic tree (:func:`.kinematic_tree.tree_model_terms`:
    the tree's arrays, the joints' ``armature``, ``P`` (n, n) for coordinates θ with r = Pθ or
    empty) and their geometry (:func:`geometry_warm`, no starting basis), written into the
    caller's arrays: M, H = ∂∇V/∂q (n, n), ∂M/∂q (n, n, n), ∇V, λ (n,), U (n, n),
    F = [Uᵀ, T, T⁻¹] (3, n, n), X (n, n, n) and s = √λ (n,). Returns whether M is finite
    (when it is not, nothing but M is written)."""
    M_q, dM_q, H_q, grad_V_q = tree_model_terms(
        q, links, parents, prismatic, ancestor, gravity, armature, P
    )  # fmt: skip
    M[:, :] = M_q
    if not all_finite(M_q):
        return False
    lam_q, U_q, F_q, X_q, s_q = geometry_warm(M_q, dM_q, np.empty((0, 0)))
    dM[:, :, :] = dM_q
    H[:, :] = H_q
    grad_V[:] = grad_V_q
    lam[:] = lam_q
    U[:, :] = U_q
    F[:, :, :] = F_q
    X[:, :, :] = X_q
    s[:] = s_q
    return True
