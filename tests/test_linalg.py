"""isstrack_pin.geometry.linalg: the products and eigendecompositions of the plain formulas,
for one configuration and for a batch, against numpy's own forms written out (einsum, eigh)."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin.geometry.linalg import (
    dot,
    matmul,
    matvec,
    symmetric_eigh,
    symmetric_eigvalsh,
    transpose,
    weighted_sum,
)

TOL = 1e-13


@pytest.fixture
def rng():
    return np.random.default_rng(17)


def test_matvec_in_every_shape(rng):
    n, N = 5, 3
    A, B, x, X = (rng.standard_normal(s) for s in ((n, n), (N, n, n), (n,), (N, n)))
    C = rng.standard_normal((N, 2, n, n))  # leading axes, one vector for all
    np.testing.assert_allclose(matvec(A, x), np.einsum("ab,b->a", A, x), rtol=0, atol=TOL)
    np.testing.assert_allclose(matvec(B, x), np.einsum("kab,b->ka", B, x), rtol=0, atol=TOL)
    np.testing.assert_allclose(matvec(C, x), np.einsum("kjab,b->kja", C, x), rtol=0, atol=TOL)
    np.testing.assert_allclose(matvec(B, X), np.einsum("kab,kb->ka", B, X), rtol=0, atol=TOL)
    np.testing.assert_allclose(matvec(A, X), np.einsum("ab,kb->ka", A, X), rtol=0, atol=TOL)


def test_matmul_dot_transpose_and_weighted_sum(rng):
    n, N = 4, 3
    A, B, S = (rng.standard_normal(s) for s in ((n, n), (n, n), (N, n, n)))
    np.testing.assert_allclose(matmul(A, B), np.einsum("ab,bc->ac", A, B), rtol=0, atol=TOL)
    np.testing.assert_allclose(matmul(S, B), np.einsum("kab,bc->kac", S, B), rtol=0, atol=TOL)
    np.testing.assert_allclose(matmul(A, S), np.einsum("ab,kbc->kac", A, S), rtol=0, atol=TOL)
    np.testing.assert_array_equal(transpose(S), np.einsum("kab->kba", S))
    x, y, X = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal((N, n))
    d = dot(x, y)
    assert isinstance(d, float) and d == pytest.approx(float(np.sum(x * y)), abs=TOL)
    np.testing.assert_allclose(dot(X, X), np.sum(X * X, axis=1), rtol=0, atol=TOL)
    W = rng.standard_normal((n, 2, 3))
    np.testing.assert_allclose(weighted_sum(x, W), np.einsum("i,iab->ab", x, W), rtol=0, atol=TOL)
    WN = rng.standard_normal((N, n, 2, 3))
    np.testing.assert_allclose(
        weighted_sum(X, WN), np.einsum("ki,kiab->kab", X, WN), rtol=0, atol=TOL
    )


def test_symmetric_eigendecompositions(rng):
    R = rng.standard_normal((3, 6, 6))
    S = R @ R.swapaxes(-1, -2) + np.eye(6)
    for A in (S[0], S):
        lam, U = symmetric_eigh(A)
        np.testing.assert_allclose(lam, np.linalg.eigvalsh(A), rtol=1e-12, atol=0)
        np.testing.assert_allclose(U @ (lam[..., None] * U.swapaxes(-1, -2)), A, atol=1e-12)
        np.testing.assert_allclose(symmetric_eigvalsh(A), np.linalg.eigvalsh(A), rtol=1e-12)
