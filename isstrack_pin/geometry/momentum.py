"""Momentum-coordinate geometry p = T(q)p0 (section 3.1, Remark 1), computed once per configuration.

One symmetric eigendecomposition M = U diag(λ) Uᵀ gives T = M^{-1/2}, T⁻¹ = M^{1/2} and
every ∂T⁻¹/∂qᵢ: in the eigenbasis the Lyapunov equation (14),
∂M/∂qᵢ = X T⁻¹ + T⁻¹ X, is diagonal, X̃_ab = (Uᵀ ∂M/∂qᵢ U)_ab / (√λ_a + √λ_b).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dsyevd

from .. import kernels as _kernels
from .._validation import Matrix, Vector
from ..exceptions import SingularMassMatrixError
from ..models.base import ModelTerms, RobotModel

__all__ = ["MomentumGeometry", "geometry_at", "geometry_from_terms", "momentum_geometry"]


class MomentumGeometry:
    """T, T⁻¹, ∂T⁻¹/∂q and the model terms at one configuration q (read-only).

    Attributes:
        terms: the model terms (M, ∂M/∂q, ∇V, G0, D0) at q.
        T: M^{-1/2}, symmetric positive definite, shape (n, n) (eq 8).
        T_inv: M^{1/2}, shape (n, n).
        dT_inv: shape (n, n, n), C-contiguous; ``dT_inv[i]`` = ∂T⁻¹/∂qᵢ, the solution of (14)
            (formed on first use when the geometry came from the compiled kernel).
        eigenvalues: eigenvalues of M(q), ascending, shape (n,).
        U: orthonormal eigenvectors of M(q) (columns), C-contiguous, shape (n, n).
        X: ``X[i]`` = Uᵀ (∂T⁻¹/∂qᵢ) U, shape (n, n, n), or ``None`` (numpy path).
        D: T D0 T, shape (n, n) (eq 12), computed on first use.
        G: T G0, shape (n, n) (eq 12), computed on first use.
    """

    __slots__ = (
        "T", "T_inv", "U", "Ut", "X", "_D", "_G", "_G_inv", "_TgV", "_dT_inv", "eigenvalues",
        "factors", "s", "terms",
    )  # fmt: skip

    def __init__(
        self,
        terms: ModelTerms,
        T: Matrix,
        T_inv: Matrix,
        dT_inv: np.ndarray | None,
        eigenvalues: Vector,
        U: Matrix | None = None,
        X: np.ndarray | None = None,
        Ut: Matrix | None = None,
    ) -> None:
        self.terms, self.T, self.T_inv, self._dT_inv = terms, T, T_inv, dT_inv
        self.eigenvalues, self.U, self.X, self.Ut = eigenvalues, U, X, Ut
        self._D = self._G = self._G_inv = self._TgV = None
        self.factors: np.ndarray | None = None  # [Uᵀ, T, T⁻¹] stacked (compiled kernels)
        self.s: Vector | None = None  # √λ, on first use

    @property
    def dT_inv(self) -> np.ndarray:
        """∂T⁻¹/∂q, shape (n, n, n); ``[i]`` = ∂T⁻¹/∂qᵢ, the solution of (14)."""
        if self._dT_inv is None:
            self._dT_inv = self.U @ self.X @ self.Ut
        return self._dT_inv

    @property
    def sqrt_eigenvalues(self) -> Vector:
        """s = √λ(M), ascending, shape (n,)."""
        if self.s is None:
            self.s = np.sqrt(self.eigenvalues)
        return self.s

    @property
    def q(self) -> Vector:
        return self.terms.q

    @property
    def n(self) -> int:
        return self.T.shape[0]

    @property
    def grad_V(self) -> Vector:
        return self.terms.grad_V

    @property
    def D(self) -> Matrix:
        """D = T D0 T (12), shape (n, n)."""
        if self._D is None:
            self._D = self.T @ self.terms.D0 @ self.T
        return self._D

    @property
    def G(self) -> Matrix:
        """G = T G0 (12), shape (n, n)."""
        if self._G is None:
            self._G = self.T @ self.terms.G0
        return self._G

    def G_inv(self) -> Matrix:
        """G⁻¹ = G0⁻¹ T⁻¹, shape (n, n)."""
        if self._G_inv is None:
            self._G_inv = self.terms.G0_inv @ self.T_inv
        return self._G_inv

    @property
    def T_grad_V(self) -> Vector:
        """T(q)∇V(q), shape (n,): the gravity term of (11), (20) and (29), computed once."""
        if self._TgV is None:
            self._TgV = self.T @ self.terms.grad_V
        return self._TgV

    def N(self, w: ArrayLike) -> Matrix:
        """Σᵢ wᵢ ∂T⁻¹/∂qᵢ, symmetric, shape (n, n)."""
        n = self.T.shape[0]
        return (np.asarray(w, dtype=np.float64) @ self.dT_inv.reshape(n, n * n)).reshape(n, n)

    def A_T(self, p: Vector) -> Matrix:
        """A(q, p)ᵀ (row i is (∂T⁻¹/∂qᵢ) p), shape (n, n): one matrix-vector product."""
        n = self.T.shape[0]
        return (self.dT_inv.reshape(n * n, n) @ p).reshape(n, n)

    def A(self, p: ArrayLike) -> Matrix:
        """A(q, p) of eq (15): column i is (∂T⁻¹/∂qᵢ) p, shape (n, n)."""
        return self.A_T(np.asarray(p, dtype=np.float64)).T

    def S(self, p: ArrayLike) -> Matrix:
        """S(q, p) = T [Aᵀ - A] T of eq (16), skew-symmetric and linear in p, shape (n, n)."""
        At = self.A_T(np.asarray(p, dtype=np.float64))
        return self.T @ (At - At.T) @ self.T

    def S_bar(self, p: ArrayLike) -> Matrix:
        """S̄(q, p) of eq (18), defined by S̄(q, a) b = S(q, b) a, shape (n, n).

        Column j is S(q, e_j) p = T [A(e_j)ᵀ - A(e_j)] T p, which with w = T p equals
        T [A(w)ᵀ - N(w)] e_j, so S̄(q, p) = T [A(T p)ᵀ - N(T p)].
        """
        w = self.T @ np.asarray(p, dtype=np.float64)
        return self.T @ (self.A_T(w) - self.N(w))

    def flow_damping(self, p_hat: Vector, phi: float) -> Matrix:
        """2(φT − symm S̄(q, p̂)), shape (n, n): twice the matrix of the flow condition (20)."""
        w = self.T @ p_hat
        B = self.T @ (self.A_T(w) - self.N(w))
        return (2.0 * phi) * self.T - (B + B.T)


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
    """:class:`MomentumGeometry` from precomputed model terms (one eigendecomposition).

    With M = U diag(λ) Uᵀ and s = √λ: T = U diag(1/s) Uᵀ, T⁻¹ = U diag(s) Uᵀ, and (14) is
    diagonal in the eigenbasis, so ∂T⁻¹/∂qᵢ = U [(Uᵀ ∂M/∂qᵢ U) / (s_a + s_b)] Uᵀ: four
    batched products on C-contiguous operands (``dsyevd`` returns Fortran-ordered U).
    """
    if _kernels.compiled():
        try:
            lam, U, F, X, s = _kernels.geometry_kernel(terms.M, np.ascontiguousarray(terms.dM))
        except (np.linalg.LinAlgError, ZeroDivisionError):
            pass  # non-finite M: the numpy path below reports it
        else:
            if math.isfinite(lam[-1]) and lam[0] > 1e-12 * lam[-1]:
                g = MomentumGeometry(terms, F[1], F[2], None, lam, U, X, F[0])
                g.factors, g.s = F, s
                return g
    lam, U, info = dsyevd(terms.M)
    if info != 0 or not (math.isfinite(lam[-1]) and lam[0] > 1e-12 * lam[-1]):
        if info != 0:
            lam, U = np.linalg.eigh(terms.M)  # raises LinAlgError or handles the corner case
        if not (math.isfinite(lam.sum()) and lam[0] > 1e-12 * lam[-1]):
            raise SingularMassMatrixError(
                f"M(q) is not positive definite at q = {np.round(terms.q, 4).tolist()} "
                f"(eigenvalues {lam.tolist()}); the mass matrix must satisfy eq (2)"
            )
    U = np.ascontiguousarray(U)
    Ut = U.T.copy()
    s = np.sqrt(lam)
    T = (U / s) @ Ut
    T_inv = (U * s) @ Ut
    dT_inv = U @ ((Ut @ terms.dM @ U) / (s[:, None] + s)) @ Ut
    return MomentumGeometry(terms, T, T_inv, dT_inv, lam, U, None, Ut)


def momentum_geometry(model: RobotModel, q: ArrayLike) -> MomentumGeometry:
    """The momentum geometry of ``model`` at configuration ``q`` (shape (n,)).

    Raises:
        ConfigurationError: ``q`` has the wrong length or non-finite entries.
        SingularMassMatrixError: M(q) is not positive definite.
    """
    return geometry_from_terms(model.terms(q))


def geometry_at(model: RobotModel, q: Vector) -> MomentumGeometry:
    """:func:`momentum_geometry` for a validated ``q`` (finite float64, shape (n,)): the
    simulator's hot path, with no checks of ``q``."""
    return geometry_from_terms(model._terms(q))
