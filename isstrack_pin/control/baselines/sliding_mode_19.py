"""Ref. [19] (Rascón, Rosas, Hernandez-Fuentes & Rodriguez 2020): robust sliding-mode tracking,
as the paper's authors implemented it for the comparison:

    τ = ∇V(q) + M(q)q̈_d + C(q, q̇_d)q̇_d − K₁ sign(q̃) − K₂q̃

(no D0q̇_d term and no filter state). The law has no damping of its own: on the 2-link arm
the joints' friction D0 makes q̃ decay, while the relay K₁ sign(q̃) switches ever faster as
q̃ shrinks (chattering). On an arm without joint damping (UR5's URDF, Panda's 0.003) the
closed loop is nearly conservative and q̃ does not converge.

The right-hand side is discontinuous at q̃ᵢ = 0; ``isstrack_pin.studies.comparison`` integrates it
with a
fixed-step method (see there).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import Vector
from ...models.base import RobotModel
from ...trajectories import Trajectory
from .base import BaselineController

__all__ = ["PAPER_GAINS_19", "SlidingModeController"]

#: The gains of the paper's comparison (its authors' code) for the 2-link arm.
PAPER_GAINS_19: dict[str, Any] = {"K1": 10.0, "K2": 10.0}


class SlidingModeController(BaselineController):
    """Ref. [19] for any model and any n (no internal state).

    Args:
        model, trajectory, q_ref: see :class:`BaselineController`.
        K1: relay amplitude (N·m), K2: stiffness (N·m/rad); scalar, per-joint vector or SPD
            matrix. Default 4 s⁻² × M(q_ref) each (≈ the paper's 10 at the 2-link arm's
            mean joint inertia 2.5 kg·m²).
    """

    name = "sliding-mode-19"
    citation = "[19]"
    label = "sliding mode [19]"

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
        self.n_states = 0
        self.K1 = self._gain(K1, 4.0, "K1")
        self.K2 = self._gain(K2, 4.0, "K2")

    def law(
        self, q: Vector, q_tilde: Vector, qd_dot: Vector, qd_ddot: Vector, x_c: Vector
    ) -> tuple[Vector, Vector]:
        tau = (
            self.feedforward(q, qd_dot, qd_ddot, damping=False)
            - self.K1 @ np.sign(q_tilde)
            - self.K2 @ q_tilde
        )
        return tau, np.zeros(0)
