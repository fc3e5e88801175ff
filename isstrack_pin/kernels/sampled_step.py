"""The numba kernels of the sampled-data step
(:class:`isstrack_pin.control.sampled_step.SampledDataStep`).

One call per sample (:func:`step_kernel`; two at a sample with jumps) replaces the dozens of
numpy calls of the step's plain path: :func:`_heun` (the observer's Heun corrector over the
last period and the flow margin (20) at the sample) and :func:`torque_kernel` (the law (29),
(32), (39) at the sample and at the predicted middle of the coming hold period, with the
first-order geometry of :func:`.prediction.predicted_to` and the law kernel's extrapolated
∂T⁻¹/∂q, :func:`.law.law_to`). Both are tested against the plain step to 1e-12.
"""

from __future__ import annotations

import numpy as np

from ._linalg import jit_kernel as _jit
from ._linalg import mm_to, mv_to
from .law import LAW_MATRICES, LAW_VECTORS, law_to
from .observer import flow_margin_to
from .prediction import predicted_to

__all__ = ["step_kernel", "torque_kernel"]


@_jit
def _scratch(n):
    """(law output (9, n), vectors (LAW_VECTORS + 4, n), matrices (LAW_MATRICES + 4, n, n))."""
    return np.empty((9, n)), np.empty((LAW_VECTORS + 4, n)), np.empty((LAW_MATRICES + 4, n, n))


@_jit
def _input_matrix(G, T, G0, unit_input):
    """G = T G0 (12), into ``G``."""
    if unit_input:
        G[:, :] = T
    else:
        mm_to(G, T, G0)


@_jit
def _heun(
    L, V, Ms, X, F, s, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, qd, qd_dot,
    qd_ddot, grad_V, xp_free, G_prev, u_held, h, heun, suspend,
):  # fmt: skip
    """(x_p after the period, flow margin (20) there, p̂ there).

    With ``heun``: x_pred = x + h f1, f1 = ẋ_p^free + G_prev u_held (20) at the previous
    sample with the torque that was held; f2 = ẋ_p(q, x_pred) + G (u_held − u(q, x_pred));
    x⁺ = x + (h/2)(f1 + f2). Without, x⁺ = x. With ``suspend`` (the held torque was clipped)
    u_o is 0 over the period: the caller's ẋ_p^free has G u_o = −ỹ_e taken out already, and
    f2 gets + ỹ_e(q, x_pred)."""
    n = q.shape[0]
    x_new = x.copy()
    if heun:
        f1, x_pred, tmp = V[LAW_VECTORS], V[LAW_VECTORS + 1], V[LAW_VECTORS + 2]
        mv_to(f1, G_prev, u_held)
        for a in range(n):
            f1[a] += xp_free[a]
            x_pred[a] = x[a] + h * f1[a]
        law_to(
            L, V, Ms, F[1], F[2], X, F[0], X, F[0], 0.0, C, q, x_pred, qd, qd_dot, qd_ddot,
            grad_V, phi, alpha, undamped, unit_input,
        )  # fmt: skip
        G = Ms[LAW_MATRICES]
        _input_matrix(G, F[1], G0, unit_input)
        for a in range(n):
            x_pred[a] = u_held[a] - L[0, a]
        mv_to(tmp, G, x_pred)  # f2 = ẋ_p(x_pred) + G (u_held − u(x_pred))
        if suspend:  # without G u_o = −ỹ_e
            for a in range(n):
                tmp[a] += L[7, a]
        for a in range(n):
            x_new[a] = x[a] + (0.5 * h) * (f1[a] + L[2, a] + tmp[a])
    p_hat = V[LAW_VECTORS + 3]
    for a in range(n):
        p_hat[a] = x_new[a] + phi * q[a]
    margin = flow_margin_to(V, Ms, X, F, s, p_hat, phi, kappa)
    return x_new, margin, p_hat.copy()


@_jit
def _torque(
    L, V, Ms, X, F, U, C, G0, q, x, phi, alpha, undamped, unit_input, qd, qd_dot, qd_ddot,
    grad_V, qd_m, qd_dot_m, qd_ddot_m, grad_V_jac, X_prev, U_prev_t, extrapolate, tau, mode,
):  # fmt: skip
    n = q.shape[0]
    Ut, T, T_inv = F[0], F[1], F[2]
    law_to(
        L, V, Ms, T, T_inv, X, Ut, X, Ut, 0.0, C, q, x, qd, qd_dot, qd_ddot, grad_V, phi, alpha,
        undamped, unit_input,
    )  # fmt: skip
    G = np.empty((n, n))
    _input_matrix(G, T, G0, unit_input)
    y_e = L[7].copy()  # ỹ_e (33) at the sample: G u_o = −ỹ_e
    xp_free = np.empty(n)
    mv_to(xp_free, G, L[0])
    for a in range(n):
        xp_free[a] = L[2, a] - xp_free[a]
    qdot_hat = np.empty(n)
    mv_to(qdot_hat, T, L[3])
    lam_D = 0.0
    if not undamped:
        D = Ms[LAW_MATRICES]
        mm_to(Ms[LAW_MATRICES + 1], T, C[0])
        mm_to(D, Ms[LAW_MATRICES + 1], T)
        lam_D = np.linalg.eigvalsh(D)[-1]
    u = np.empty(n)
    if tau <= 0.0:
        u[:] = L[0]
        return u, xp_free, G, qdot_hat, lam_D, y_e
    dq, x_mid, q_mid = V[LAW_VECTORS], V[LAW_VECTORS + 1], V[LAW_VECTORS + 2]
    for a in range(n):
        dq[a] = tau * qdot_hat[a]
        x_mid[a] = x[a] + tau * L[2, a]
        q_mid[a] = q[a] + dq[a]
    if mode == 1:  # the sample's geometry
        law_to(
            L, V, Ms, T, T_inv, X, Ut, X, Ut, 0.0, C, q_mid, x_mid, qd_m, qd_dot_m, qd_ddot_m,
            grad_V, phi, alpha, undamped, unit_input,
        )  # fmt: skip
        u[:] = L[0]
        return u, xp_free, G, qdot_hat, lam_D, y_e
    # the geometry at q + δq to first order, ∂T⁻¹/∂q extrapolated from the previous sample
    T_m, T_inv_m, grad_V_m = Ms[LAW_MATRICES + 2], Ms[LAW_MATRICES + 3], V[LAW_VECTORS + 3]
    predicted_to(
        T_m, T_inv_m, grad_V_m, Ms[LAW_MATRICES + 1], Ms[LAW_MATRICES], X, U, Ut, T, T_inv,
        grad_V, grad_V_jac, dq,
    )  # fmt: skip
    law_to(
        L, V, Ms, T_m, T_inv_m, X, Ut, X_prev, U_prev_t, extrapolate, C, q_mid, x_mid, qd_m,
        qd_dot_m, qd_ddot_m, grad_V_m, phi, alpha, undamped, unit_input,
    )  # fmt: skip
    u[:] = L[0]
    return u, xp_free, G, qdot_hat, lam_D, y_e


@_jit
def torque_kernel(
    X, F, U, C, G0, q, x, phi, alpha, undamped, unit_input, Qd, grad_V, grad_V_jac, X_prev,
    U_prev_t, extrapolate, tau, mode,
):  # fmt: skip
    """The torque of the step and what the next sample needs.

    The law at the sample (q, x_p) gives ẋ_p; the torque is the law at t + τ from
    q + τ q̇̂ and x_p + τ ẋ_p (q̇̂ = T p̂; the reference ``*_m`` there), with the geometry
    ``mode`` 0: expanded to first order (T⁻¹ + N, T − T N T, ∇V + (∂∇V/∂q) δq,
    N = Σ δqᵢ ∂T⁻¹/∂qᵢ, and ∂T⁻¹/∂q extrapolated to (1 + c) ∂T⁻¹/∂q − c ∂T⁻¹/∂q|prev with
    c = ``extrapolate``, the previous sample's given by its eigenbasis ``X_prev``,
    ``U_prev_t`` = U_prevᵀ), or 1: the sample's. τ = 0 returns the law at the sample.
    ``Qd`` holds the reference's q_d, q̇_d, q̈_d at the sample and at t + τ as rows (6, n).

    Returns (u, ẋ_p − G u, G, q̇̂, λ_max(D), ỹ_e) with D = T D0 T (12), all at the sample but
    u; ỹ_e (33) gives G u_o = −ỹ_e for a period whose torque is clipped."""
    L, V, Ms = _scratch(q.shape[0])
    return _torque(
        L, V, Ms, X, F, U, C, G0, q, x, phi, alpha, undamped, unit_input, Qd[0], Qd[1],
        Qd[2], grad_V, Qd[3], Qd[4], Qd[5], grad_V_jac, X_prev, U_prev_t, extrapolate, tau,
        mode,
    )  # fmt: skip


@_jit
def step_kernel(
    X, F, s, U, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, Qd, grad_V, xp_free,
    G_prev, u_held, h, heun, suspend, grad_V_jac, X_prev, U_prev_t, extrapolate, tau, mode,
):  # fmt: skip
    """:func:`_heun` then, if the state is strictly inside C (no jump), :func:`torque_kernel`
    in the same call: (x_p, margin, p̂, inside, *torque_kernel's outputs); without ``inside`` the
    torque outputs are empty and the caller jumps and calls :func:`torque_kernel`."""
    n = q.shape[0]
    L, V, Ms = _scratch(n)
    qd, qd_dot, qd_ddot = Qd[0], Qd[1], Qd[2]
    x_new, margin, p_hat = _heun(
        L, V, Ms, X, F, s, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, qd, qd_dot,
        qd_ddot, grad_V, xp_free, G_prev, u_held, h, heun, suspend,
    )  # fmt: skip
    if not margin > 0.0:
        e1, e2 = np.empty(0), np.empty((0, 0))
        return x_new, margin, p_hat, False, e1, e1, e2, e1, 0.0, e1
    u, xf, G, qdot_hat, lam_D, y_e = _torque(
        L, V, Ms, X, F, U, C, G0, q, x_new, phi, alpha, undamped, unit_input, qd, qd_dot,
        qd_ddot, grad_V, Qd[3], Qd[4], Qd[5], grad_V_jac, X_prev, U_prev_t, extrapolate, tau,
        mode,
    )  # fmt: skip
    return x_new, margin, p_hat, True, u, xf, G, qdot_hat, lam_D, y_e
