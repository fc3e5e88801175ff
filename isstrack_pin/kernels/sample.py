"""One compiled call per sample: the exponential sampled step from the measured q to the
held torque (:meth:`isstrack_pin.control.sampled_step.SampledDataStep.__call__` on a
kinematic tree).

:func:`sample_kernel` composes the kernels that are each tested against their plain form:
the tree's M, ∂M/∂q, ∂∇V/∂q and ∇V (:func:`.kinematic_tree.tree_terms`, plus the joints'
armature on M's diagonal), the geometry (:func:`.momentum.geometry_kernel`), the observer
update (:func:`.sampled_step._exponential_update`), the jumps (19) until the state is
strictly inside C, the held torque (:func:`.sampled_step._exponential_torque`) and the loop
monitor's prediction gap. It holds no formula of its own but the gap's norms; what the
Python step did between those calls (the first flow f₁ of the period, the jump map) is
written here once more in loops, and tested against the step's other paths to 1e-12
(tests/test_sample_kernel.py).
"""

from __future__ import annotations

import math

import numpy as np

from ._linalg import jit_kernel as _jit
from ._linalg import mv_to
from .kinematic_tree import tree_terms
from .momentum import geometry_kernel
from .observer import flow_margin_to
from .sampled_step import _exponential_torque, _exponential_update, _scratch

__all__ = ["SAMPLE_OK", "SAMPLE_REDO", "sample_kernel"]

#: :func:`sample_kernel`'s status: the sample is done.
SAMPLE_OK = 0
#: The sample needs the step's general path, which raises the error that explains it (M not
#: positive definite, φ needing too many jumps, a non-finite torque); nothing was changed.
SAMPLE_REDO = 1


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
def sample_kernel(
    q, links, parents, prismatic, ancestor, gravity, armature, singular_ratio,
    C, G0, alpha, kappa, undamped, unit_input, max_jumps,
    x, phi, Qd, tau, h, h_m, update, suspend,
    xp_free, y_e, G_prev, u_held, fast, X_prev, U_prev_t, extrapolate, mode, q_prev, qdot_prev,
):  # fmt: skip
    """The exponential step at one sample, from the measured q (shape (n,)).

    The model: the tree's arrays (:class:`~isstrack_pin.models.kinematic_tree.
    KinematicTree`), the joints' ``armature`` (n,) and the ratio λ_min/λ_max of M under which
    M counts as singular. The law: ``C`` = [D0, G0⁻¹, K_p, K_d] (4, n, n), G0, α, κ, the
    flags, and ``max_jumps``. The sample: observer state (``x`` = x_p, φ), the reference
    ``Qd`` (6, n) at the measurement and at t + τ, τ, the period h, the interval h_m since the
    last measurement and the flags ``update`` (the observer flows over it) and ``suspend``.
    The memory of the last sample: ``xp_free`` (ẋ_p − G u − φT∇_{p_e}H̃_e there), ``y_e``
    (the free flow ẋ_p − G(u + u_o)), G_prev, the held ``u_held`` and ``fast`` term,
    X_prev/U_prev_t (its eigenbasis, for ∂T⁻¹/∂q extrapolated by ``extrapolate``; empty:
    the sample's own), ``mode`` (0: the mid-period geometry expanded, 1: the sample's), and
    ``q_prev``/``qdot_prev`` (its q and q̇̂; empty at the first sample) for the gap.

    Returns (status, x_p⁺, φ⁺, jumps, margin, p̂, u, xp_free⁺, G, q̇̂, λ_max(D), y_e⁺,
    fast⁺, X, Uᵀ, λ_min(M), gap); with status :data:`SAMPLE_REDO` only the status counts."""
    n = q.shape[0]
    e1, e2, e3 = np.empty(0), np.empty((0, 0)), np.empty((0, 0, 0))
    redo = (SAMPLE_REDO, e1, 0.0, 0, 0.0, e1, e1, e1, e2, e1, 0.0, e1, e1, e3, e2, 0.0, 0.0)
    M, dM, H, grad_V = tree_terms(q, links, parents, prismatic, ancestor, gravity)
    for i in range(n):
        M[i, i] += armature[i]
    for i in range(n):
        for j in range(n):
            if not math.isfinite(M[i, j]):
                return redo
    lam, U, F, X, s = geometry_kernel(M, dM)
    if not (math.isfinite(lam[n - 1]) and lam[0] > singular_ratio * lam[n - 1]):
        return redo
    L, V, Ms = _scratch(n)
    f1 = np.empty(n)
    if update:
        _first_flow(f1, xp_free, y_e, G_prev, u_held, fast, suspend)
    x_new, margin, p_hat = _exponential_update(
        L, V, Ms, X, F, s, U, C, G0, q, x, phi, kappa, alpha, undamped, unit_input, Qd[0],
        Qd[1], Qd[2], grad_V, f1, u_held, fast, h_m, update, suspend,
    )  # fmt: skip
    jumps = 0
    if not margin > 0.0:  # outside C (20): jump (19) until strictly inside; p̂ unchanged
        if not math.isfinite(margin):
            return redo
        while not margin > 0.0:
            jumps += 1
            if jumps > max_jumps:
                return redo
            margin = flow_margin_to(V, Ms, X, F, s, p_hat, phi + jumps * kappa, kappa)
        for i in range(n):
            x_new[i] -= jumps * kappa * q[i]
        phi = phi + jumps * kappa
    if X_prev.shape[0] != n:
        X_prev, U_prev_t = X, F[0]
    u, base, G, qdot_hat, lam_D, free, fast_new = _exponential_torque(
        L, V, Ms, X, F, U, s, C, G0, q, x_new, phi, alpha, undamped, unit_input, Qd[0], Qd[1],
        Qd[2], grad_V, Qd[3], Qd[4], Qd[5], H, X_prev, U_prev_t, extrapolate, tau, mode, h,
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
    return (
        SAMPLE_OK, x_new, phi, jumps, margin, p_hat, u, base, G, qdot_hat, lam_D, free,
        fast_new, X, F[0], lam[0], gap,
    )  # fmt: skip
