"""The kernels' warm-started symmetric eigensolvers (isstrack_pin/kernels/_eigen.py), against
numpy.linalg.eigh: the decomposition from no start, a nearby basis and an unrelated one; the
smallest eigenvalue by Rayleigh-quotient iteration with its certificate, including starts
that lead the iteration to another eigenvalue; degenerate and semidefinite matrices; and the
error a non-finite matrix raises."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import kernels as _kernels

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="the test extra installs numba")


@pytest.fixture(scope="module")
def eig():
    from isstrack_pin.kernels import _eigen

    return _eigen


def _spd(n, rng, cond=1e3):
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ np.diag(np.geomspace(1.0, cond, n)) @ Q.T


def _rotation(n, rng, angle):
    """An orthogonal matrix exp(angle·K), K skew with unit-size entries."""
    K = rng.standard_normal((n, n))
    K = angle * (K - K.T) / 2
    w, V = np.linalg.eig(K)
    return np.real(V @ np.diag(np.exp(w)) @ np.linalg.inv(V))


def _check_decomposition(A, lam, U):
    """λ equal to LAPACK's and U diag(λ) Uᵀ equal to A to 1e-13 of A's size, U orthonormal
    to 1e-13."""
    n = A.shape[0]
    scale = np.abs(A).max()
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(A), rtol=0, atol=1e-13 * scale)
    assert np.all(np.diff(lam) >= 0), "ascending"
    np.testing.assert_allclose(U.T @ U, np.eye(n), rtol=0, atol=1e-13)
    np.testing.assert_allclose(U @ np.diag(lam) @ U.T, A, rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 10])
def test_eigh_warm_from_no_start_a_near_basis_and_an_unrelated_one(eig, n):
    rng = np.random.default_rng(n)
    A = _spd(n, rng)
    U0 = np.linalg.eigh(A)[1]
    B = A + 1e-3 * np.abs(A).max() * _spd(n, rng, cond=10.0)  # the next sample's matrix
    for W in (np.empty((0, 0)), U0, _rotation(n, rng, 1.0) @ U0, np.eye(n)):
        lam, U = eig.eigh_warm(B, np.ascontiguousarray(W))
        _check_decomposition(B, lam, U)


def test_eigh_warm_orthonormalises_a_drifted_start(eig):
    """A basis carried over many samples picks up rounding; the start is orthonormalised, so
    the result is exact however far the start is from orthonormal (here 1e-6)."""
    rng = np.random.default_rng(3)
    A = _spd(7, rng)
    W = np.linalg.eigh(A)[1] + 1e-6 * rng.standard_normal((7, 7))
    lam, U = eig.eigh_warm(A, W)
    _check_decomposition(A, lam, U)


def test_eigh_warm_on_degenerate_and_semidefinite_matrices(eig):
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    for spectrum in ([1, 1, 1, 2, 2, 3], [0, 0, 1, 1, 5, 5], [0] * 6, [1e-14, 1, 1, 1, 1, 1]):
        A = Q @ np.diag(np.array(spectrum, dtype=float)) @ Q.T
        A = (A + A.T) / 2
        for W in (np.empty((0, 0)), Q, np.eye(6)):
            lam, U = eig.eigh_warm(A, W)
            _check_decomposition(A, lam, U)


@pytest.mark.parametrize("n", [11, 16, 24, 48])
def test_eigh_warm_above_warm_max_refines_a_near_basis(eig, n):
    """Above WARM_MAX the last sample's basis is refined (Ogita–Aishima) in at most
    MAX_REFINE iterations; an unrelated start, or none, goes to LAPACK."""
    rng = np.random.default_rng(5 + n)
    A = _spd(n, rng, cond=1e2)
    U0 = np.linalg.eigh(A)[1]
    B = A + 1e-4 * np.abs(A).max() * _spd(n, rng, cond=10.0)  # the next sample's matrix
    converged, lam, U = eig._refined(B, np.ascontiguousarray(U0))
    assert converged
    _check_decomposition(B, lam, U)
    far = np.ascontiguousarray(_rotation(n, rng, 1.0) @ U0)
    assert not eig._refined(B, far)[0]  # too far for the iteration: LAPACK's answer
    for W in (U0, far, np.eye(n), np.empty((0, 0))):
        lam, U = eig.eigh_warm(B, np.ascontiguousarray(W))
        _check_decomposition(B, lam, U)


def test_eigh_warm_refinement_where_eigenvalues_are_close_or_equal(eig):
    """Two eigenvalues 1e-7 of λ_max apart (a 48-DOF chain has such a pair) are separated
    from a start 1e-5 off, with U orthonormal to rounding (the correction's symmetric part
    is I − UᵀU exactly); two equal ones, or 1e-12 apart, go to LAPACK after one product."""
    rng = np.random.default_rng(8)
    n = 20
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    spectrum = np.geomspace(1.0, 1e3, n)
    start = np.ascontiguousarray(_rotation(n, rng, 1e-5) @ Q)
    for gap, refined in ((1e-7, True), (1e-12, False), (0.0, False)):
        lam0 = spectrum.copy()
        lam0[4] = lam0[3] + gap * lam0[-1]
        A = Q @ np.diag(lam0) @ Q.T
        A = (A + A.T) / 2
        assert eig._refined(A, start)[0] == refined, gap
        # equal (or all but equal) eigenvalues are seen after one product, not an iteration
        assert eig._tied_start(start, np.ascontiguousarray(A @ start)) == (gap < 1e-9), gap
        lam, U = eig.eigh_warm(A, start)
        _check_decomposition(A, lam, U)


@pytest.mark.parametrize("n", [2, 5, 7, 10, 24])
def test_lambda_min_warm_equals_lapack_from_good_and_bad_starts(eig, n):
    rng = np.random.default_rng(10 + n)
    S = rng.standard_normal((n, n))
    A = _spd(n, rng) - 0.5 * (S + S.T)  # indefinite, as the flow-margin matrix may be
    U = np.linalg.eigh(A)[1]
    B = A + 1e-3 * (S @ S.T) / n
    want = np.linalg.eigvalsh(B)[0]
    scale = np.abs(B).max()
    out = np.empty(n)
    # the last sample's eigenvector, an eigenvector of another eigenvalue (the iteration
    # converges there: the certificate fails and LAPACK answers), a zero vector, none
    for start in (U[:, 0], U[:, -1], np.zeros(n), np.empty(0)):
        got = eig.lambda_min_warm(B, np.ascontiguousarray(start), out)
        assert abs(got - want) <= 1e-13 * scale, (start, got, want)
        np.testing.assert_allclose(B @ out, got * out, rtol=0, atol=1e-12 * scale)
        assert abs(np.linalg.norm(out) - 1.0) < 1e-12
    got = eig.lambda_min_warm(B, np.ascontiguousarray(U[:, 0]), np.empty(0))  # not kept
    assert abs(got - want) <= 1e-13 * scale


def test_lambda_min_warm_where_the_two_smallest_cross(eig):
    """At an eigenvalue crossing the last sample's eigenvector belongs to the eigenvalue that
    is now the second smallest: the answer is still λ_min."""
    Q, _ = np.linalg.qr(np.random.default_rng(6).standard_normal((4, 4)))
    before = Q @ np.diag([1.0, 1.01, 3.0, 4.0]) @ Q.T
    after = Q @ np.diag([1.02, 1.0, 3.0, 4.0]) @ Q.T  # the first two exchanged order
    v = np.linalg.eigh(before)[1][:, 0]
    out = np.empty(4)
    got = eig.lambda_min_warm(after, np.ascontiguousarray(v), out)
    assert abs(got - 1.0) < 1e-14
    np.testing.assert_allclose(abs(out @ Q[:, 1]), 1.0, atol=1e-12)


def test_non_finite_matrices_raise_linalg_error(eig):
    A = np.eye(3)
    A[0, 2] = np.nan
    with pytest.raises(np.linalg.LinAlgError):
        eig.eigh_warm(A, np.eye(3))
    with pytest.raises(np.linalg.LinAlgError):
        eig.lambda_min_warm(A, np.ones(3) / np.sqrt(3.0), np.empty(3))


def test_extrapolated_basis_is_second_order_and_sign_safe(eig):
    """2U₁ − U₀ along a smooth path of matrices is O(h²) from the next eigenvectors, where U₁
    is O(h); a column of U₀ with the other sign is flipped first (LAPACK's signs are
    arbitrary); the refinement from that start converges."""
    rng = np.random.default_rng(9)
    n = 24
    A0, A1 = _spd(n, rng, cond=1e2), _spd(n, rng, cond=1e2)

    def basis(t):
        U = np.linalg.eigh(A0 + t * A1)[1]
        return U * np.sign(U[0])  # a continuous choice of signs along the path

    h = 1e-4
    U0, U1, U2 = basis(0.0), basis(h), basis(2 * h)
    U0[:, 3] *= -1.0
    out = np.empty((n, n))
    eig.extrapolated_basis_to(out, U1, U0)
    assert np.abs(out - U2).max() < 0.02 * np.abs(U1 - U2).max()  # O(h²) against O(h)
    converged, lam, U = eig._refined(A0 + 2 * h * A1, out)
    assert converged
    _check_decomposition(A0 + 2 * h * A1, lam, U)
