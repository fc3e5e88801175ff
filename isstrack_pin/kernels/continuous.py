"""The compiled twin of :mod:`isstrack_pin.simulation.continuous`'s closed-loop flow: the
right-hand side ẏ = [q̇, q̈, ẋ_p] of plant + controller in one call, when the plant is the
controller's model, a kinematic tree of at most ``STATE_ABOVE`` joints.

One call forms the model's terms and the momentum geometry at q
(:func:`.momentum.tree_geometry_to`), the law and the observer flow (:func:`.law.law_kernel`) and
the plant's acceleration from the same terms, eq (1) in q̇ = M⁻¹p₀:

    M q̈ + C(q, q̇) q̇ + ∇V = τ,   (C(q, q̇) q̇)ᵢ = Σₖ q̇ₖ (∂M/∂qₖ q̇)ᵢ − ½ q̇ᵀ (∂M/∂qᵢ) q̇,

with τ = G0 u − D0 q̇ − δ, and M⁻¹ = U diag(1/λ) Uᵀ from the eigendecomposition the geometry
already made. Its plain form is Pinocchio's ABA behind the controller's evaluation
(tests/test_twins.py checks the two to 1e-12); C(q, q̇)q̇ is the formula of the generic
forward dynamics, ``RobotModel._generic_forward_dynamics`` in :mod:`isstrack_pin.models.base`,
its one plain home, against which the same row checks :func:`coriolis_to`.
"""

from __future__ import annotations

import math

import numpy as np

from ._linalg import all_finite, mtv_to, mv_to
from ._linalg import jit_kernel as _jit
from .law import law_kernel
from .momentum import tree_geometry_to

__all__ = ["closed_loop_to", "coriolis_to"]


@_jit
def coriolis_to(out, dM, v):
    """out = C(q, q̇) q̇ (n,) from ∂M/∂q (n, n, n), ``dM[k]`` = ∂M/∂qₖ, and q̇ = ``v``: the
    Christoffel symbols of the first kind, out = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q (module docstring)."""
    n = v.shape[0]
    out[:] = 0.0
    for k in range(n):
        vk = v[k]
        for i in range(n):
            Mv = 0.0
            quad = 0.0
            for j in range(n):
                Mv += dM[k, i, j] * v[j]
                quad += dM[i, k, j] * v[j]
            out[i] += vk * (Mv - 0.5 * quad)


@_jit
def closed_loop_to(
    q, v, x_p, delta, links, parents, prismatic, ancestor, gravity, armature, P, C, Qd, ref, t,
    phi, alpha, undamped, unit_input, G0, singular_ratio, M, dM, H, grad_V, lam, U, F, X, s,
    y_dot,
):  # fmt: skip
    """ẏ = [q̇, q̈, ẋ_p] into ``y_dot`` (3n,) at (t, q, q̇ = ``v``, x_p), with the terms and
    the geometry written into the caller's arrays as :func:`.momentum.tree_geometry_to` writes
    them (the tree's arrays, ``armature`` and ``P`` are its arguments). The law's inputs are
    :func:`.law.law_kernel`'s (``C`` = [D0, G0⁻¹, K_p, K_d], the reference as rows ``Qd`` or a
    sinusoid's parameters ``ref``), the plant's τ = G0 u − D0 q̇ − δ (``G0`` (n, n); the
    flags ``unit_input`` and ``undamped`` skip G0 and D0). Returns whether M is finite and
    positive definite (λ_min > ``singular_ratio`` λ_max) and ẏ finite (when M is not finite,
    nothing but M is written)."""
    n = q.shape[0]
    if not tree_geometry_to(
        q, links, parents, prismatic, ancestor, gravity, armature, P, M, dM, H, grad_V, lam, U,
        F, X, s,
    ):  # fmt: skip
        return False
    if not (math.isfinite(lam[n - 1]) and lam[0] > singular_ratio * lam[n - 1]):
        return False
    out = law_kernel(X, F, C, q, x_p, Qd, ref, t, grad_V, phi, alpha, undamped, unit_input)
    V = np.empty((3, n))
    tau, c, w = V[0], V[1], V[2]
    if unit_input:
        tau[:] = out[0]
    else:
        mv_to(tau, G0, out[0])
    if not undamped:
        mv_to(c, C[0], v)
        for a in range(n):
            tau[a] -= c[a]
    coriolis_to(c, dM, v)
    for a in range(n):
        tau[a] -= delta[a] + c[a] + grad_V[a]
    mv_to(w, F[0], tau)  # q̈ = U diag(1/λ) Uᵀ (τ − C q̇ − ∇V)
    for a in range(n):
        w[a] /= lam[a]
    mtv_to(c, F[0], w)
    for a in range(n):
        y_dot[a] = v[a]
        y_dot[n + a] = c[a]
        y_dot[2 * n + a] = out[2, a]
    return all_finite(y_dot.reshape(1, y_dot.shape[0]))
