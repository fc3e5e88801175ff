"""Loop helpers shared by the numba kernels: small matrix products without BLAS's per-call
cost (BLAS above :data:`SMALL`), in-place forms writing into scratch, and congruences.

Not a twin of any plain module: these are the kernels' own arithmetic, tested through the
kernels that use them (tests/test_twins.py).
"""

from __future__ import annotations

import math

import numpy as np

from .cache import jit

__all__ = [
    "SMALL",
    "all_finite",
    "congruence",
    "congruent_to",
    "eig_rows3_to",
    "eig_rows_to",
    "jit_kernel",
    "mm",
    "mm_to",
    "mtv",
    "mtv_to",
    "mv",
    "mv_to",
]

#: numba.njit with the cache keyed on the version and every kernel file (:mod:`.cache`).
#: ``reassoc`` alone of the fast-math flags: a sum may be reordered, so that the loops' dot
#: products and eliminations vectorise (a 48 × 48 matrix times a vector: 1.55 → 0.47 µs; the
#: 48-DOF sample 820 → 687 µs). Infinities and NaN keep IEEE semantics (the kernels' finiteness
#: checks rely on them); results move by rounding only, ~1e-15 relative.
jit_kernel = jit(nogil=True, error_model="numpy", fastmath={"reassoc"})
_jit = jit_kernel

#: Below this size, matrix products are loops (BLAS's per-call cost dominates there).
SMALL = 16


@_jit
def mm(A, B):
    """A @ B: loops for small matrices, BLAS above ``SMALL``."""
    n, k = A.shape
    m = B.shape[1]
    if n > SMALL or m > SMALL:
        return A @ B
    out = np.zeros((n, m))
    for a in range(n):
        for c in range(k):
            x = A[a, c]
            for b in range(m):
                out[a, b] += x * B[c, b]
    return out


@_jit
def mv(A, x):
    """A x by loops (no BLAS call overhead on the small matrices of a robot)."""
    n, m = A.shape
    out = np.zeros(n)
    for a in range(n):
        acc = 0.0
        for b in range(m):
            acc += A[a, b] * x[b]
        out[a] = acc
    return out


@_jit
def mtv(A, x):
    """Aᵀ x by loops."""
    n, m = A.shape
    out = np.zeros(m)
    for a in range(n):
        xa = x[a]
        for b in range(m):
            out[b] += A[a, b] * xa
    return out


@_jit
def mv_to(out, A, x):
    """out = A x, in place."""
    n, m = A.shape
    for a in range(n):
        acc = 0.0
        for b in range(m):
            acc += A[a, b] * x[b]
        out[a] = acc


@_jit
def mtv_to(out, A, x):
    """out = Aᵀ x, in place."""
    n, m = A.shape
    out[:] = 0.0
    for a in range(n):
        xa = x[a]
        for b in range(m):
            out[b] += A[a, b] * xa


@_jit
def mm_to(out, A, B):
    """out = A B, in place (loops for small matrices, BLAS above ``SMALL``)."""
    n, k = A.shape
    m = B.shape[1]
    if n > SMALL or m > SMALL:
        out[:, :] = A @ B
        return
    out[:, :] = 0.0
    for a in range(n):
        for c in range(k):
            x = A[a, c]
            for b in range(m):
                out[a, b] += x * B[c, b]


@_jit
def eig_rows_to(out1, out2, N, X, v1, v2, c):
    """out1[i] = X[i] v1 (row i is Uᵀ (∂T⁻¹/∂qᵢ) p for v1 = Uᵀ p), and out2[i] = X[i] v2 and
    N += Σᵢ cᵢ X[i] where given (``v2`` or ``c`` empty: not formed), all in one pass over X
    (n, n, n): at n = 48 X is 0.9 MB, and a pass costs what its reads cost (both row sets 26
    against 2 × 22 µs in two passes)."""
    n = v1.shape[0]
    pair = v2.shape[0] == n
    summing = c.shape[0] == n
    for i in range(n):
        Xi = X[i]
        ci = c[i] if summing else 0.0
        for a in range(n):
            row = Xi[a]
            Na = N[a] if summing else row  # (written only when summing)
            s1 = 0.0
            s2 = 0.0
            for b in range(n):
                x = row[b]
                s1 += x * v1[b]
                if pair:
                    s2 += x * v2[b]
                if summing:
                    Na[b] += ci * x
            out1[i, a] = s1
            if pair:
                out2[i, a] = s2


@_jit
def eig_rows3_to(out1, out2, out3, N, X, v1, v2, v3, c):
    """:func:`eig_rows_to` for three vectors: out_k[i] = X[i] v_k (k = 1, 2, 3) and
    N += Σᵢ cᵢ X[i], in one pass over X (the sampled step's flow margin and law at one p̂:
    at n = 48 one pass where there were two, 43 against 2 × 33 µs)."""
    n = v1.shape[0]
    for i in range(n):
        Xi = X[i]
        ci = c[i]
        for a in range(n):
            row = Xi[a]
            Na = N[a]
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for b in range(n):
                x = row[b]
                s1 += x * v1[b]
                s2 += x * v2[b]
                s3 += x * v3[b]
                Na[b] += ci * x
            out1[i, a] = s1
            out2[i, a] = s2
            out3[i, a] = s3


@_jit
def congruent_to(out, P, A, transpose_sum):
    """out = Pᵀ A P, or Pᵀ (A + Aᵀ) P with ``transpose_sum``, by loops (n is small here)."""
    n = P.shape[0]
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for c in range(n):
                for d in range(n):
                    x = A[c, d] + A[d, c] if transpose_sum else A[c, d]
                    acc += P[c, a] * x * P[d, b]
            out[a, b] = acc


@_jit
def congruence(P, A):
    """PᵀAP, shape (n, n) (a Hessian in coordinates θ with r = Pθ)."""
    n = P.shape[0]
    if n > SMALL:
        return mm(mm(np.ascontiguousarray(P.T), A), P)
    out = np.empty((n, n))
    congruent_to(out, P, A, False)
    return out


@_jit
def all_finite(A):
    """Whether every entry of the matrix A is finite."""
    n, m = A.shape
    for i in range(n):
        for j in range(m):
            if not math.isfinite(A[i, j]):
                return False
    return True
