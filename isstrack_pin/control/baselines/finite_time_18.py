"""Ref. [18] (Cruz-Zavala, Nuño & Moreno 2023): finite-time tracking with bounded torques.

    ν = x + Bq̃,  ẋ = −A⌈ν⌋^{1/r₁},  x(t₀) = 0,
    τ = ∇V(q) + M(q)q̈_d + C(q, q̇_d)q̇_d + D0(q)q̇_d − P⌈q̃⌋^{(2−r₁)/r₁} − D⌈ν⌋^{(2−r₁)/r₁},

with ⌈x⌋^a = sign(x)|x|^a element-wise, saturated at δ^a sign(x) for |x| ≥ δ.

The right-hand side is continuous but not Lipschitz at q̃ = 0 and ν = 0 (exponents 2/3 and
1/3 for r₁ = 1.5): solutions are unique forward in time only by the homogeneity argument of
[18], and an integrator's steps near convergence are governed by the error tolerance
(``isstrack_pin.studies.comparison`` reports how the final error depends on it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import Vector, as_positive
from ...exceptions import ControllerError
from ...models.base import RobotModel
from ...trajectories import Trajectory
from .base import BaselineController

__all__ = ["PAPER_GAINS_18", "FiniteTimeController", "signed_power"]

#: The gains of the paper's comparison (its authors' code) for the 2-link arm.
PAPER_GAINS_18: dict[str, Any] = {
    "P": (7.0, 4.0),
    "D": (4.0, 2.0),
    "A": 7.0,
    "B": 1.0,
    "r1": 1.5,
    "delta": 100.0,
}


def signed_power(x: ArrayLike, a: float, delta: float = np.inf) -> Vector:
    """⌈x⌋^a = sign(x)|x|^a element-wise, saturated at δ^a sign(x) where |x| ≥ δ."""
    x = np.asarray(x, dtype=np.float64)
    return np.sign(x) * np.minimum(np.abs(x), delta) ** a


class FiniteTimeController(BaselineController):
    """Ref. [18] for any model and any n.

    Args:
        model, trajectory, q_ref: see :class:`BaselineController`.
        P, D: torque gains (N·m/rad^{1/3}), scalar, per-joint vector or SPD matrix. Default
            1.5 and 5 s⁻² × M(q_ref).
        A: filter gain, default 6; B: default 1 (the paper's I). For exponents → 1 the law
            becomes the dirty-derivative PD s³ + As² + (P + DB)s + AP per unit inertia; the
            defaults round that loop's triple pole at −2 s⁻¹ (A = 6, P = 4/3, DB = 16/3). The
            paper's P = diag(7, 4), D = diag(4, 2), A = 7 rely on the 2-link arm's joint
            friction: on a Panda (damping 0.003) they leave ‖q̃(5 s)‖ ≈ 0.3 rad, the
            defaults reach 4·10⁻⁹ rad.
        r1: the homogeneity degree r₁ ∈ (1, 2), default 1.5.
        delta: saturation level δ of ⌈·⌋ (rad), default 100 (the paper's: never reached).
    """

    name = "finite-time-18"
    citation = "[18]"
    label = "finite time [18]"

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory | Any,
        *,
        P: ArrayLike | None = None,
        D: ArrayLike | None = None,
        A: ArrayLike = 6.0,
        B: ArrayLike = 1.0,
        r1: float = 1.5,
        delta: float = 100.0,
        q_ref: ArrayLike | None = None,
    ) -> None:
        super().__init__(model, trajectory, q_ref)
        self.n_states = self.nv
        self.P = self._gain(P, 1.5, "P")
        self.D = self._gain(D, 5.0, "D")
        self.A = self._gain(A, 0.0, "A")
        self.B = self._gain(B, 0.0, "B")
        r1 = float(r1)
        if not 1.0 < r1 < 2.0:
            raise ControllerError(f"r1 must lie in (1, 2), got {r1!r}")
        self.r1 = r1
        self.delta = as_positive(delta, "delta", ControllerError)

    def law(
        self, q: Vector, q_tilde: Vector, qd_dot: Vector, qd_ddot: Vector, x_c: Vector
    ) -> tuple[Vector, Vector]:
        a = (2.0 - self.r1) / self.r1
        nu = x_c + self.B @ q_tilde
        tau = (
            self.feedforward(q, qd_dot, qd_ddot)
            - self.P @ signed_power(q_tilde, a, self.delta)
            - self.D @ signed_power(nu, a, self.delta)
        )
        return tau, -self.A @ signed_power(nu, 1.0 / self.r1, self.delta)
