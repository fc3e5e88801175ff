"""Array helpers of the plain formulas: products and eigendecompositions that take one
configuration (vectors (n,), matrices (n, n)) or a batch of them (a leading axis N), so that
each formula is written once for the controller and for the recorder's batches.

For one configuration they make the calls a hand-written numpy formula would (one BLAS or
LAPACK call): the per-sample numbers are those of the unbatched arithmetic. One matrix times a
vector or a matrix goes through ``ndarray.dot``, which on the small matrices of a robot costs
half of ``@`` (numpy's ``matmul`` ufunc has the larger per-call overhead: 0.5 against 1.1 µs
for 7 × 7).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import Matrix, Vector

__all__ = [
    "dot",
    "matmul",
    "matvec",
    "symmetric_eigh",
    "symmetric_eigvalsh",
    "transpose",
    "weighted_sum",
]


def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x over the last axes: A (..., m, n), x (..., n) → (..., m), with broadcasting.

    For one vector x (n,), A of any leading shape is multiplied as one (⋯·m, n) matrix (one
    BLAS call, e.g. the n rows (∂T⁻¹/∂qᵢ) p of A(q, p)ᵀ at once)."""
    if x.ndim == 1:
        if A.ndim == 2:
            return A.dot(x)
        return A.reshape(-1, A.shape[-1]).dot(x).reshape(A.shape[:-1])
    return (A @ x[..., None])[..., 0]


def matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B over the last two axes, with broadcasting (``A @ B``; one pair of matrices by
    ``ndarray.dot``)."""
    if A.ndim == 2 and B.ndim == 2:
        return A.dot(B)
    return A @ B


def weighted_sum(w: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Σᵢ wᵢ A[..., i, :, :] for A (..., n, a, b) and w (..., n): shape (..., a, b)."""
    if w.ndim == 1 and A.ndim == 3:
        n, a, b = A.shape
        return w.dot(A.reshape(n, a * b)).reshape(a, b)
    return np.einsum("...i,...iab->...ab", w, A)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray | float:
    """a · b over the last axis: a float for vectors (n,), shape (N,) for batches (N, n)."""
    if a.ndim == 1 and b.ndim == 1:
        return float(a.dot(b))
    return np.einsum("...a,...a->...", a, b)


def transpose(A: np.ndarray) -> np.ndarray:
    """Aᵀ over the last two axes (a view)."""
    return A.swapaxes(-1, -2)


_DSYEVD: Any = None


def _dsyevd() -> Any:
    """scipy's ``dsyevd``, imported on first use (scipy.linalg takes about 0.25 s to import,
    which a compiled control loop never needs)."""
    global _DSYEVD
    if _DSYEVD is None:
        from scipy.linalg.lapack import dsyevd

        _DSYEVD = dsyevd
    return _DSYEVD


def symmetric_eigh(A: Matrix) -> tuple[Vector, Matrix]:
    """Eigenvalues (ascending) and eigenvectors (columns) of a symmetric matrix (n, n), or of
    a stack (..., n, n).

    One matrix: LAPACK's divide-and-conquer ``dsyevd`` called directly, the same result as
    ``numpy.linalg.eigh`` at half its per-call overhead on the small matrices of a control
    loop. A stack: ``numpy.linalg.eigh`` (one call for all)."""
    if A.ndim != 2:
        return np.linalg.eigh(A)
    lam, U, info = (_DSYEVD or _dsyevd())(A)
    if info != 0:
        return np.linalg.eigh(A)  # raises LinAlgError or handles the corner case itself
    return lam, U


def symmetric_eigvalsh(A: Matrix) -> Vector:
    """Eigenvalues (ascending) of a symmetric matrix (``dsyevd`` without vectors), or of a
    stack (``numpy.linalg.eigvalsh``)."""
    if A.ndim != 2:
        return np.linalg.eigvalsh(A)
    lam, _, info = (_DSYEVD or _dsyevd())(A, compute_v=0)
    return lam if info == 0 else np.linalg.eigvalsh(A)
