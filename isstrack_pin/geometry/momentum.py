"""Momentum-coordinate geometry p = T(q)p0 (section 3.1, Remark 1), computed once per configuration.

One symmetric eigendecomposition M = U diag(λ) Uᵀ gives T = M^{-1/2}, T⁻¹ = M^{1/2} and
every ∂T⁻¹/∂qᵢ: in the eigenbasis the Lyapunov equation (14),
∂M/∂qᵢ = X T⁻¹ + T⁻¹ X, is diagonal, X̃_ab = (Uᵀ ∂M/∂qᵢ U)_ab / (√λ_a + √λ_b).

:func:`momentum_factors` is the plain form (one configuration or a batch); its compiled twin
is :func:`isstrack_pin.kernels.momentum.geometry_kernel`, which keeps ∂T⁻¹/∂q in the
eigenbasis. :class:`MomentumGeometry` holds the result for one configuration or, with a
leading axis N, for a batch (the recorder's), and forms A, S, S̄, D, G on request.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import Matrix, Vector
from ..exceptions import SingularMassMatrixError
from ..models.base import ModelTerms, RobotModel
from .linalg import matmul, matvec, symmetric_eigh, symmetric_eigvalsh, transpose, weighted_sum

__all__ = [
    "MomentumGeometry",
    "geometry_from_terms",
    "momentum_factors",
    "momentum_geometry",
    "stacked_geometry",
]

#: M(q) counts as singular below this ratio of its smallest to its largest eigenvalue.
_SINGULAR_RATIO = 1e-12


class MomentumGeometry:
    """T, T⁻¹, ∂T⁻¹/∂q and the model terms at one configuration q, or at N of them (read-only).

    Shapes are given for one configuration; a batch has a leading axis N on every array.

    Attributes:
        terms: the model terms (M, ∂M/∂q, ∇V, G0, D0) at q.
        T: M^{-1/2}, symmetric positive definite, shape (n, n) (eq 8).
        T_inv: M^{1/2}, shape (n, n).
        dT_inv: shape (n, n, n), C-contiguous; ``dT_inv[i]`` = ∂T⁻¹/∂qᵢ, the solution of (14)
            (formed on first use when the geometry came from the compiled kernel).
        eigenvalues: eigenvalues of M(q), ascending, shape (n,).
        U: orthonormal eigenvectors of M(q) (columns), C-contiguous, shape (n, n); ``Ut`` = Uᵀ.
        X: ``X[i]`` = Uᵀ (∂T⁻¹/∂qᵢ) U, shape (n, n, n): ∂T⁻¹/∂q in the form the compiled
            kernels take (the kernel's own output, else formed on first use).
        factors: [Uᵀ, T, T⁻¹] stacked, shape (3, n, n) (the compiled kernels' input).
        s: √λ(M), ascending, shape (n,).
        D: T D0 T, shape (n, n) (eq 12), computed on first use.
        G: T G0, shape (n, n) (eq 12), computed on first use.
    """

    __slots__ = (
        "T", "T_inv", "U", "Ut", "X", "_D", "_G", "_G_inv", "_TgV", "_dT_inv", "_lam_D",
        "eigenvalues", "factors", "s", "terms",
    )  # fmt: skip
    # the slots __getattr__ fills on first use, and the caches of the properties below
    X: np.ndarray
    factors: np.ndarray
    s: Vector
    _D: Matrix | None
    _G: Matrix | None
    _G_inv: Matrix | None
    _TgV: Vector | None
    _lam_D: float | None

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
        self.eigenvalues, self.U, self.Ut = eigenvalues, U, Ut
        if X is not None:  # else formed on first use (__getattr__)
            self.X = X
        self._D = self._G = self._G_inv = self._TgV = self._lam_D = None

    def __getattr__(self, name: str) -> np.ndarray:
        """The compiled kernels' forms of a geometry the plain form built, on first use (a
        slot left unset): ``X`` = Uᵀ (∂T⁻¹/∂qᵢ) U, ``factors`` = [Uᵀ, T, T⁻¹], ``s`` = √λ."""
        # only these three names read other slots: any other name (e.g. pickle's lookup of
        # __setstate__ on an instance whose slots are not yet set) is an AttributeError
        if name == "X":
            Ut, U = cast(Matrix, self.Ut), cast(Matrix, self.U)  # set by both constructors
            value = np.ascontiguousarray(Ut @ cast(np.ndarray, self._dT_inv) @ U)
        elif name == "factors":
            value = np.ascontiguousarray(np.stack([cast(Matrix, self.Ut), self.T, self.T_inv]))
        elif name == "s":
            value = np.sqrt(self.eigenvalues)
        else:
            raise AttributeError(name)
        setattr(self, name, value)
        return value

    @property
    def dT_inv(self) -> np.ndarray:
        """∂T⁻¹/∂q, shape (n, n, n); ``[i]`` = ∂T⁻¹/∂qᵢ, the solution of (14)."""
        if self._dT_inv is None:
            self._dT_inv = self.U @ self.X @ self.Ut
        return self._dT_inv

    @property
    def q(self) -> Vector:
        return self.terms.q

    @property
    def n(self) -> int:
        return self.T.shape[-1]

    @property
    def grad_V(self) -> Vector:
        return self.terms.grad_V

    @property
    def D(self) -> Matrix:
        """D = T D0 T (12), shape (n, n)."""
        if self._D is None:
            self._D = matmul(matmul(self.T, self.terms.D0), self.T)
        return self._D

    @property
    def G(self) -> Matrix:
        """G = T G0 (12), shape (n, n)."""
        if self._G is None:
            self._G = matmul(self.T, self.terms.G0)
        return self._G

    def G_inv(self) -> Matrix:
        """G⁻¹ = G0⁻¹ T⁻¹, shape (n, n)."""
        if self._G_inv is None:
            self._G_inv = matmul(cast(Matrix, self.terms.G0_inv), self.T_inv)
        return self._G_inv

    @property
    def T_grad_V(self) -> Vector:
        """T(q)∇V(q), shape (n,): the gravity term of (11), (20) and (29), computed once."""
        if self._TgV is None:
            self._TgV = matvec(self.T, self.terms.grad_V)
        return self._TgV

    @property
    def lambda_max_T(self) -> float:
        """λ_max(T) = λ_min(M)^{-1/2} (eq 9), from the eigenvalues of M (one configuration)."""
        return 1.0 / math.sqrt(float(self.eigenvalues[0]))

    @property
    def lambda_max_D(self) -> float:
        """λ_max(D), D = T D0 T (eq 12) (one configuration); 0 without damping."""
        if self._lam_D is None:
            D0 = self.terms.D0
            self._lam_D = float(symmetric_eigvalsh(self.D)[-1]) if np.any(D0) else 0.0
        return self._lam_D

    # -- A, S, S̄ of (15)–(18) ---------------------------------------------------------------
    def N(self, w: ArrayLike) -> Matrix:
        """Σᵢ wᵢ ∂T⁻¹/∂qᵢ, symmetric, shape (n, n)."""
        return weighted_sum(np.asarray(w, dtype=np.float64), self.dT_inv)

    def A_T(self, p: Vector) -> Matrix:
        """A(q, p)ᵀ (row i is (∂T⁻¹/∂qᵢ) p), shape (n, n): one matrix-vector product."""
        dT_inv = self._dT_inv if self._dT_inv is not None else self.dT_inv
        if p.ndim == 1 and dT_inv.ndim == 3:  # one configuration: one (n², n) product
            n = p.shape[0]
            return dT_inv.reshape(n * n, n).dot(p).reshape(n, n)
        return matvec(dT_inv, p if p.ndim == 1 else p[..., None, :])

    def A(self, p: ArrayLike) -> Matrix:
        """A(q, p) of eq (15): column i is (∂T⁻¹/∂qᵢ) p, shape (n, n)."""
        return transpose(self.A_T(np.asarray(p, dtype=np.float64)))

    def S(self, p: ArrayLike) -> Matrix:
        """S(q, p) = T [Aᵀ - A] T of eq (16), skew-symmetric and linear in p, shape (n, n)."""
        At = self.A_T(np.asarray(p, dtype=np.float64))
        return matmul(matmul(self.T, At - transpose(At)), self.T)

    def S_bar(self, p: ArrayLike) -> Matrix:
        """S̄(q, p) of eq (18), defined by S̄(q, a) b = S(q, b) a, shape (n, n).

        Column j is S(q, e_j) p = T [A(e_j)ᵀ - A(e_j)] T p, which with w = T p equals
        T [A(w)ᵀ - N(w)] e_j, so S̄(q, p) = T [A(T p)ᵀ - N(T p)].
        """
        w = matvec(self.T, np.asarray(p, dtype=np.float64))
        return matmul(self.T, self.A_T(w) - self.N(w))

    def flow_damping(self, p_hat: Vector, phi: float | np.ndarray) -> Matrix:
        """2(φT − symm S̄(q, p̂)), shape (n, n): twice the matrix of the flow condition (20)."""
        B = self.S_bar(p_hat)
        if not isinstance(phi, (int, float)):  # one φ per configuration of a batch
            phi = np.asarray(phi)[..., None, None]
        return (2.0 * phi) * self.T - (B + B.swapaxes(-1, -2))


def momentum_factors(
    M: np.ndarray, dM: np.ndarray | None = None, q: ArrayLike | None = None
) -> tuple:
    """(λ, U, Uᵀ, T, T⁻¹, ∂T⁻¹/∂q) from M (..., n, n) and ∂M/∂q (..., n, n, n): (8), (14)
    (∂T⁻¹/∂q is ``None`` without ∂M/∂q).

    The plain form, for one configuration or a batch (leading axes). With M = U diag(λ) Uᵀ
    and s = √λ: T = U diag(1/s) Uᵀ, T⁻¹ = U diag(s) Uᵀ, and (14) is diagonal in the
    eigenbasis, so ∂T⁻¹/∂qᵢ = U [(Uᵀ ∂M/∂qᵢ U) / (s_a + s_b)] Uᵀ: four batched products on
    C-contiguous operands (``dsyevd`` returns Fortran-ordered U). ``q`` only names the
    configuration in the error.

    Raises:
        SingularMassMatrixError: M is not positive definite (λ_min ≤ 1e-12 λ_max) or not finite.
    """
    lam, U = symmetric_eigh(M)
    if lam.ndim == 1:  # one configuration: scalar tests (numpy's reductions cost µs here)
        ev = lam.tolist()
        regular = math.isfinite(sum(ev)) and ev[0] > _SINGULAR_RATIO * ev[-1]
    else:
        ok = np.isfinite(lam).all(axis=-1) & (lam[..., 0] > _SINGULAR_RATIO * lam[..., -1])
        regular = bool(ok.all())
    if not regular:
        k = np.unravel_index(int(np.argmin(ok)), ok.shape) if lam.ndim > 1 else ()
        where = "" if q is None else f" at q = {np.round(np.asarray(q)[k], 4).tolist()}"
        raise SingularMassMatrixError(
            f"M(q) is not positive definite{where} (eigenvalues {lam[k].tolist()}); "
            "the mass matrix must satisfy eq (2)"
        )
    Ut = np.ascontiguousarray(U.swapaxes(-1, -2))  # a view of dsyevd's Fortran-ordered U
    U = np.ascontiguousarray(U)
    s = np.sqrt(lam)
    if lam.ndim == 1:  # one configuration: the same products without broadcast indexing
        T, T_inv = (U / s).dot(Ut), (U * s).dot(Ut)
        dT_inv = None if dM is None else U @ ((Ut @ dM @ U) / (s[:, None] + s)) @ Ut
        return lam, U, Ut, T, T_inv, dT_inv
    T = (U / s[..., None, :]) @ Ut
    T_inv = (U * s[..., None, :]) @ Ut
    if dM is None:
        return lam, U, Ut, T, T_inv, None
    Ui, Uti = U[..., None, :, :], Ut[..., None, :, :]
    denominator = (s[..., :, None] + s[..., None, :])[..., None, :, :]
    dT_inv = Ui @ ((Uti @ dM @ Ui) / denominator) @ Uti
    return lam, U, Ut, T, T_inv, dT_inv


def geometry_from_terms(terms: ModelTerms) -> MomentumGeometry:
    """:class:`MomentumGeometry` from precomputed model terms (one eigendecomposition): the
    compiled twin when :func:`isstrack_pin.kernels.compiled`, else :func:`momentum_factors`.
    Stacked terms (:meth:`ModelTerms.stack`) give a batch, by the plain form."""
    if terms.M.ndim == 2 and _kernels.compiled():
        try:
            if terms.tree_state is not None:  # ∂M/∂q rotated from the tree's state, O(n³)
                n = terms.M.shape[0]
                X = np.empty((n, n, n))
                lam, U, F, s = _kernels.geometry_tree_kernel(X, terms.M, *terms.tree_state)
            else:
                dM = np.ascontiguousarray(terms.dM)
                lam, U, F, X, s = _kernels.geometry_kernel(terms.M, dM)
        except (np.linalg.LinAlgError, ZeroDivisionError):
            pass  # non-finite M: the plain form below reports it
        else:
            if math.isfinite(lam[-1]) and lam[0] > _SINGULAR_RATIO * lam[-1]:
                g = MomentumGeometry(terms, F[1], F[2], None, lam, U, X, F[0])
                g.factors, g.s = F, s
                return g
    lam, U, Ut, T, T_inv, dT_inv = momentum_factors(terms.M, terms.dM, terms.q)
    return MomentumGeometry(terms, T, T_inv, dT_inv, lam, U, None, Ut)


def stacked_geometry(terms: Sequence[ModelTerms]) -> MomentumGeometry:
    """The geometry at N configurations at once (leading axis N), by the plain form: what
    the recorder needs at its output samples."""
    return geometry_from_terms(ModelTerms.stack(terms))


def momentum_geometry(model: RobotModel, q: ArrayLike) -> MomentumGeometry:
    """The momentum geometry of ``model`` at configuration ``q`` (shape (n,)).

    Raises:
        ConfigurationError: ``q`` has the wrong length or non-finite entries.
        SingularMassMatrixError: M(q) is not positive definite.
    """
    return geometry_from_terms(model.terms(q))
