"""Small symmetric eigenproblems for the kernels, warm-started from the last sample.

At a 1 kHz sample each matrix whose eigenvalues the step needs (M; the flow-margin matrix of
(20); L = φT + D of the exponential scheme; D) is within O(h) of the last sample's, so the
last sample's eigenvectors are an excellent start, which no library eigensolver accepts
(numpy, scipy and numba all call LAPACK's ``dsyevd``, whose fixed cost of workspace queries
and copies is 3–6 µs for n = 7, most of the time such a solve takes). Hence:

* :func:`eigh_warm`, the whole decomposition, for n ≤ :data:`WARM_MAX`: the matrix rotated
  into the orthonormalised warm basis is diagonal up to O(h) and a cyclic Jacobi method
  (quadratic convergence) finishes it in two or three sweeps. Jacobi is also the more
  accurate method on positive definite matrices (small eigenvalues to high relative
  accuracy; Demmel and Veselić, SIAM J. Matrix Anal. Appl. 13 (1992)). Above ``WARM_MAX``,
  where a Jacobi sweep costs more than LAPACK, the warm basis is refined instead by the
  iteration of Ogita and Aishima (Japan J. Indust. Appl. Math. 35 (2018), Algorithm 1):
  four matrix products per iteration (BLAS above ``_linalg.SMALL``), quadratic convergence,
  three iterations from the last sample's eigenvectors and two from their extrapolation over
  the last two samples (:func:`extrapolated_basis_to`; 48 DOF: 60–100 against 180–200 µs for
  ``dsyevd``).
* :func:`lambda_min_warm`, the smallest eigenvalue alone (the flow margin), for any n (its
  work, an LU solve per iteration and a Cholesky factorisation, is a fraction of the
  eigenvectors LAPACK would compute: 50 against 230 µs at n = 48): Rayleigh-quotient
  iteration from the last eigenvector (cubic convergence: one iteration), then a
  **certificate**: a Cholesky factorisation of A − (σ − δ)I, δ = 10⁻¹³‖A‖_F, proves that no
  eigenvalue lies below σ − δ, and σ, a Rayleigh quotient, is at least λ_min. Without the
  certificate (the iteration found another eigenvalue, e.g. where two cross) the answer is
  LAPACK's.

Otherwise (above ``COLD_MAX`` without a start, or for a matrix that does not converge or
certify) LAPACK is used.
Tested against ``numpy.linalg.eigh`` in tests/test_eigen.py.
"""

from __future__ import annotations

import math

import numpy as np

from ._linalg import SMALL, mm
from ._linalg import jit_kernel as _jit

__all__ = [
    "COLD_MAX",
    "MAX_SWEEPS",
    "WARM_MAX",
    "eigh_warm",
    "extrapolated_basis_to",
    "lambda_min_warm",
]

#: Largest n solved here from a warm start (above it LAPACK's blocked code is faster).
WARM_MAX = 10
#: Largest n solved here without a start (a cold Jacobi method needs 5–8 sweeps).
COLD_MAX = 4
#: Sweeps after which the Jacobi method hands the matrix to LAPACK (a warm start needs 2–3).
MAX_SWEEPS = 20
#: Rayleigh-quotient iterations before the certificate (a warm start needs 1).
MAX_RQI = 4
#: The iteration stops at a residual ‖Ax − σx‖ below this times ‖A‖_F: σ is then within
#: ‖Ax − σx‖²/gap of λ_min (gap: to the next eigenvalue), 10⁻²⁰‖A‖²_F/gap, rounding for any
#: gap above 10⁻⁴‖A‖_F (closer, the certificate may fail and LAPACK answers). One iteration
#: from a 1 kHz sample's start gets there; 10⁻¹⁴, the eigenvector's rounding, needed two.
_RQI_DONE = 1e-10
#: Refinement iterations above ``WARM_MAX`` before the matrix goes to LAPACK (a 1 kHz
#: sample's start needs 3).
MAX_REFINE = 4
#: A correction of this size leaves an error of about its square (rounding): the last one.
_REFINED = 1e-8
#: A start whose first correction exceeds this is too far for the iteration (or two
#: eigenvalues are too close for it to separate them): LAPACK solves the matrix.
_REFINE_START = 0.1
#: Start columns whose Rayleigh quotients are closer than this times max |λ| mark equal (or
#: all but equal) eigenvalues: LAPACK solves the matrix (a 48-DOF chain's closest pair is
#: 7.6e-8 apart, which the iteration separates).
_TIED_START = 1e-9

_EPS = 2.220446049250313e-16
_EPS2 = _EPS * _EPS


@_jit
def _finite_upper(A):
    n = A.shape[0]
    for a in range(n):
        for b in range(a, n):
            if not math.isfinite(A[a, b]):
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")


@_jit
def _frobenius(A):
    n = A.shape[0]
    acc = 0.0
    for a in range(n):
        for b in range(n):
            acc += A[a, b] * A[a, b]
    return math.sqrt(acc)


@_jit
def _sweeps(B, V):
    """Cyclic Jacobi rotations on the symmetric ``B`` (n, n), in place, accumulated into the
    columns of ``V``, until every off-diagonal entry is below ε·√|B_pp B_qq| (+ ε²‖B‖ for
    a zero diagonal). Returns whether that happened within :data:`MAX_SWEEPS` sweeps."""
    n = B.shape[0]
    floor2 = (_EPS2 * _frobenius(B)) ** 2 + 1e-300
    for _ in range(MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = B[p, q]
                app, aqq = B[p, p], B[q, q]
                if apq * apq <= _EPS2 * abs(app * aqq) + floor2:
                    continue
                rotated = True
                theta = (aqq - app) / (2.0 * apq)
                if abs(theta) > 1e8:  # sqrt(θ² + 1) = |θ| and c = 1 in double precision
                    t = 0.5 / theta
                    c = 1.0
                else:
                    t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                    c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # rows and columns p, q of B (symmetric), columns of V
                    if k != p and k != q:
                        bkp, bkq = B[k, p], B[k, q]
                        x = c * bkp - s * bkq
                        y = s * bkp + c * bkq
                        B[k, p] = x
                        B[p, k] = x
                        B[k, q] = y
                        B[q, k] = y
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
                B[p, p] = app - t * apq
                B[q, q] = aqq + t * apq
                B[p, q] = 0.0
                B[q, p] = 0.0
        if not rotated:
            return True
    return False


@_jit
def _orthonormal_to(V, W):
    """V = the columns of ``W`` orthonormalised (modified Gram–Schmidt), so that rounding in
    a basis carried from sample to sample never accumulates."""
    n = W.shape[0]
    V[:, :] = W
    for j in range(n):
        for i in range(j):
            dot = 0.0
            for a in range(n):
                dot += V[a, i] * V[a, j]
            for a in range(n):
                V[a, j] -= dot * V[a, i]
        norm = 0.0
        for a in range(n):
            norm += V[a, j] * V[a, j]
        norm = 1.0 / math.sqrt(norm)
        for a in range(n):
            V[a, j] *= norm


@_jit
def _lapack_eigh(A):
    lam, U = np.linalg.eigh(A)
    return lam, np.ascontiguousarray(U)


@_jit
def _ascending(lam, V):
    """(λ ascending, U): the eigenvalues ``lam`` (n,) sorted and the columns of ``V`` (n, n)
    in the same order, as new arrays."""
    n = lam.shape[0]
    order = np.argsort(lam)
    lam_sorted = np.empty(n)
    U = np.empty((n, n))
    for j in range(n):
        k = order[j]
        lam_sorted[j] = lam[k]
        for a in range(n):
            U[a, j] = V[a, k]
    return lam_sorted, U


@_jit
def extrapolated_basis_to(out, W, W_prev):
    """out = 2W − W_prev (n, n), with each column of ``W_prev`` (the basis two samples back)
    signed as W's (the last sample's): the start of this sample's eigensolver, O(h²) from its
    eigenvectors where W is O(h) (a 48-DOF chain: a first correction of 8e-6 against 1e-3,
    two refinement iterations instead of three). Not orthonormal; the solvers do not need it."""
    n = W.shape[0]
    for j in range(n):
        dot = 0.0
        for a in range(n):
            dot += W[a, j] * W_prev[a, j]
        sign = 1.0 if dot >= 0.0 else -1.0
        for a in range(n):
            out[a, j] = 2.0 * W[a, j] - sign * W_prev[a, j]


@_jit
def _tied_start(X, AX):
    """Whether two of the Rayleigh quotients xᵢᵀAxᵢ/xᵢᵀxᵢ of the start's columns (``AX`` =
    AX) lie within ``_TIED_START`` of max |λ| of each other: equal eigenvalues (a two-armed
    robot's mirrored arms, a gripper's two fingers), which the iteration cannot separate.
    Asked after the first product, so that such a matrix goes to LAPACK for one product's
    cost, not an iteration's."""
    n = X.shape[0]
    q = np.empty(n)
    top = 0.0
    for i in range(n):
        num = 0.0
        den = 0.0
        for a in range(n):
            num += X[a, i] * AX[a, i]
            den += X[a, i] * X[a, i]
        q[i] = num / den
        top = max(top, abs(q[i]))
    q.sort()
    for i in range(n - 1):
        if not q[i + 1] - q[i] > _TIED_START * top:
            return True
    return False


@_jit
def _refined(A, W):
    """(converged, λ ascending (n,), U (n, n)) of the symmetric ``A`` (upper triangle read)
    from the basis ``W`` close to its eigenvectors, by Ogita and Aishima's iteration: with G
    = XᵀX and S = XᵀAX, λ̃ᵢ = Sᵢᵢ/Gᵢᵢ and X ← X(I + E), Eᵢⱼ = (Sᵢⱼ − λ̃ⱼGᵢⱼ)/(λ̃ⱼ − λ̃ᵢ) for
    i < j, Eⱼᵢ = −Gᵢⱼ − Eᵢⱼ and Eᵢᵢ = (1 − Gᵢᵢ)/2 (so E + Eᵀ = I − G: X stays orthonormal to
    second order, also where two eigenvalues are close and Eᵢⱼ carries rounding over their
    gap; S and G are symmetrised first). ``converged`` is False for equal eigenvalues
    (:func:`_tied_start`, after one product), when the first correction exceeds
    ``_REFINE_START`` or is not finite, or when ``MAX_REFINE`` iterations do not bring it
    below ``_REFINED``."""
    n = A.shape[0]
    As = np.empty((n, n))
    for a in range(n):
        for b in range(a, n):
            As[a, b] = A[a, b]
            As[b, a] = A[a, b]
    X = np.empty((n, n))
    Xt = np.empty((n, n))  # (products of C-ordered operands only: one compiled product)
    for a in range(n):
        for b in range(n):
            X[a, b] = W[a, b]
    E = np.empty((n, n))
    lam = np.empty(n)
    for it in range(MAX_REFINE):
        for a in range(n):
            for b in range(n):
                Xt[a, b] = X[b, a]
        AX = mm(As, X)
        if it == 0 and _tied_start(X, AX):
            break
        S = mm(Xt, AX)
        G = mm(Xt, X)
        for i in range(n):
            lam[i] = S[i, i] / G[i, i]
        big = 0.0
        for i in range(n):
            E[i, i] = 0.5 * (1.0 - G[i, i])
            for j in range(i + 1, n):
                g = 0.5 * (G[i, j] + G[j, i])
                e = (0.5 * (S[i, j] + S[j, i]) - lam[j] * g) / (lam[j] - lam[i])
                E[i, j] = e
                E[j, i] = -g - e
                ae = abs(e)
                if not ae <= big:  # (a NaN stays infinite)
                    big = ae if ae == ae else math.inf
        if not big < _REFINE_START:
            break
        X += mm(X, E)
        if big < _REFINED:
            lam_sorted, U = _ascending(lam, X)
            return True, lam_sorted, U
    return False, lam, X


@_jit
def eigh_warm(A, W):
    """(λ ascending (n,), U (n, n) with A = U diag(λ) Uᵀ) of the symmetric ``A``, started
    from the basis ``W`` (n, n; its columns, e.g. the last sample's U: Jacobi sweeps up to
    :data:`WARM_MAX`, the refinement :func:`_refined` above, LAPACK where that does not
    converge) or, with ``W`` of another shape, from the identity (for n ≤ :data:`COLD_MAX`;
    LAPACK above). Reads A's upper triangle only when it solves A itself (LAPACK reads the
    lower one). Raises
    ``numpy.linalg.LinAlgError`` for a non-finite A, as ``numpy.linalg.eigh`` does."""
    n = A.shape[0]
    warm = W.shape[0] == n and W.shape[1] == n
    if n > WARM_MAX and warm:
        _finite_upper(A)
        converged, lam, U = _refined(A, W)
        if converged:
            return lam, U
        return _lapack_eigh(A)
    if n > WARM_MAX or not (warm or n <= COLD_MAX):
        return _lapack_eigh(A)
    _finite_upper(A)
    B = np.empty((n, n))
    V = np.empty((n, n))
    if warm:  # B = Vᵀ A V, V = W orthonormalised
        _orthonormal_to(V, W)
        AV = np.empty((n, n))
        for a in range(n):
            for c in range(n):
                acc = 0.0
                for b in range(n):
                    acc += (A[a, b] if a <= b else A[b, a]) * V[b, c]
                AV[a, c] = acc
        for c in range(n):
            for d in range(c, n):
                acc = 0.0
                for a in range(n):
                    acc += V[a, c] * AV[a, d]
                B[c, d] = acc
                B[d, c] = acc
    else:
        for a in range(n):
            for b in range(a, n):
                B[a, b] = A[a, b]
                B[b, a] = A[a, b]
        V[:, :] = 0.0
        for a in range(n):
            V[a, a] = 1.0
    if not _sweeps(B, V):
        return _lapack_eigh(A)
    lam_raw = np.empty(n)
    for a in range(n):
        lam_raw[a] = B[a, a]
    return _ascending(lam_raw, V)


@_jit
def _shifted_solve(A, sigma, x, z, LU):
    """z = (A − σI)⁻¹ x by Gaussian elimination with partial pivoting into scratch ``LU``
    (LAPACK's ``dgesv`` above ``SMALL``: 16.5 against 22.5 µs at n = 48); returns False when
    a pivot vanishes (σ is an eigenvalue to working precision)."""
    n = A.shape[0]
    if n > SMALL:
        for a in range(n):
            for b in range(n):
                LU[a, b] = A[a, b]
            LU[a, a] -= sigma
        try:
            z[:] = np.linalg.solve(LU, x)
        except Exception:  # numpy.linalg.LinAlgError: singular
            return False
        return True
    for a in range(n):
        for b in range(n):
            LU[a, b] = A[a, b]
        LU[a, a] -= sigma
        z[a] = x[a]
    for k in range(n):
        p, big = k, abs(LU[k, k])
        for a in range(k + 1, n):
            if abs(LU[a, k]) > big:
                p, big = a, abs(LU[a, k])
        if big == 0.0:
            return False
        if p != k:
            for b in range(n):
                LU[k, b], LU[p, b] = LU[p, b], LU[k, b]
            z[k], z[p] = z[p], z[k]
        inv = 1.0 / LU[k, k]
        for a in range(k + 1, n):
            f = LU[a, k] * inv
            if f != 0.0:
                for b in range(k + 1, n):
                    LU[a, b] -= f * LU[k, b]
                z[a] -= f * z[k]
    for k in range(n - 1, -1, -1):
        acc = z[k]
        for b in range(k + 1, n):
            acc -= LU[k, b] * z[b]
        z[k] = acc / LU[k, k]
    return True


@_jit
def _positive_definite(A, shift, LU):
    """Whether A − shift·I has a Cholesky factor (is positive definite), in scratch ``LU``."""
    n = A.shape[0]
    for j in range(n):
        acc = A[j, j] - shift
        for k in range(j):
            acc -= LU[j, k] * LU[j, k]
        if not acc > 0.0:
            return False
        d = math.sqrt(acc)
        LU[j, j] = d
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= LU[i, k] * LU[j, k]
            LU[i, j] = acc / d
    return True


@_jit
def lambda_min_warm(A, v, v_out):
    """λ_min of the symmetric ``A`` (n, n; both triangles read), from the unit vector ``v``
    (the last sample's eigenvector of λ_min; another shape: no start), with the eigenvector
    (to a residual of :data:`_RQI_DONE` ‖A‖_F) written into ``v_out`` when it has shape (n,)
    (module docstring: Rayleigh-quotient
    iteration and a Cholesky certificate; LAPACK otherwise). Raises
    ``numpy.linalg.LinAlgError`` for a non-finite A."""
    n = A.shape[0]
    keep = v_out.shape[0] == n
    norm = 0.0
    if v.shape[0] == n:  # (any n: a few O(n³/3) solves, no eigenvectors)
        for a in range(n):
            norm += v[a] * v[a]
    if norm > 0.0 and math.isfinite(norm):  # a start (a Rayleigh quotient needs x ≠ 0)
        _finite_upper(A)
        x, y, z = np.empty(n), np.empty(n), np.empty(n)
        LU = np.empty((n, n))
        norm = 1.0 / math.sqrt(norm)
        for a in range(n):
            x[a] = v[a] * norm
        scale = _frobenius(A)
        sigma = 0.0
        for it in range(MAX_RQI + 1):
            sigma = 0.0
            for a in range(n):
                acc = 0.0
                for b in range(n):
                    acc += A[a, b] * x[b]
                y[a] = acc
                sigma += x[a] * acc
            res = 0.0
            for a in range(n):
                res += (y[a] - sigma * x[a]) ** 2
            if math.sqrt(res) <= _RQI_DONE * scale or it == MAX_RQI:
                break
            if not _shifted_solve(A, sigma, x, z, LU):
                break
            norm = 0.0
            for a in range(n):
                norm += z[a] * z[a]
            norm = 1.0 / math.sqrt(norm)
            for a in range(n):
                x[a] = z[a] * norm
        if _positive_definite(A, sigma - (1e-13 * scale + 1e-300), LU):
            if keep:
                v_out[:] = x
            return sigma
    if keep:
        lam, U = eigh_warm(A, np.empty((0, 0)))
        v_out[:] = U[:, 0]
        return lam[0]
    if n <= COLD_MAX:
        return eigh_warm(A, np.empty((0, 0)))[0][0]
    return np.linalg.eigvalsh(A)[0]
