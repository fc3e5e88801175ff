"""Ref. [17] (Rascón & Moreno-Valenzuela 2020): a filtered quantity in place of the velocity.

    z₁ = q̃,  ż₃ = −K₁z₁ − K₂z₃,  z₃(t₀) = 0,
    τ = ∇V(q) + M(q)q̈_d + C(q, q̇_d)q̇_d + D0(q)q̇_d − K₁z₁ − z₃.

Per joint (unit inertia, no damping) the loop is s³ + K₂s² + k₁s + k₁(K₂ − 1) with
k₁ = K₁/m: the fixed unit coefficient of z₃ limits its decay rate to at most 0.5 s⁻¹
(approached as K₂ → 1.53, k₁ → ∞), whatever the gains. The paper's K₁ = 50, K₂ = 10 give
the 2-link arm a decay rate of about 0.09 s⁻¹ before the plant's own damping.
"""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike

from ..._validation import Vector
from ...models.base import RobotModel
from ...trajectories import Trajectory
from .base import BaselineController

__all__ = ["PAPER_GAINS_17", "FilteredQuantityController"]

#: The gains of the paper's comparison (its authors' code) for the 2-link arm.
PAPER_GAINS_17: dict[str, Any] = {"K1": 50.0, "K2": 10.0}


class FilteredQuantityController(BaselineController):
    """Ref. [17] for any model and any n.

    Args:
        model, trajectory, q_ref: see :class:`BaselineController`.
        K1: N·m/rad, scalar, per-joint vector or SPD matrix. Default 20 s⁻² × M(q_ref)
            (on the 2-link arm ≈ the paper's 50 on the heavier joint; ω ≈ 4.5 rad/s per joint).
        K2: filter rate in 1/s. Default 1.5 (near the best decay rate the structure allows,
            see the module docstring; the paper's 10 leaves an arm without joint friction
            almost undamped).
    """

    name = "filtered-17"
    citation = "[17]"
    label = "filtered quantity [17]"

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory | Any,
        *,
        K1: ArrayLike | None = None,
        K2: ArrayLike | None = None,
        q_ref: ArrayLike | None = None,
    ) -> None:
        super().__init__(model, trajectory, q_ref)
        self.n_states = self.nv
        self.K1 = self._gain(K1, 20.0, "K1")
        self.K2 = self._gain(1.5 if K2 is None else K2, 0.0, "K2")

    def law(
        self, q: Vector, q_tilde: Vector, qd_dot: Vector, qd_ddot: Vector, x_c: Vector
    ) -> tuple[Vector, Vector]:
        z1, z3 = q_tilde, x_c
        tau = self.feedforward(q, qd_dot, qd_ddot) - self.K1 @ z1 - z3
        return tau, -self.K1 @ z1 - self.K2 @ z3
