"""The momentum geometry at a predicted configuration q + δq to first order about a sample.

The sampled-data step (:mod:`isstrack_pin.control.sampled_step`) computes the torque for the
middle of the coming hold period at the observer's prediction q + (h/2)T p̂; with
``geometry_prediction="expand"`` the geometry there comes from the sample's own, so that a step
costs one model evaluation. The compiled twin is
:func:`isstrack_pin.kernels.prediction.predicted_to`.
"""

from __future__ import annotations

import numpy as np

from .._validation import Matrix, Vector
from ..models.base import ModelTerms
from .momentum import MomentumGeometry

__all__ = ["GEOMETRY_PREDICTIONS", "predicted_geometry"]

#: ``geometry_prediction`` choices: first-order expansion about the sample (one model
#: evaluation per step), the model evaluated at the predicted configuration (two), or the
#: sample's geometry reused (no prediction of the geometry).
GEOMETRY_PREDICTIONS = ("expand", "exact", "sample")


def predicted_geometry(
    g: MomentumGeometry, dq: Vector, grad_V_jac: Matrix, dT_inv: np.ndarray | None = None
) -> MomentumGeometry:
    """The momentum geometry at q + δq to first order in δq, from the one at q.

    T⁻¹(q + δq) ≈ T⁻¹ + N, N = Σᵢ δqᵢ ∂T⁻¹/∂qᵢ; T(q + δq) ≈ T − T N T (since
    ∂T/∂qᵢ = −T (∂T⁻¹/∂qᵢ) T); ∇V(q + δq) ≈ ∇V + (∂∇V/∂q) δq; D = T D0 T and G = T G0 with
    the predicted T. ∂T⁻¹/∂q is ``dT_inv`` if given (the step extrapolates it linearly from
    the previous sample, as second derivatives of M are not at hand), else kept from q; M,
    D0, G0, the eigenvalues and the basis U are kept from q (constant D0, G0 for URDF
    models). Errors are O(‖δq‖²); with δq = (h/2)q̇̂ they are O(h²). Shapes: δq (n,),
    ∂∇V/∂q (n, n), ``dT_inv`` (n, n, n).
    """
    N = g.N(dq)
    T_inv = g.T_inv + N
    T = g.T - g.T.dot(N).dot(g.T)
    tm = g.terms  # M, ∂M/∂q, G0, D0 kept (a constructor call: a third of dataclasses.replace)
    terms = ModelTerms(
        q=tm.q + dq, M=tm.M, dM=tm.dM, grad_V=tm.grad_V + grad_V_jac.dot(dq), G0=tm.G0,
        D0=tm.D0, G0_inv=tm.G0_inv, grad_V_jac=None,
    )  # fmt: skip
    return MomentumGeometry(
        terms, T, T_inv, g.dT_inv if dT_inv is None else dT_inv, g.eigenvalues, g.U, None, g.Ut
    )
