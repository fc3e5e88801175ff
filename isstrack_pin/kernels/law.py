"""The compiled twin of :mod:`isstrack_pin.control.law`: the control law (29), (32), (33),
(39) and the observer flow (20) in one call.

The law takes ∂T⁻¹/∂q in the form the products need, never the (n, n, n) array itself: the
rows (∂T⁻¹/∂qᵢ) v of A(q, v)ᵀ are R Uᵀ with R[i] = X[i] Uᵀ v, for X[i] = Uᵀ (∂T⁻¹/∂qᵢ) U in
any orthonormal basis U (M's eigenbasis, where the geometry kernel leaves it). Its second
input form, for the sampled step's prediction of the coming hold period, is ∂T⁻¹/∂q
extrapolated linearly between two samples, (1 + c) ∂T⁻¹/∂q − c ∂T⁻¹/∂q|prev, each in its own
eigenbasis; T and T⁻¹ are given separately (the predicted ones are not diagonal in U).
"""

from __future__ import annotations

import numpy as np

from ._linalg import eig_rows_to, mtv_to, mv_to
from ._linalg import jit_kernel as _jit
from .trajectories import sinusoid_kernel

__all__ = ["LAW_MATRICES", "LAW_VECTORS", "law_kernel", "law_sum_to", "law_to"]

#: Scratch sizes of :func:`law_to` (vectors, matrices).
LAW_VECTORS, LAW_MATRICES = 9, 4


@_jit
def _t_mv_to(out, A, T_eig, k, v):
    """out = A v, or with ``T_eig`` (4, n, n) given, the operator that ``T_eig`` holds in an
    orthonormal basis U: U T_eig[k] Uᵀ v with T_eig = [U, Uᵀ, UᵀTU, UᵀT⁻¹U] (k = 2: T, k = 3:
    T⁻¹), three (n, n) products with a vector instead of the two (n, n, n) products that
    forming the matrix costs (it is given above ``SMALL`` joints only: its two scratch
    vectors are allocated here)."""
    if T_eig.shape[0] == 4:
        n = v.shape[0]
        t0, t1 = np.empty(n), np.empty(n)
        mv_to(t0, T_eig[1], v)
        mv_to(t1, T_eig[k], t0)
        mv_to(out, T_eig[0], t1)
    else:
        mv_to(out, A, v)


@_jit
def _skew_to(out, Rp, R2, Ut, U_prev_t, c, T, D0, undamped, y, t1, t2, t3, T_eig):
    """out = (S(q, p̂) − D) y = T [(A(p̂)ᵀ − A(p̂)) − D0] T y (16), (12), without forming S:
    A(p̂)ᵀ = Rp Uᵀ and A(p̂) = U Rpᵀ, or with c ≠ 0 their extrapolations (1 + c)·(·) −
    c·(the previous sample's, R2 and U_prevᵀ); T as :func:`_t_mv_to` applies it. ``t1``,
    ``t2``, ``t3`` (n,) are scratch; O(n²)."""
    n = y.shape[0]
    _t_mv_to(t1, T, T_eig, 2, y)
    mv_to(t2, Ut, t1)
    mv_to(t3, Rp, t2)  # A(p̂)ᵀ T y
    mtv_to(t2, Rp, t1)
    mtv_to(out, Ut, t2)  # A(p̂) T y
    for a in range(n):
        t3[a] -= out[a]
    if c != 0.0:
        mv_to(t2, U_prev_t, t1)
        mv_to(out, R2, t2)
        for a in range(n):
            t3[a] = (1.0 + c) * t3[a] - c * out[a]
        mtv_to(t2, R2, t1)
        mtv_to(out, U_prev_t, t2)
        for a in range(n):
            t3[a] += c * out[a]
    if not undamped:
        mv_to(t2, D0, t1)
        for a in range(n):
            t3[a] -= t2[a]
    _t_mv_to(out, T, T_eig, 2, t3)


@_jit
def law_to(
    out, V, Ms, T, T_inv, X, Ut, X_prev, U_prev_t, c, C, q, x_p, qd, qd_dot, qd_ddot, grad_V,
    phi, alpha, undamped, unit_input,
):  # fmt: skip
    """The law into ``out`` (9, n), rows as :func:`law_kernel` returns them, with scratch
    ``V`` (:data:`LAW_VECTORS`, n) and ``Ms`` (:data:`LAW_MATRICES`, n, n): no allocation for
    n ≤ ``SMALL``.

    ∂T⁻¹/∂q is (1 + c) U X Uᵀ − c U_prev X_prev U_prevᵀ (``Ut`` = Uᵀ, ``U_prev_t`` =
    U_prevᵀ); with c = 0 only (X, Uᵀ) is read. ``C`` = [D0, G0⁻¹, K_p, K_d]."""
    law_sum_to(
        out, V, Ms, T, T_inv, X, Ut, X_prev, U_prev_t, c, C, q, x_p, qd, qd_dot, qd_ddot,
        grad_V, phi, alpha, undamped, unit_input, np.empty(0), np.empty((0, 0)), False,
        np.empty((0, 0, 0)),
    )  # fmt: skip


@_jit
def law_sum_to(
    out, V, Ms, T, T_inv, X, Ut, X_prev, U_prev_t, c, C, q, x_p, qd, qd_dot, qd_ddot, grad_V,
    phi, alpha, undamped, unit_input, dq, N, rows_given, T_eig,
):  # fmt: skip
    """:func:`law_to`, and with ``dq`` of shape (n,) Ñ = Σᵢ δqᵢ X[i] added into ``N`` (n, n)
    in the law's pass over X (what :func:`.prediction.predicted_to` needs next; ``dq``
    empty: not formed). With ``rows_given`` that pass was made by the caller: ``Ms[0]``
    holds X[i] Uᵀq̇_d and ``Ms[1]`` X[i] Uᵀp̂ as rows i (and ``N`` its Ñ), and X itself is
    read only for an extrapolation (c ≠ 0). With ``T_eig`` (4, n, n) = [U, Uᵀ, UᵀTU,
    UᵀT⁻¹U] (:func:`.prediction.predicted_eig_to`; shape (0, 0, 0): not given) T and T⁻¹
    are applied from it and the arguments ``T``, ``T_inv`` are not read (:func:`_t_mv_to`)."""
    n = q.shape[0]
    D0, G0_inv, K_p, K_d = C[0], C[1], C[2], C[3]
    p_hat, p_d, p_e, q_e, s, z, grad_p = out[3], out[4], out[6], out[5], V[0], V[1], V[2]
    w, ue, tmp, tmp2, common, force, y_e = V[3], V[4], V[5], V[6], V[7], V[8], out[7]
    Rd, Rp, Rd2, R2 = Ms[0], Ms[1], Ms[2], Ms[3]
    extrapolated = c != 0.0
    for a in range(n):
        p_hat[a] = x_p[a] + phi * q[a]  # (19)
        q_e[a] = q[a] - qd[a]
    _t_mv_to(p_d, T_inv, T_eig, 3, qd_dot)  # (27)
    for a in range(n):
        p_e[a] = p_hat[a] - p_d[a]
        s[a] = q_e[a] + alpha * p_e[a]
    mv_to(z, K_p, s)
    for a in range(n):
        grad_p[a] = p_e[a] + alpha * z[a]
    _t_mv_to(w, T, T_eig, 2, p_hat)
    if not rows_given:
        mv_to(ue, Ut, qd_dot)
        mv_to(tmp, Ut, p_hat)
        eig_rows_to(Rd, Rp, N, X, ue, tmp, dq)  # A(q̇_d)ᵀ = Rd Uᵀ, A(p̂)ᵀ = Rp Uᵀ, and Ñ
    if extrapolated:  # the previous sample's: Rd2 U_prevᵀ and R2 U_prevᵀ
        mv_to(ue, U_prev_t, qd_dot)
        mv_to(tmp, U_prev_t, p_hat)
        eig_rows_to(Rd2, R2, N, X_prev, ue, tmp, np.empty(0))
    # common = (S − D)∇p − T z − K_d ∇p + A(q̇_d) w + T⁻¹ q̈_d, with A(q̇_d) w = U Rdᵀ w
    mtv_to(tmp, Rd, w)
    mtv_to(common, Ut, tmp)
    if extrapolated:
        mtv_to(tmp, Rd2, w)
        mtv_to(tmp2, U_prev_t, tmp)
        for a in range(n):
            common[a] = (1.0 + c) * common[a] - c * tmp2[a]
    _skew_to(tmp, Rp, R2, Ut, U_prev_t, c, T, D0, undamped, grad_p, ue, tmp2, force, T_eig)
    _t_mv_to(tmp2, T, T_eig, 2, z)
    for a in range(n):
        common[a] += tmp[a] - tmp2[a]
    mv_to(tmp, K_d, grad_p)
    _t_mv_to(tmp2, T_inv, T_eig, 3, qd_ddot)
    for a in range(n):
        common[a] += tmp2[a] - tmp[a]
    _skew_to(tmp, Rp, R2, Ut, U_prev_t, c, T, D0, undamped, p_hat, ue, tmp2, force, T_eig)
    _t_mv_to(tmp2, T, T_eig, 2, grad_V)
    for a in range(n):
        force[a] = common[a] - tmp[a] + tmp2[a]
    # ỹ_e = T (A(q̇_d)ᵀ ∇p − z − φ ∇p) (33), with A(q̇_d)ᵀ ∇p = Rd Uᵀ ∇p
    mv_to(tmp, Ut, grad_p)
    mv_to(tmp2, Rd, tmp)
    if extrapolated:
        mv_to(tmp, U_prev_t, grad_p)
        mv_to(ue, Rd2, tmp)
        for a in range(n):
            tmp2[a] = (1.0 + c) * tmp2[a] - c * ue[a]
    for a in range(n):
        tmp2[a] -= z[a] + phi * grad_p[a]
    _t_mv_to(y_e, T, T_eig, 2, tmp2)
    for a in range(n):
        tmp2[a] = force[a] + y_e[a]
    if unit_input:
        _t_mv_to(out[1], T_inv, T_eig, 3, y_e)
        _t_mv_to(out[0], T_inv, T_eig, 3, tmp2)
    else:
        _t_mv_to(tmp, T_inv, T_eig, 3, y_e)
        mv_to(out[1], G0_inv, tmp)
        _t_mv_to(tmp, T_inv, T_eig, 3, tmp2)
        mv_to(out[0], G0_inv, tmp)
    hs = 0.0
    for a in range(n):
        out[1, a] = -out[1, a]
        out[2, a] = common[a] - phi * w[a]
        hs += p_e[a] * p_e[a] + s[a] * z[a]
    out[8, :] = 0.0
    out[8, 0] = 0.5 * hs


@_jit
def law_kernel(X, F, C, q, x_p, Qd, ref, t, grad_V, phi, alpha, undamped, unit_input):
    """The law of :func:`isstrack_pin.control.law.tracking_law` at one configuration, with
    ``F`` = [Uᵀ, T, T⁻¹], ``X`` = Uᵀ (∂T⁻¹/∂qᵢ) U stacked (n, n, n), ``C`` = [D0, G0⁻¹, K_p,
    K_d] and ``Qd`` = [q_d, q̇_d, q̈_d] stacked, or a sinusoid's parameters ``ref`` (4, n) from
    which this call forms them at time t (:func:`.trajectories.sinusoid_kernel`; ``ref`` empty:
    ``Qd`` is given). D = T D0 T and G⁻¹ = G0⁻¹T⁻¹ (12) are formed here. Returns rows (u, u_o,
    ẋ_p, p̂, p_d, q_e, p_e, ỹ_e, [H̃_e, 0, …]), shape (9, n).

    A(q, p)ᵀ = R(p̃) Uᵀ, so S(q, p̂) = T (A(p̂)ᵀ − A(p̂)) T and the products with
    A(q, q̇_d) go through the eigenbasis without ∂T⁻¹/∂q itself."""
    n = q.shape[0]
    if ref.shape[0] == 4:
        times = np.empty(1)
        times[0] = t
        Qd = sinusoid_kernel(ref, times)
    out = np.empty((9, n))
    V = np.empty((LAW_VECTORS, n))
    Ms = np.empty((LAW_MATRICES, n, n))
    law_to(
        out, V, Ms, F[1], F[2], X, F[0], X, F[0], 0.0, C, q, x_p, Qd[0], Qd[1], Qd[2], grad_V,
        phi, alpha, undamped, unit_input,
    )  # fmt: skip
    return out
