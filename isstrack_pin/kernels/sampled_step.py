"""The numba kernels of the sampled-data step
(:class:`isstrack_pin.control.sampled_step.SampledDataStep`).

One call per sample (:func:`step_kernel`; two at a sample with jumps) replaces the dozens of
numpy calls of the step's plain path: :func:`_heun` (the observer's Heun corrector over the
last period and the flow margin (20) at the sample) and :func:`torque_kernel` (the law (29),
(32), (39) at the sample and at the predicted middle of the coming hold period, with the
first-order geometry of :func:`.prediction.predicted_to` (above ``SMALL`` joints
:func:`.prediction.predicted_eig_to`: T and T⁻¹ there applied, not formed) and the law kernel's
extrapolated ∂T⁻¹/∂q, :func:`.law.law_to`). Both are tested against the plain step to 1e-12.

:func:`sample_kernel` is the whole exponential sample in one call from the measured q on a
kinematic tree (:mod:`isstrack_pin.control.compiled_sample`): the tree's M, ∂∇V/∂q and ∇V
(:func:`.kinematic_tree.tree_state_terms`, plus the joints' armature on M's diagonal), the
geometry with ∂T⁻¹/∂q in M's eigenbasis formed from the tree's state, O(n³)
(:func:`.momentum.geometry_tree_to`; in coordinates θ with r = Pθ through ∂M/∂θ,
:func:`.momentum.geometry_warm`), :func:`_exponential_update`, the jumps (19)
until the state is strictly inside C, :func:`_exponential_torque` and the loop monitor's
prediction gap; it composes those kernels and adds only the period's first flow f₁, the jump
map and the gap's norms (the step's general path does them in Python). Its eigenproblems start
from the last sample's eigenvectors (:mod:`._eigen`), which it keeps in the step's memory.
"""

from __future__ import annotations

import math

import numpy as np

from ._eigen import eigh_warm, extrapolated_basis_to, lambda_min_warm
from ._linalg import SMALL, all_finite, eig_rows3_to, eig_rows_to, mm_to, mv_to
from ._linalg import jit_kernel as _jit
from .kinematic_tree import tree_model_terms, tree_state_terms
from .law import LAW_MATRICES, LAW_VECTORS, law_sum_to, law_to
from .momentum import geometry_tree_to, geometry_warm
from .observer import flow_margin_rows_to, flow_margin_to
from .prediction import predicted_eig_to, predicted_to
from .trajectories import sinusoid_kernel

__all__ = [
    "SAMPLE_OK",
    "SAMPLE_REDO",
    "TERMS_ONLY",
    "exponential_step_kernel",
    "exponential_torque_kernel",
    "memory_set",
    "memory_size",
    "sample_kernel",
    "step_kernel",
    "torque_kernel",
]


@_jit
def _no_warm():
    """The warm-start memory of a step without one (:func:`_warm`)."""
    e2, e3 = np.empty((0, 0)), np.empty((0, 0, 0))
    return e3, e2, e3, e2


@_jit
def _basis(warm, k):
    """(the last sample's basis k, where this sample's goes) of the warm-start memory
    ``warm`` = (bases in (2, n, n), vectors in (2, n), bases out, vectors out); empty
    arrays where there is none: basis 0 is M's U, 1 the eigenbasis of L = φT + D."""
    W_in, _, W_out, _ = warm
    e = np.empty((0, 0))
    return (W_in[k] if W_in.shape[0] > k else e), (W_out[k] if W_out.shape[0] > k else e)


@_jit
def _vector(warm, k):
    """As :func:`_basis` for the vectors: 0 the flow-margin matrix's eigenvector of λ_min,
    1 D's of λ_max."""
    _, v_in, _, v_out = warm
    e = np.empty(0)
    return (v_in[k] if v_in.shape[0] > k else e), (v_out[k] if v_out.shape[0] > k else e)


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
def _state_margin(V, Ms, X, F, s, x_new, q, phi, kappa, warm):
    """(flow margin (20), p̂) at the observer state x_new: p̂ = x_new + φq (19)."""
    n = q.shape[0]
    p_hat = V[LAW_VECTORS + 3]
    for a in range(n):
        p_hat[a] = x_new[a] + phi * q[a]
    v, v_out = _vector(warm, 0)
    margin = flow_margin_to(V, Ms, X, F, s, p_hat, phi, kappa, v, v_out)
    return margin, p_hat.copy()


@_jit
def _scalar_damping(D0):
    """d when D0 = d·I (every joint damped alike, or none: d = 0), else −1. Then D = T D0 T
    = d M⁻¹ (12) is diagonal in M's eigenbasis, and so is L = φT + D."""
    n = D0.shape[0]
    d = D0[0, 0]
    for a in range(n):
        for b in range(n):
            if D0[a, b] != (d if a == b else 0.0):
                return -1.0
    return d


@_jit
def _damping(T, C, undamped, s, warm):
    """(D = T D0 T (12), λ_max(D)); zeros and 0 for an undamped model. With D0 = d·I and
    ``s`` = √λ(M) ascending (not empty), λ_max(D) = d/λ_min(M) = d/s_min² and D is not formed
    (an empty D: :func:`_implicit_damping` works in M's eigenbasis then)."""
    n = T.shape[0]
    if undamped:
        return np.zeros((n, n)), 0.0
    d = _scalar_damping(C[0])
    if d >= 0.0 and s.shape[0] == n:
        return np.empty((0, 0)), d / (s[0] * s[0])
    D = np.empty((n, n))
    TD0 = np.empty((n, n))
    mm_to(TD0, T, C[0])
    mm_to(D, TD0, T)
    v, v_out = _vector(warm, 1)
    return D, -lambda_min_warm(-D, v, v_out)


@_jit
def _implicit_damping(x_mid, D, g, tau, D0, Ut, U, s):
    """x_mid += τ(Dg − (I + τD)⁻¹Dg): the damping's share of dp̂/dt over τ by implicit
    Euler. With D0 = d·I, D = U diag(d/s²) Uᵀ and the solve is diagonal in U."""
    n = g.shape[0]
    d = _scalar_damping(D0)
    if d >= 0.0:
        ge, w = np.empty(n), np.empty(n)
        mv_to(ge, Ut, g)
        for k in range(n):
            r = d / (s[k] * s[k])
            ge[k] = tau * (r * ge[k]) * (tau * r) / (1.0 + tau * r)
        mv_to(w, U, ge)
        for k in range(n):
            x_mid[k] += w[k]
        return
    Dg = np.empty(n)
    mv_to(Dg, D, g)
    sol = np.linalg.solve(np.eye(n) + tau * D, Dg)
    for k in range(n):
        x_mid[k] += tau * (Dg[k] - sol[k])


@_jit
def _mid_law(
    L, V, Ms, X, F, U, s, C, q_mid, x_mid, dq, qd_m, qd_dot_m, qd_ddot_m, grad_V, grad_V_jac,
    X_prev, U_prev_t, extrapolate, mode, phi, alpha, undamped, unit_input, formed,
):  # fmt: skip
    """The law (into ``L``, ``V``) at the predicted middle of the hold period (q_mid, x_mid),
    q_mid = q + δq, with the geometry ``mode`` 0: expanded to first order about the sample
    (:func:`.prediction.predicted_to`, ∂T⁻¹/∂q extrapolated from the previous sample's
    eigenbasis by ``extrapolate``; with ``formed``, Ñ = Σᵢ δqᵢ X[i] is in
    ``Ms[LAW_MATRICES + 1]`` already; above ``SMALL`` joints T and T⁻¹ there are not formed
    but applied from M's eigenbasis, :func:`.prediction.predicted_eig_to`), or 1: the
    sample's. ``s`` = √λ(M), or empty (the
    prediction's four products then)."""
    Ut, T, T_inv = F[0], F[1], F[2]
    if mode == 1:
        law_to(
            L, V, Ms, T, T_inv, X, Ut, X, Ut, 0.0, C, q_mid, x_mid, qd_m, qd_dot_m, qd_ddot_m,
            grad_V, phi, alpha, undamped, unit_input,
        )  # fmt: skip
        return
    T_m, T_inv_m, grad_V_m = Ms[LAW_MATRICES + 2], Ms[LAW_MATRICES + 3], V[LAW_VECTORS + 3]
    n = q_mid.shape[0]
    if n > SMALL and s.shape[0] == n:  # T and T⁻¹ there applied from M's eigenbasis
        T_eig = np.empty((4, n, n))
        predicted_eig_to(
            T_eig, grad_V_m, Ms[LAW_MATRICES + 1], X, U, Ut, grad_V, grad_V_jac, dq, s, formed
        )  # fmt: skip
    else:
        T_eig = np.empty((0, 0, 0))
        predicted_to(
            T_m, T_inv_m, grad_V_m, Ms[LAW_MATRICES + 1], Ms[LAW_MATRICES], X, U, Ut, T, T_inv,
            grad_V, grad_V_jac, dq, s, formed,
        )  # fmt: skip
    law_sum_to(  # (one call site: the law's code once in the kernel; T_m unread with T_eig)
        L, V, Ms, T_m, T_inv_m, X, Ut, X_prev, U_prev_t, extrapolate, C, q_mid, x_mid, qd_m,
        qd_dot_m, qd_ddot_m, grad_V_m, phi, alpha, undamped, unit_input, np.empty(0),
        np.empty((0, 0)), False, T_eig,
    )  # fmt: skip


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
    margin, p_hat = _state_margin(V, Ms, X, F, s, x_new, q, phi, kappa, _no_warm())
    return x_new, margin, p_hat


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
    _, lam_D = _damping(T, C, undamped, np.empty(0), _no_warm())
    u = np.empty(n)
    if tau > 0.0:
        dq, x_mid, q_mid = V[LAW_VECTORS], V[LAW_VECTORS + 1], V[LAW_VECTORS + 2]
        for a in range(n):
            dq[a] = tau * qdot_hat[a]
            x_mid[a] = x[a] + tau * L[2, a]
            q_mid[a] = q[a] + dq[a]
        _mid_law(
            L, V, Ms, X, F, U, np.empty(0), C, q_mid, x_mid, dq, qd_m, qd_dot_m, qd_ddot_m, grad_V,
            grad_V_jac, X_prev, U_prev_t, extrapolate, mode, phi, alpha, undamped, unit_input,
            False,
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


# -- the exponential scheme (twin of control/exponential.py and the step's exponential path) --
@_jit
def _etd_coefficients(z):
    """(e^{−z}, φ₁(−z), φ₂(−z)) elementwise: :func:`isstrack_pin.control.exponential.
    etd_coefficients` (the same series below 0.1)."""
    n = z.shape[0]
    e, p1, p2 = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        zi = z[i]
        e[i] = np.exp(-zi)
        if zi < 0.1:
            s1, s2, f1, f2 = 0.0, 0.0, 40320.0, 362880.0  # (k + 1)!, (k + 2)! at k = 7
            for k in range(7, -1, -1):
                s1 = s1 * -zi + 1.0 / f1
                s2 = s2 * -zi + 1.0 / f2
                f1 /= k + 1.0
                f2 /= k + 2.0
            p1[i], p2[i] = s1, s2
        else:
            p1[i] = (1.0 - e[i]) / zi
            p2[i] = (zi - 1.0 + e[i]) / (zi * zi)
    return e, p1, p2


@_jit
def _fast_hold_weights(c, h):
    """c − (1 − r(hc))/h elementwise: :func:`isstrack_pin.control.exponential.
    fast_hold_weights`."""
    n = c.shape[0]
    out = np.empty(n)
    w, r3 = np.sqrt(3.0) / 2.0, np.sqrt(3.0)
    for i in range(n):
        z = h * c[i]
        if z < 0.1:
            out[i] = c[i] * z * z * (1.0 / 6.0 - z / 24.0 + z**3 / 720.0 - z**4 / 5040.0)
        else:
            r = np.exp(-0.5 * z) * (np.cos(w * z) - np.sin(w * z) / r3)
            out[i] = c[i] - (1.0 - r) / h
    return out


@_jit
def _stiff_basis(F, U, s, C, phi, undamped, warm):
    """(μ, V, Vᵀ) of L = φT + D: :func:`isstrack_pin.control.exponential.stiff_basis`. With
    D0 = d·I (or none), L = U diag(φ/s + d/s²) Uᵀ needs no eigensolver; otherwise it starts
    from the last sample's V (``warm``, :func:`_basis`)."""
    if undamped:
        return phi / s, U, F[0]
    d = _scalar_damping(C[0])
    if d >= 0.0:
        return phi / s + d / (s * s), U, F[0]
    n = s.shape[0]
    T = F[1]
    TD0 = np.empty((n, n))
    mm_to(TD0, T, C[0])
    Lm = np.empty((n, n))
    mm_to(Lm, TD0, T)
    for a in range(n):
        for b in range(n):
            Lm[a, b] += phi * T[a, b]
    W, W_out = _basis(warm, 1)
    mu, V = eigh_warm(Lm, W)
    if W_out.shape[0] == n:
        W_out[:, :] = V
    return mu, V, np.ascontiguousarray(V.T)


@_jit
def _exponential_update(
    L, V, Ms, X, F, s, U, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, qd, qd_dot,
    qd_ddot, grad_V, f1, u_held, fast, h, update, suspend, warm,
):  # fmt: skip
    """x_p after the period: ETD2RK with L = φT + D, the flow at the sample
    f2 = ẋ_p + G(u_held − u) − φT∇_{p_e}H̃_e + ``fast`` (or, with ``suspend``,
    ẋ_p − G(u + u_o) + G u_held); ``f1`` is the flow at the last measurement. The twin of
    ``SampledDataStep._exponential_update``; the flow margin there is the caller's."""
    n = q.shape[0]
    x_new = x.copy()
    if update:
        mu, Vb, Vbt = _stiff_basis(F, U, s, C, phi, undamped, warm)
        e, p1, p2 = _etd_coefficients(h * mu)
        y, n1, a = np.empty(n), np.empty(n), np.empty(n)
        mv_to(y, Vbt, x)
        mv_to(n1, Vbt, f1)
        for i in range(n):
            n1[i] += mu[i] * y[i]
            a[i] = e[i] * y[i] + h * p1[i] * n1[i]
        xa = np.empty(n)
        mv_to(xa, Vb, a)
        law_to(
            L, V, Ms, F[1], F[2], X, F[0], X, F[0], 0.0, C, q, xa, qd, qd_dot, qd_ddot,
            grad_V, phi, alpha, undamped, unit_input,
        )  # fmt: skip
        G = np.empty((n, n))
        _input_matrix(G, F[1], G0, unit_input)
        f2, tmp = np.empty(n), np.empty(n)
        if suspend:  # ẋ_p − G(u + u_o) + G u_held: u_o = 0
            for i in range(n):
                tmp[i] = u_held[i] - L[0, i] - L[1, i]
            mv_to(f2, G, tmp)
            for i in range(n):
                f2[i] += L[2, i]
        else:
            for i in range(n):
                tmp[i] = u_held[i] - L[0, i]
            mv_to(f2, G, tmp)
            mv_to(tmp, F[1], V[2])  # T ∇_{p_e}H̃_e
            for i in range(n):
                f2[i] += L[2, i] - phi * tmp[i] + fast[i]
        n2 = np.empty(n)
        mv_to(n2, Vbt, f2)
        for i in range(n):
            a[i] += h * p2[i] * (n2[i] + mu[i] * a[i] - n1[i])
        mv_to(x_new, Vb, a)
    return x_new


@_jit
def _exponential_torque(
    L, V, Ms, X, F, U, s, C, G0, q, x, phi, alpha, undamped, unit_input, qd, qd_dot, qd_ddot,
    grad_V, qd_m, qd_dot_m, qd_ddot_m, grad_V_jac, X_prev, U_prev_t, extrapolate, tau, mode, h,
    warm, rows_given,
):  # fmt: skip
    """(u, ẋ_p − G u − φT∇_{p_e}H̃_e, G, q̇̂, λ_max(D), ẋ_p − G(u + u_o), Φ_h∇_{p_e}H̃_e held):
    the twin of ``SampledDataStep._exponential_torque``. With ``rows_given`` the law's pass
    over X at the sample is made (:func:`_margin_and_law_rows`): its rows in ``Ms[0]``,
    ``Ms[1]`` and Ñ(Tp̂) = Σᵢ (Tp̂)ᵢ X[i] in ``Ms[LAW_MATRICES + 1]``."""
    n = q.shape[0]
    Ut, T, T_inv = F[0], F[1], F[2]
    p_hat, qdot_hat, dq = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        p_hat[i] = x[i] + phi * q[i]  # (19), as the law forms it
    mv_to(qdot_hat, T, p_hat)  # q̇̂ = T p̂
    for i in range(n):
        dq[i] = tau * qdot_hat[i]  # the prediction's δq over τ
    formed = tau > 0.0 and mode == 0  # Ñ = Σᵢ δqᵢ X[i] of the prediction in the law's pass
    N = Ms[LAW_MATRICES + 1]
    if formed:
        if rows_given:  # δq = τ Tp̂: Ñ(δq) = τ Ñ(Tp̂)
            for a in range(n):
                for b in range(n):
                    N[a, b] *= tau
        else:
            N[:, :] = 0.0
    law_sum_to(
        L, V, Ms, T, T_inv, X, Ut, X, Ut, 0.0, C, q, x, qd, qd_dot, qd_ddot, grad_V, phi, alpha,
        undamped, unit_input, dq if formed else np.empty(0), N, rows_given, np.empty((0, 0, 0)),
    )  # fmt: skip
    G = np.empty((n, n))
    _input_matrix(G, T, G0, unit_input)
    grad_p, tmp = V[2].copy(), np.empty(n)
    xp_dot = L[2].copy()
    free = np.empty(n)
    for i in range(n):
        tmp[i] = L[0, i] + L[1, i]
    mv_to(free, G, tmp)  # G(u + u_o)
    for i in range(n):
        free[i] = xp_dot[i] - free[i]
    base = np.empty(n)
    mv_to(base, G, L[0])
    mv_to(tmp, T, grad_p)
    for i in range(n):
        base[i] = xp_dot[i] - base[i] - phi * tmp[i]
    D, lam_D = _damping(T, C, undamped, s, warm)
    u = L[0].copy()
    grad_mid = grad_p.copy()
    if tau > 0.0:
        x_mid, q_mid = np.empty(n), np.empty(n)
        for i in range(n):
            x_mid[i] = x[i] + tau * xp_dot[i]
            q_mid[i] = q[i] + dq[i]
        if not undamped:  # −D∇_{p_e}H̃_e of dp̂/dt by implicit Euler over τ
            _implicit_damping(x_mid, D, grad_p, tau, C[0], F[0], U, s)
        _mid_law(
            L, V, Ms, X, F, U, s, C, q_mid, x_mid, dq, qd_m, qd_dot_m, qd_ddot_m, grad_V,
            grad_V_jac, X_prev, U_prev_t, extrapolate, mode, phi, alpha, undamped, unit_input,
            formed,
        )  # fmt: skip
        u[:] = L[0]
        grad_mid[:] = V[2]
    w = _fast_hold_weights(phi / s, h)
    eg, corr = np.empty(n), np.empty(n)
    mv_to(eg, Ut, grad_mid)
    for i in range(n):
        eg[i] *= w[i]
    mv_to(corr, U, eg)
    if unit_input:
        mv_to(tmp, T_inv, corr)
    else:
        TIc = np.empty(n)
        mv_to(TIc, T_inv, corr)
        mv_to(tmp, C[1], TIc)  # G⁻¹ = G0⁻¹ T⁻¹
    fast = np.empty(n)
    mv_to(fast, T, grad_mid)
    for i in range(n):
        u[i] += tmp[i]
        fast[i] = phi * fast[i] - corr[i]
    return u, base, G, qdot_hat, lam_D, free, fast


@_jit
def exponential_torque_kernel(
    X, F, U, s, C, G0, q, x, phi, alpha, undamped, unit_input, Qd, grad_V, grad_V_jac, X_prev,
    U_prev_t, extrapolate, tau, mode, h,
):  # fmt: skip
    """The exponential scheme's torque (:func:`_exponential_torque`) after jumps."""
    L, V, Ms = _scratch(q.shape[0])
    return _exponential_torque(
        L, V, Ms, X, F, U, s, C, G0, q, x, phi, alpha, undamped, unit_input, Qd[0], Qd[1],
        Qd[2], grad_V, Qd[3], Qd[4], Qd[5], grad_V_jac, X_prev, U_prev_t, extrapolate, tau,
        mode, h, _no_warm(), False,
    )  # fmt: skip


@_jit
def exponential_step_kernel(
    X, F, s, U, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, Qd, grad_V, f1, u_held,
    fast, h_m, update, suspend, grad_V_jac, X_prev, U_prev_t, extrapolate, tau, mode, h,
):  # fmt: skip
    """:func:`_exponential_update` then, strictly inside C, :func:`_exponential_torque` in
    the same call: (x_p, margin, p̂, inside, *the torque outputs)."""
    n = q.shape[0]
    L, V, Ms = _scratch(n)
    qd, qd_dot, qd_ddot = Qd[0], Qd[1], Qd[2]
    x_new = _exponential_update(
        L, V, Ms, X, F, s, U, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, qd, qd_dot,
        qd_ddot, grad_V, f1, u_held, fast, h_m, update, suspend, _no_warm(),
    )  # fmt: skip
    margin, p_hat = _state_margin(V, Ms, X, F, s, x_new, q, phi, kappa, _no_warm())
    if not margin > 0.0:
        e1, e2 = np.empty(0), np.empty((0, 0))
        return x_new, margin, p_hat, False, e1, e1, e2, e1, 0.0, e1, e1
    u, base, G, qdot_hat, lam_D, free, fast_new = _exponential_torque(
        L, V, Ms, X, F, U, s, C, G0, q, x_new, phi, alpha, undamped, unit_input, qd, qd_dot,
        qd_ddot, grad_V, Qd[3], Qd[4], Qd[5], grad_V_jac, X_prev, U_prev_t, extrapolate, tau,
        mode, h, _no_warm(), False,
    )  # fmt: skip
    return x_new, margin, p_hat, True, u, base, G, qdot_hat, lam_D, free, fast_new


# -- the whole sample in one call (control/compiled_sample.py) -------------------------------
#: :func:`sample_kernel`'s status: the sample is done.
SAMPLE_OK = 0
#: The sample needs the step's general path, which raises the error that explains it (M not
#: positive definite, φ needing too many jumps, a non-finite torque); nothing was changed.
SAMPLE_REDO = 1
#: :func:`sample_kernel`'s ``mode`` that forms the model's terms only (M into set ``k_out``'s G, ∇V
#: into ``res[0]``, nothing else written): the set-up check of the terms against the model's
#: own, through the very code and arguments of the samples to come.
TERMS_ONLY = 2


def memory_size(n):
    """The length of one set of :func:`sample_kernel`'s loop memory for n joints."""
    return 8 * n + 4 * n * n + n * n * n


@_jit
def memory_set(memory, k, n):
    """Views of set k of the loop memory ``memory`` (2, :func:`memory_size`), in this order:
    ẋ_p^free, ỹ_e, the fast term, the held u, the measured q and q̇̂ (n,); the eigenvectors w
    (2, n); G and Uᵀ (n, n); the bases W (2, n, n); X (n, n, n) (:func:`sample_kernel`).
    From Python (one call per set, when the arena is made) the views share the arena's memory."""
    m = memory[k]
    o = 6 * n
    w = m[o : o + 2 * n].reshape((2, n))
    o += 2 * n
    G = m[o : o + n * n].reshape((n, n))
    Ut = m[o + n * n : o + 2 * n * n].reshape((n, n))
    o += 2 * n * n
    W = m[o : o + 2 * n * n].reshape((2, n, n))
    X = m[o + 2 * n * n : o + 2 * n * n + n * n * n].reshape((n, n, n))
    return (
        m[0:n], m[n : 2 * n], m[2 * n : 3 * n], m[3 * n : 4 * n], m[4 * n : 5 * n],
        m[5 * n : 6 * n], w, G, Ut, W, X,
    )  # fmt: skip


@_jit
def _first_flow(f1, xp_free, y_e, G_prev, u_held, fast, suspend):
    """f₁ of the period just held, into ``f1``: ẋ_p^free + G_prev u_held + the held fast
    term, or with ``suspend`` (the held torque was clipped: u_o = 0) ỹ-slot + G_prev u_held
    (``SampledDataStep._first_exponential_flow``)."""
    mv_to(f1, G_prev, u_held)
    n = f1.shape[0]
    if suspend:
        for i in range(n):
            f1[i] += y_e[i]
    else:
        for i in range(n):
            f1[i] += xp_free[i] + fast[i]


@_jit
def _margin_and_law_rows(V, R_d, R_p, R_w, N_w, X, F, p_hat, qd_dot, rd_given):
    """The one pass over X at the sample's p̂ (:func:`._linalg.eig_rows3_to`): R_d[i] =
    X[i] Uᵀq̇_d and R_p[i] = X[i] Uᵀp̂ (the law's, :func:`.law.law_sum_to`), R_w[i] =
    X[i] Uᵀw and Ñ(w) = Σᵢ wᵢ X[i] into ``N_w`` for w = Tp̂ (the flow margin's,
    :func:`.observer.flow_margin_rows_to`); ``V`` (≥ 4, n) is scratch. With ``rd_given``
    R_d holds its rows already (the observer update's law at the same X and q̇_d formed
    them) and the pass reads X with two vectors (:func:`._linalg.eig_rows_to`)."""
    Ut, T = F[0], F[1]
    w, pe, ue, tp = V[0], V[1], V[2], V[3]
    mv_to(w, T, p_hat)
    mv_to(pe, Ut, w)
    mv_to(tp, Ut, p_hat)
    N_w[:, :] = 0.0
    if rd_given:
        eig_rows_to(R_p, R_w, N_w, X, tp, pe, w)
        return
    mv_to(ue, Ut, qd_dot)
    eig_rows3_to(R_d, R_p, R_w, N_w, X, ue, tp, pe, w)


@_jit
def _terms_out(M, grad_V, M_out, res, phi):
    """:func:`sample_kernel` in mode :data:`TERMS_ONLY`: M into ``M_out``, ∇V into ``res[0]``,
    and the status tuple."""
    M_out[:, :] = M
    res[0] = grad_V
    return SAMPLE_OK, phi, 0, 0.0, 0.0, 0.0, 0.0


@_jit
def sample_kernel(
    q, links, parents, prismatic, ancestor, gravity, armature, P, singular_ratio,
    C, G0, alpha, kappa, undamped, unit_input, max_jumps,
    x, phi, t, Qd, ref, tau, h, h_m, update, suspend, extrapolate, mode,
    memory, k_in, k_out, warm_start, has_prev, res,
):  # fmt: skip
    """The exponential step at one sample, from the measured q (shape (n,)).

    The model: the tree's arrays (:class:`~isstrack_pin.models.kinematic_tree.
    KinematicTree`), the joints' ``armature`` (n,), ``P`` (n, n) when q = θ are coordinates
    with r = Pθ the tree's (:func:`.reparametrize.congruence_kernel`; empty otherwise) and the
    ratio λ_min/λ_max of M under which M counts as singular. The law: ``C`` =
    [D0, G0⁻¹, K_p, K_d] (4, n, n), G0, α, κ, the flags, and ``max_jumps``. The sample:
    observer state (``x`` = x_p, φ), the measurement's time t, the reference ``Qd`` (6, n) at
    the measurement and at t + τ, or a sinusoid's parameters ``ref`` (4, n), from which this
    call forms Qd (:func:`.trajectories.sinusoid_kernel`; empty: Qd is given), τ, the period
    h, the interval h_m since the last measurement, the flags ``update`` (the observer flows
    over it) and ``suspend``, the weight ``extrapolate`` of ∂T⁻¹/∂q's extrapolation and
    ``mode`` (0: the mid-period geometry expanded, 1: the sample's, :data:`TERMS_ONLY`: M and
    ∇V only).

    The loop memory is the arena ``memory`` (2, :func:`memory_size`) of two sets
    (:func:`memory_set`): this sample reads set ``k_in`` (the last sample's) and writes set
    ``k_out``, so a call takes one array for what were nineteen (each array argument costs
    numba's dispatch about 65 ns). Read from set ``k_in``: only when ``update``, ``xp_free``
    (ẋ_p − G u − φT∇_{p_e}H̃_e there), ``y_e`` (the free flow ẋ_p − G(u + u_o)), G, the held
    ``u`` and ``fast`` term; X/Uᵀ (its eigenbasis) only when ``extrapolate`` > 0; its q and
    q̇̂ for the gap only with ``has_prev``; and with ``warm_start`` ≥ 1 the eigenvectors its
    eigensolvers found, from which this sample's start (:mod:`._eigen`): ``W`` (2, n, n) M's
    U and L's basis, ``w`` (2, n) the flow-margin matrix's eigenvector of λ_min and D's of
    λ_max; with ``warm_start`` = 2 set ``k_out`` still holds the sample before (the last two
    samples were this kernel's, in turn), and M's solver starts from U extrapolated over both
    (:func:`._eigen.extrapolated_basis_to`). The same quantities of this sample are written
    into set ``k_out`` (u as computed: the caller overwrites it with the clipped torque it
    holds), and x_p⁺, p̂, u, u (a second copy) and q̇̂ into the rows of ``res`` (5, n): arrays
    written in place cost less than arrays returned.

    Returns (status, φ⁺, jumps, margin, λ_max(D), λ_min(M), gap); with status
    :data:`SAMPLE_REDO` only the status counts and no output is meaningful."""
    n = q.shape[0]
    redo = (SAMPLE_REDO, 0.0, 0, 0.0, 0.0, 0.0, 0.0)
    xp_free, y_e, fast, u_held, q_prev, qdot_prev, w, G_prev, U_prev_t, W, X_prev = memory_set(
        memory, k_in, n
    )  # fmt: skip
    xp_free_out, y_e_out, fast_out, u_out, q_out, qdot_out, w_out, G_out, U_t_out, W_out, X_out = (
        memory_set(memory, k_out, n)
    )  # fmt: skip
    if not warm_start:
        W, w = np.empty((0, 0, 0)), np.empty((0, 0))
    if not extrapolate > 0.0:
        X_prev, U_prev_t = np.empty((0, 0, 0)), np.empty((0, 0))
    if not has_prev:
        q_prev = np.empty(0)
    if ref.shape[0] == 4:  # a sinusoid reference: its rows at t and t + τ, formed here
        times = np.empty(2)
        times[0], times[1] = t, t + tau
        Qd = sinusoid_kernel(ref, times)
    warm = (W, w, W_out, w_out)
    W_M = _basis(warm, 0)[0]
    if warm_start >= 2 and W_M.shape[0] == n:  # (before this sample's U replaces W_out[0])
        W_start = np.empty((n, n))
        extrapolated_basis_to(W_start, W_M, W_out[0])
        W_M = W_start
    X = X_out  # this sample's X[i] = Uᵀ(∂T⁻¹/∂qᵢ)U, formed where the memory keeps it
    if P.shape[0] == n:  # in coordinates θ: through ∂M/∂θ, the congruence of ∂M/∂r
        M, dM, H, grad_V = tree_model_terms(
            q, links, parents, prismatic, ancestor, gravity, armature, P
        )  # fmt: skip
        if not all_finite(M):
            return redo
        if mode == TERMS_ONLY:
            return _terms_out(M, grad_V, G_out, res, phi)
        lam, U, F, X_theta, s = geometry_warm(M, dM, W_M)
        X[:, :, :] = X_theta
    else:  # from the tree's state, without ∂M/∂q (O(n³), not O(n⁴))
        M, H, grad_V, S, Y, F_tree = tree_state_terms(
            q, links, parents, prismatic, ancestor, gravity
        )  # fmt: skip
        for i in range(n):
            M[i, i] += armature[i]
        if not all_finite(M):
            return redo
        if mode == TERMS_ONLY:
            return _terms_out(M, grad_V, G_out, res, phi)
        lam, U, F, s = geometry_tree_to(X, M, S, Y, F_tree, parents, W_M)
    if not (math.isfinite(lam[n - 1]) and lam[0] > singular_ratio * lam[n - 1]):
        return redo
    W_out[0] = U
    L, V, Ms = _scratch(n)
    f1 = np.empty(n)
    if update:
        _first_flow(f1, xp_free, y_e, G_prev, u_held, fast, suspend)
    x_new = _exponential_update(
        L, V, Ms, X, F, s, U, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, Qd[0],
        Qd[1], Qd[2], grad_V, f1, u_held, fast, h_m, update, suspend, warm,
    )  # fmt: skip
    p_hat = np.empty(n)
    for i in range(n):
        p_hat[i] = x_new[i] + phi * q[i]  # (19)
    # one pass over X for the flow margin (20) at p̂ and the torque's law there (a jump
    # changes φ, not p̂): R(Tp̂) and Ñ(Tp̂) for the margin, the law's rows of q̇_d and p̂
    R_w, B = Ms[2], Ms[3]
    N_w = Ms[LAW_MATRICES + 1]
    # (with ``update`` the update's law at this X and q̇_d left X[i]Uᵀq̇_d in Ms[0])
    _margin_and_law_rows(V, Ms[0], Ms[1], R_w, N_w, X, F, p_hat, Qd[1], update)
    v, v_out = _vector(warm, 0)
    margin = flow_margin_rows_to(B, R_w, N_w, F, s, phi, kappa, v, v_out)
    jumps = 0
    if not margin >= 0.0:  # outside C (20): jump (19) until strictly inside; p̂ unchanged
        if not math.isfinite(margin):
            return redo
        while not margin > 0.0:
            jumps += 1
            if jumps > max_jumps:
                return redo
            margin = flow_margin_rows_to(
                B, R_w, N_w, F, s, phi + jumps * kappa, kappa, w_out[0], w_out[0]
            )  # (from this sample's eigenvector at the last φ)
        for i in range(n):
            x_new[i] -= jumps * kappa * q[i]
        phi = phi + jumps * kappa
    if extrapolate <= 0.0:
        X_prev, U_prev_t = X, F[0]
    u, base, G, qdot_hat, lam_D, free, fast_new = _exponential_torque(
        L, V, Ms, X, F, U, s, C, G0, q, x_new, phi, alpha, undamped, unit_input, Qd[0], Qd[1],
        Qd[2], grad_V, Qd[3], Qd[4], Qd[5], H, X_prev, U_prev_t, extrapolate, tau, mode, h,
        warm, True,
    )  # fmt: skip
    for i in range(n):
        if not math.isfinite(u[i]):
            return redo
    gap = 0.0
    if q_prev.shape[0] == n:  # ‖moved − h q̇̂_prev‖ / (‖moved‖ + ‖h q̇̂_prev‖)
        miss2, moved2, step2 = 0.0, 0.0, 0.0
        for i in range(n):
            moved = q[i] - q_prev[i]
            step = h * qdot_prev[i]
            miss2 += (moved - step) ** 2
            moved2 += moved * moved
            step2 += step * step
        gap = math.sqrt(miss2) / (math.sqrt(moved2) + math.sqrt(step2) + 1e-300)
    xp_free_out[:] = base
    y_e_out[:] = free
    G_out[:, :] = G
    fast_out[:] = fast_new
    U_t_out[:, :] = F[0]
    u_out[:] = u
    q_out[:] = q
    qdot_out[:] = qdot_hat
    res[0] = x_new
    res[1] = p_hat
    res[2] = u
    res[3] = u
    res[4] = qdot_hat
    return SAMPLE_OK, phi, jumps, margin, lam_D, lam[0], gap
