"""The numba kernel behind :func:`isstrack_pin.kernels.mass_derivatives_kernel`.

∂M/∂q of a fixed-base tree of one-DOF joints from one pass of forward kinematics, instead of
n calls of Pinocchio's Coriolis matrix (each of which repeats the kinematics). Spatial
vectors are in the world frame at its origin, Pinocchio's order (linear, angular). With S_i
the world motion axis of joint i, Y_j the composite spatial inertia of the subtree of j,
F_j = Y_j S_j and M_ij = S_i · F_j for i an ancestor of j (or i = j),

* ∂M_ij/∂q_k = 0 when k is an ancestor of i or k = i (M_ij is invariant under a rigid
  motion of everything it involves);
* ∂M_ij/∂q_k = −(S_k ×ₘ S_i) · F_j when k lies on the path from i (excluded) to j
  (included): only S_i moves relative to the rest;
* ∂M_ij/∂q_k = S_iᵀ Ẏ_k S_j when k is a strict descendant of j, with
  Ẏ_k = S_k ×_f Y_k − Y_k (S_k ×ₘ) the rate of the subtree inertia Y_k;
* 0 otherwise (k on another branch).

The same argument gives the Hessian of the potential, ∂∇V/∂q, from ∇V_i = S_i · Y_i a₀ with
a₀ = (−g, 0) the base's fictitious acceleration: ∂/∂q_k is −F_i · (S_k ×ₘ a₀) when k is i or
one of its ancestors, S_iᵀ Ẏ_k a₀ when k is a strict descendant of i, and 0 otherwise.

The geometry needs ∂M/∂q only rotated into M's eigenbasis, and for that
:func:`rotated_mass_derivatives_to` uses its rank-12 form ∂M/∂q_k = −(B_kᵀH_k + H_kᵀB_k) from
the same state (S, Y, F), in O(n³) instead of the O(n⁴) of rotating ∂M/∂q
(:func:`tree_state_terms` gives M, ∂∇V/∂q and ∇V without ∂M/∂q).

It is tested against Pinocchio's C(q, e_k) + C(q, e_k)ᵀ to 1e-12 (tests/test_kinematic_tree.py).
"""

from __future__ import annotations

import numpy as np

from ._linalg import jit_kernel as _jit
from ._linalg import mv_to
from .reparametrize import congruence_kernel

__all__ = [
    "congruent_terms_kernel",
    "mass_derivatives_and_state",
    "mass_derivatives_kernel",
    "rotated_mass_derivatives_to",
    "tree_model_terms",
    "tree_model_terms_to",
    "tree_state_terms",
    "tree_terms",
]


@_jit
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_jit
def _motion_cross(m, x):
    """m ×ₘ x for motions m = (v, ω), x = (v', ω'): (ω × v' + v × ω', ω × ω')."""
    a0, a1, a2 = _cross(m[3], m[4], m[5], x[0], x[1], x[2])
    b0, b1, b2 = _cross(m[0], m[1], m[2], x[3], x[4], x[5])
    c0, c1, c2 = _cross(m[3], m[4], m[5], x[3], x[4], x[5])
    return a0 + b0, a1 + b1, a2 + b2, c0, c1, c2


@_jit
def _inertia_times(out, Y, x0, x1, x2, x3, x4, x5):
    """out = Y x for a spatial inertia Y = [m, h = m·c (3), I about the origin (9)] and a
    motion x = (v, ω): (m v − h × ω, h × v + I ω)."""
    m = Y[0]
    a0, a1, a2 = _cross(Y[1], Y[2], Y[3], x3, x4, x5)
    b0, b1, b2 = _cross(Y[1], Y[2], Y[3], x0, x1, x2)
    out[0] = m * x0 - a0
    out[1] = m * x1 - a1
    out[2] = m * x2 - a2
    out[3] = b0 + Y[4] * x3 + Y[5] * x4 + Y[6] * x5
    out[4] = b1 + Y[7] * x3 + Y[8] * x4 + Y[9] * x5
    out[5] = b2 + Y[10] * x3 + Y[11] * x4 + Y[12] * x5


@_jit
def _kinematics(q, links, parents, prismatic, S, Y):
    """World motion axes S (n, 6) and composite inertias Y (n, 13) of the tree at q."""
    n = q.shape[0]
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    Rj = np.empty((3, 3))
    pl = np.empty(3)
    Ic = np.empty((3, 3))
    com = np.empty(3)
    for i in range(n):
        L = links[i]  # rotation (9), translation (3), axis (3), inertia (13)
        a0, a1, a2 = L[12], L[13], L[14]
        for r in range(3):
            pl[r] = L[9 + r]
        if prismatic[i]:
            for r in range(3):
                pl[r] += q[i] * (L[3 * r] * a0 + L[3 * r + 1] * a1 + L[3 * r + 2] * a2)
                for col in range(3):
                    Rj[r, col] = L[3 * r + col]
        else:  # Rodrigues: placement rotation times exp([a]× q)
            c, s = np.cos(q[i]), np.sin(q[i])
            t = 1.0 - c
            e00, e01, e02 = c + t * a0 * a0, t * a0 * a1 - s * a2, t * a0 * a2 + s * a1
            e10, e11, e12 = t * a0 * a1 + s * a2, c + t * a1 * a1, t * a1 * a2 - s * a0
            e20, e21, e22 = t * a0 * a2 - s * a1, t * a1 * a2 + s * a0, c + t * a2 * a2
            for r in range(3):
                l0, l1, l2 = L[3 * r], L[3 * r + 1], L[3 * r + 2]
                Rj[r, 0] = l0 * e00 + l1 * e10 + l2 * e20
                Rj[r, 1] = l0 * e01 + l1 * e11 + l2 * e21
                Rj[r, 2] = l0 * e02 + l1 * e12 + l2 * e22
        par = parents[i]
        for r in range(3):
            if par < 0:
                p[i, r] = pl[r]
                for col in range(3):
                    R[i, r, col] = Rj[r, col]
            else:
                acc = p[par, r]
                for col in range(3):
                    acc += R[par, r, col] * pl[col]
                    R[i, r, col] = (
                        R[par, r, 0] * Rj[0, col]
                        + R[par, r, 1] * Rj[1, col]
                        + R[par, r, 2] * Rj[2, col]
                    )
                p[i, r] = acc
        Ri = R[i]
        u0 = Ri[0, 0] * a0 + Ri[0, 1] * a1 + Ri[0, 2] * a2  # the axis in the world frame
        u1 = Ri[1, 0] * a0 + Ri[1, 1] * a1 + Ri[1, 2] * a2
        u2 = Ri[2, 0] * a0 + Ri[2, 1] * a1 + Ri[2, 2] * a2
        if prismatic[i]:
            S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5] = u0, u1, u2, 0.0, 0.0, 0.0
        else:
            S[i, 0], S[i, 1], S[i, 2] = _cross(p[i, 0], p[i, 1], p[i, 2], u0, u1, u2)
            S[i, 3], S[i, 4], S[i, 5] = u0, u1, u2
        # the body at the world origin: m, h = m·c, I_c + m(|c|² − c cᵀ) with I_c = R I Rᵀ
        mass = L[15]
        for r in range(3):
            com[r] = p[i, r] + Ri[r, 0] * L[16] + Ri[r, 1] * L[17] + Ri[r, 2] * L[18]
        for r in range(3):
            for col in range(3):
                acc = 0.0
                for k in range(3):
                    acc += L[19 + 3 * k + col] * Ri[r, k]
                Ic[r, col] = acc  # (R I)ᵀ rows: I is symmetric
        cc = com[0] * com[0] + com[1] * com[1] + com[2] * com[2]
        Yi = Y[i]
        Yi[0] = mass
        for r in range(3):
            Yi[1 + r] = mass * com[r]
            for col in range(3):
                acc = Ic[r, 0] * Ri[col, 0] + Ic[r, 1] * Ri[col, 1] + Ic[r, 2] * Ri[col, 2]
                acc -= mass * com[r] * com[col]
                if r == col:
                    acc += mass * cc
                Yi[4 + 3 * r + col] = acc
    for i in range(n - 1, -1, -1):  # composite inertias, leaves first (parents[i] < i)
        par = parents[i]
        if par >= 0:
            for r in range(13):
                Y[par, r] += Y[i, r]


@_jit
def _rate_times(out, Yk, Sk, x0, x1, x2, x3, x4, x5, f, g):
    """out = Ẏ_k x = S_k ×_f (Y_k x) − Y_k (S_k ×ₘ x) (``f``, ``g`` are scratch)."""
    _inertia_times(f, Yk, x0, x1, x2, x3, x4, x5)
    m0, m1, m2, m3, m4, m5 = _motion_cross(Sk, (x0, x1, x2, x3, x4, x5))
    _inertia_times(g, Yk, m0, m1, m2, m3, m4, m5)
    # S ×_f f = (ω × f_lin, ω × f_ang + v × f_lin) for S = (v, ω)
    a0, a1, a2 = _cross(Sk[3], Sk[4], Sk[5], f[0], f[1], f[2])
    b0, b1, b2 = _cross(Sk[3], Sk[4], Sk[5], f[3], f[4], f[5])
    c0, c1, c2 = _cross(Sk[0], Sk[1], Sk[2], f[0], f[1], f[2])
    out[0], out[1], out[2] = a0 - g[0], a1 - g[1], a2 - g[2]
    out[3], out[4], out[5] = b0 + c0 - g[3], b1 + c1 - g[4], b2 + c2 - g[5]


@_jit
def mass_derivatives_kernel(q, links, parents, prismatic, ancestor, gravity):
    """(M, ∂M/∂q, ∂∇V/∂q) of the tree at q (:func:`tree_terms`, without ∇V)."""
    M, dM, H, _ = tree_terms(q, links, parents, prismatic, ancestor, gravity)
    return M, dM, H


@_jit
def mass_derivatives_and_state(q, links, parents, prismatic, ancestor, gravity):
    """(M, ∂M/∂q, ∂∇V/∂q, S, Y, F): :func:`mass_derivatives_kernel` with the tree's state, from
    which :func:`rotated_mass_derivatives_to` rotates ∂M/∂q into M's eigenbasis."""
    M, dM, H, _, S, Y, F = _terms_and_state(q, links, parents, prismatic, ancestor, gravity)
    return M, dM, H, S, Y, F


@_jit
def _tree_state(q, links, parents, prismatic):
    """(S, Y, F) of the tree at q: world motion axes S (n, 6), composite inertias Y (n, 13)
    and F_j = Y_j S_j (n, 6)."""
    n = q.shape[0]
    S = np.empty((n, 6))
    Y = np.zeros((n, 13))
    _kinematics(q, links, parents, prismatic, S, Y)
    F = np.empty((n, 6))
    for j in range(n):
        Sj = S[j]
        _inertia_times(F[j], Y[j], Sj[0], Sj[1], Sj[2], Sj[3], Sj[4], Sj[5])
    return S, Y, F


@_jit
def _mass_and_potential(S, Y, F, ancestor, gravity):
    """(M, ∂∇V/∂q, ∇V) from the tree's (S, Y, F) (:func:`tree_terms`)."""
    n = S.shape[0]
    M = np.empty((n, n))
    for j in range(n):
        for i in range(j + 1):
            v = 0.0
            if ancestor[i, j]:
                for r in range(6):
                    v += S[i, r] * F[j, r]
            M[i, j] = M[j, i] = v
    # ∂∇V/∂q with a₀ = (−g, 0): S_k ×ₘ a₀ = (ω_k × (−g), 0)
    H = np.zeros((n, n))
    g0, g1, g2 = -gravity[0], -gravity[1], -gravity[2]
    Z = np.empty((n, 6))  # Ẏ_k a₀ for every k
    f = np.empty(6)
    g = np.empty(6)
    for k in range(n):
        _rate_times(Z[k], Y[k], S[k], g0, g1, g2, 0.0, 0.0, 0.0, f, g)
    for i in range(n):
        Fi = F[i]
        for k in range(n):
            if ancestor[k, i]:
                x0, x1, x2 = _cross(S[k, 3], S[k, 4], S[k, 5], g0, g1, g2)
                H[i, k] = -(Fi[0] * x0 + Fi[1] * x1 + Fi[2] * x2)
            elif ancestor[i, k]:
                v = 0.0
                for r in range(6):
                    v += S[i, r] * Z[k, r]
                H[i, k] = v
    grad_V = np.empty(n)
    for i in range(n):
        grad_V[i] = F[i, 0] * g0 + F[i, 1] * g1 + F[i, 2] * g2
    return M, H, grad_V


@_jit
def tree_terms(q, links, parents, prismatic, ancestor, gravity):
    """(M, ∂M/∂q, ∂∇V/∂q, ∇V) of the tree at q, shapes (n, n), (n, n, n) (``[k]`` =
    ∂M/∂q_k), (n, n) and (n,), with ``gravity`` the gravitational acceleration in the world
    frame (3,); M without the joints' armature, ∇V = S_i · Y_i a₀ = a₀ · F_i (Y_i symmetric).

    ``links[i]`` holds joint i's placement in its parent (rotation row by row, 9, and
    translation, 3), its unit axis in the joint frame (3) and its body's inertia in the
    joint frame (mass, com (3), inertia about the com row by row (9)); ``parents[i]`` is
    the parent joint (−1 for the base, always < i), ``prismatic[i]`` the joint kind and
    ``ancestor[i, j]`` whether i is j or one of its ancestors."""
    M, dM, H, grad_V, _, _, _ = _terms_and_state(q, links, parents, prismatic, ancestor, gravity)
    return M, dM, H, grad_V


@_jit
def _terms_and_state(q, links, parents, prismatic, ancestor, gravity):
    """(M, ∂M/∂q, ∂∇V/∂q, ∇V) as :func:`tree_terms` returns them, and the state (S, Y, F)."""
    n = q.shape[0]
    S, Y, F = _tree_state(q, links, parents, prismatic)
    M, H, grad_V = _mass_and_potential(S, Y, F, ancestor, gravity)
    dM = np.zeros((n, n, n))
    Z = np.empty(6)
    f = np.empty(6)
    g = np.empty(6)
    for j in range(n):
        Sj = S[j]
        for i in range(j + 1):
            if not ancestor[i, j]:
                continue
            Si = S[i]
            # k on the path from i (excluded) to j: −(S_k ×ₘ S_i) · F_j
            for k in range(i + 1, j + 1):
                if ancestor[k, j]:  # (then i, an ancestor of j below k, is one of k)
                    x0, x1, x2, x3, x4, x5 = _motion_cross(S[k], Si)
                    Fj = F[j]
                    v = -(x0 * Fj[0] + x1 * Fj[1] + x2 * Fj[2] + x3 * Fj[3] + x4 * Fj[4]
                          + x5 * Fj[5])  # fmt: skip
                    dM[k, i, j] = dM[k, j, i] = v
        # k a strict descendant of j: S_iᵀ Ẏ_k S_j
        for k in range(j + 1, n):
            if not ancestor[j, k]:
                continue
            _rate_times(Z, Y[k], S[k], Sj[0], Sj[1], Sj[2], Sj[3], Sj[4], Sj[5], f, g)
            for i in range(j + 1):
                if ancestor[i, j]:
                    Si = S[i]
                    v = 0.0
                    for r in range(6):
                        v += Si[r] * Z[r]
                    dM[k, i, j] = dM[k, j, i] = v
    return M, dM, H, grad_V, S, Y, F


@_jit
def tree_state_terms(q, links, parents, prismatic, ancestor, gravity):
    """(M, ∂∇V/∂q, ∇V, S, Y, F): :func:`tree_terms` without ∂M/∂q, with the tree's state
    from which :func:`rotated_mass_derivatives_to` forms ∂M/∂q's rotation instead."""
    S, Y, F = _tree_state(q, links, parents, prismatic)
    M, H, grad_V = _mass_and_potential(S, Y, F, ancestor, gravity)
    return M, H, grad_V, S, Y, F


@_jit
def rotated_mass_derivatives_to(X, S, Y, F, parents, U, s):
    """X[k] = (Uᵀ (∂M/∂q_k) U) ⊘ (s_a + s_b), shape (n, n, n), into ``X``, from the tree's
    state (S, Y, F) and an orthonormal U (n, n) with s (n,) (M's eigenbasis and √λ: then X[k]
    is Uᵀ (∂T⁻¹/∂q_k) U, eq (14) in that basis), without ∂M/∂q itself.

    With J_k (6, n) the world Jacobian of body k (column i is S_i for i = k or an ancestor,
    else 0) and I_l the inertia of body l, xᵀ M y = Σ_l (J_l x)·I_l(J_l y). Moving q_k turns
    the subtree of k about S_k: ∂(J_l x)/∂q_k = S_k ×ₘ (J_l x − J_k x) and ∂I_l/∂q_k =
    S_k ×_f I_l − I_l (S_k ×ₘ) for l in it, and the terms in J_l x cancel, so

        ∂M/∂q_k = −(B_kᵀ H_k + H_kᵀ B_k),  B_k = S_k ×ₘ J_k,  H_k = Σ_{l ⪰ k} I_l J_l,

    of rank ≤ 12, with H_k = Y_k J_k + Σ_{i ≻ k} F_i e_iᵀ. Both factors times U are prefix
    and subtree sums of 6-vectors: O(n²) for all k, and X costs 6 n³ multiply-adds (B̃_kᵀH̃_k,
    then its symmetric sum with its transpose) instead of the 4 n⁴ of rotating an explicit
    ∂M/∂q."""
    n = U.shape[0]
    V = np.empty((n, 6, n))  # J_k U
    G = np.zeros((n, 6, n))  # Σ_{i ≻ k} F_i U[i, :]
    for k in range(n):
        par = parents[k]
        for r in range(6):
            Skr = S[k, r]
            if par >= 0:
                for c in range(n):
                    V[k, r, c] = V[par, r, c] + Skr * U[k, c]
            else:
                for c in range(n):
                    V[k, r, c] = Skr * U[k, c]
    for k in range(n - 1, -1, -1):  # leaves first (parents[k] < k)
        par = parents[k]
        if par >= 0:
            for r in range(6):
                Fkr = F[k, r]
                for c in range(n):
                    G[par, r, c] += G[k, r, c] + Fkr * U[k, c]
    inv = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            inv[a, b] = -1.0 / (s[a] + s[b])
    B = np.empty((6, n))
    Hk = np.empty((6, n))
    y = np.empty(6)
    BH = np.empty((n, n))  # B_kᵀH_k: X[k] is (BH + BHᵀ) ⊘ (s_a + s_b), half the multiply-adds
    for k in range(n):
        Vk, Sk = V[k], S[k]
        for c in range(n):
            x = (Vk[0, c], Vk[1, c], Vk[2, c], Vk[3, c], Vk[4, c], Vk[5, c])
            m0, m1, m2, m3, m4, m5 = _motion_cross(Sk, x)
            B[0, c], B[1, c], B[2, c], B[3, c], B[4, c], B[5, c] = m0, m1, m2, m3, m4, m5
            _inertia_times(y, Y[k], x[0], x[1], x[2], x[3], x[4], x[5])
            for r in range(6):
                Hk[r, c] = y[r] + G[k, r, c]
        for a in range(n):
            b0, b1, b2, b3, b4, b5 = B[0, a], B[1, a], B[2, a], B[3, a], B[4, a], B[5, a]
            BHa = BH[a]
            for c in range(n):
                BHa[c] = (b0 * Hk[0, c] + b1 * Hk[1, c] + b2 * Hk[2, c] + b3 * Hk[3, c]
                          + b4 * Hk[4, c] + b5 * Hk[5, c])  # fmt: skip
        Xk = X[k]
        for a in range(n):  # (exactly symmetric: (c, a) adds the same two numbers)
            Xa, inv_a, BHa = Xk[a], inv[a], BH[a]
            for c in range(n):
                Xa[c] = (BHa[c] + BH[c, a]) * inv_a[c]


@_jit
def congruent_terms_kernel(P, r, M_r, grad_V_r, links, parents, prismatic, ancestor, gravity):
    """(PᵀM_rP, ∂M_θ/∂θ, Pᵀ∇V_r, Pᵀ(∂∇V/∂r)P): the terms in coordinates θ with r = Pθ
    (:func:`~isstrack_pin.kernels.reparametrize.congruence_kernel`), with ∂M/∂r and ∂∇V/∂r from
    :func:`mass_derivatives_kernel` at r and the given M_r, ∇V_r, in one call."""
    _, dM, H = mass_derivatives_kernel(r, links, parents, prismatic, ancestor, gravity)
    return congruence_kernel(P, M_r, dM, grad_V_r, False, H)


@_jit
def tree_model_terms(q, links, parents, prismatic, ancestor, gravity, armature, P):
    """(M, ∂M/∂q, ∂∇V/∂q, ∇V) at q of the model the tree belongs to: the tree's terms
    (:func:`tree_terms`) with the joints' ``armature`` on M's diagonal (CRBA's M), in
    coordinates θ = q with r = Pθ the tree's when ``P`` is (n, n)
    (:func:`.reparametrize.congruence_kernel`; ``P`` empty: q = r). What the sampled step's
    one call (:func:`.sampled_step.sample_kernel`) and the one-call geometry
    (:func:`.momentum.tree_geometry_to`) form."""
    n = q.shape[0]
    if P.shape[0] == n:  # the paper's absolute angles on a URDF arm, for example
        r = np.empty(n)
        mv_to(r, P, q)
        M_r, dM_r, H_r, grad_V_r = tree_terms(r, links, parents, prismatic, ancestor, gravity)
        for i in range(n):
            M_r[i, i] += armature[i]
        M, dM, grad_V, H = congruence_kernel(P, M_r, dM_r, grad_V_r, False, H_r)
        return M, dM, H, grad_V
    M, dM, H, grad_V = tree_terms(q, links, parents, prismatic, ancestor, gravity)
    for i in range(n):
        M[i, i] += armature[i]
    return M, dM, H, grad_V


@_jit
def tree_model_terms_to(
    Q, links, parents, prismatic, ancestor, gravity, armature, P, M, dM, H, grad_V
):  # fmt: skip
    """:func:`tree_model_terms` at each row of ``Q`` (N, n), written into M, H (N, n, n),
    ∂M/∂q (N, n, n, n) and ∇V (N, n): the recorder's terms at its output samples in one call."""
    for k in range(Q.shape[0]):
        M_k, dM_k, H_k, grad_V_k = tree_model_terms(
            Q[k], links, parents, prismatic, ancestor, gravity, armature, P
        )  # fmt: skip
        M[k] = M_k
        dM[k] = dM_k
        H[k] = H_k
        grad_V[k] = grad_V_k
