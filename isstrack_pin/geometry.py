"""Momentum-coordinate geometry p = T(q)p0 (section 3.1, Remark 1), computed once per configuration.

One symmetric eigendecomposition M = U diag(λ) Uᵀ gives T = M^{-1/2}, T⁻¹ = M^{1/2} and
every ∂T⁻¹/∂qᵢ: in the eigenbasis the Lyapunov equation (14),
∂M/∂qᵢ = X T⁻¹ + T⁻¹ X, is diagonal, X̃_ab = (Uᵀ ∂M/∂qᵢ U)_ab / (√λ_a + √λ_b).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dsyevd

from ._validation import Matrix, Vector
from .exceptions import SingularMassMatrixError
from .models.base import ModelTerms, RobotModel

__all__ = ["MomentumGeometry", "momentum_geometry"]


@dataclass(frozen=True)
class MomentumGeometry:
    """T, T⁻¹, ∂T⁻¹/∂q and the model terms at one configuration q.

    Attributes:
        terms: the model terms (M, ∂M/∂q, ∇V, G0, D0) at q.
        T: M^{-1/2}, symmetric positive definite, shape (n, n) (eq 8).
        T_inv: M^{1/2}, shape (n, n).
        dT_inv: shape (n, n, n); ``dT_inv[i]`` = ∂T⁻¹/∂qᵢ, the solution of (14).
        D: T D0 T, shape (n, n) (eq 12).
        G: T G0, shape (n, n) (eq 12).
        eigenvalues: eigenvalues of M(q), ascending, shape (n,).
    """

    terms: ModelTerms
    T: Matrix
    T_inv: Matrix
    dT_inv: np.ndarray
    D: Matrix
    G: Matrix
    eigenvalues: Vector

    @property
    def q(self) -> Vector:
        return self.terms.q

    @property
    def n(self) -> int:
        return self.T.shape[0]

    @property
    def grad_V(self) -> Vector:
        return self.terms.grad_V

    def G_inv(self) -> Matrix:
        """G⁻¹ = G0⁻¹ T⁻¹, shape (n, n)."""
        return self.terms.G0_inv @ self.T_inv

    @cached_property
    def T_grad_V(self) -> Vector:
        """T(q)∇V(q), shape (n,): the gravity term of (11), (20) and (29), computed once."""
        return self.T @ self.terms.grad_V

    def N(self, w: ArrayLike) -> Matrix:
        """Σᵢ wᵢ ∂T⁻¹/∂qᵢ, symmetric, shape (n, n)."""
        n = self.T.shape[0]
        return (np.asarray(w, dtype=np.float64) @ self.dT_inv.reshape(n, n * n)).reshape(n, n)

    def A(self, p: ArrayLike) -> Matrix:
        """A(q, p) of eq (15): column i is (∂T⁻¹/∂qᵢ) p, shape (n, n)."""
        n = self.T.shape[0]
        return (self.dT_inv.reshape(n * n, n) @ np.asarray(p, dtype=np.float64)).reshape(n, n).T

    def S(self, p: ArrayLike) -> Matrix:
        """S(q, p) = T [Aᵀ - A] T of eq (16), skew-symmetric and linear in p, shape (n, n)."""
        A = self.A(p)
        return self.T @ (A.T - A) @ self.T

    def S_bar(self, p: ArrayLike) -> Matrix:
        """S̄(q, p) of eq (18), defined by S̄(q, a) b = S(q, b) a, shape (n, n).

        Column j is S(q, e_j) p = T [A(e_j)ᵀ - A(e_j)] T p, which with w = T p equals
        T [A(w)ᵀ - N(w)] e_j, so S̄(q, p) = T [A(T p)ᵀ - N(T p)].
        """
        w = self.T @ np.asarray(p, dtype=np.float64)
        return self.T @ (self.A(w).T - self.N(w))


def symmetric_eigh(A: Matrix) -> tuple[Vector, Matrix]:
    """Eigenvalues (ascending) and eigenvectors of a symmetric matrix.

    LAPACK's divide-and-conquer ``dsyevd`` called directly: the same result as
    ``numpy.linalg.eigh`` at half its per-call overhead on the small matrices of a control loop.
    """
    lam, U, info = dsyevd(A)
    if info != 0:
        return np.linalg.eigh(A)  # raises LinAlgError or handles the corner case itself
    return lam, U


def symmetric_eigvalsh(A: Matrix) -> Vector:
    """Eigenvalues (ascending) of a symmetric matrix (``dsyevd`` without vectors)."""
    lam, _, info = dsyevd(A, compute_v=0)
    return lam if info == 0 else np.linalg.eigvalsh(A)


def geometry_from_terms(terms: ModelTerms) -> MomentumGeometry:
    """:class:`MomentumGeometry` from precomputed model terms (one eigendecomposition)."""
    lam, U = symmetric_eigh(terms.M)
    if not (math.isfinite(lam.sum()) and lam[0] > 1e-12 * lam[-1]):
        raise SingularMassMatrixError(
            f"M(q) is not positive definite at q = {np.round(terms.q, 4).tolist()} "
            f"(eigenvalues {lam.tolist()}); the mass matrix must satisfy eq (2)"
        )
    s = np.sqrt(lam)
    T = (U / s) @ U.T
    T_inv = (U * s) @ U.T
    # (14) in the eigenbasis: Uᵀ ∂M U = X̃ diag(s) + diag(s) X̃
    dM_eig = U.T @ terms.dM @ U
    dT_inv = U @ (dM_eig / (s[:, None] + s[None, :])) @ U.T
    return MomentumGeometry(
        terms=terms,
        T=T,
        T_inv=T_inv,
        dT_inv=dT_inv,
        D=T @ terms.D0 @ T,
        G=T @ terms.G0,
        eigenvalues=lam,
    )


def momentum_geometry(model: RobotModel, q: ArrayLike) -> MomentumGeometry:
    """The momentum geometry of ``model`` at configuration ``q`` (shape (n,)).

    Raises:
        ConfigurationError: ``q`` has the wrong length or non-finite entries.
        SingularMassMatrixError: M(q) is not positive definite.
    """
    return geometry_from_terms(model.terms(q))
