"""Ref. [11] (Loría 2016): PD tracking with a dirty derivative, "observers are unnecessary":

    q̇_c = −a(q_c + bq̃),  q_c(t₀) = 0,
    τ = −k_p q̃ − k_d(q_c + bq̃) + M(q)q̈_d + C(q, q̇_d)q̇_d + ∇V(q)

(no D0q̇_d term, as the paper's authors wrote it). ϑ = q_c + bq̃ is b s/(s + a) q̃, a
derivative filtered at a rad/s. Per joint (unit inertia, no damping) the loop is
s³ + as² + (k_p + bk_d)s + ak_p; the defaults put its three poles at −4 s⁻¹ (with poles at
−2 s⁻¹ a Panda started 0.2 rad off still has ‖q̃(5 s)‖ ≈ 0.19 rad, at −4 s⁻¹ 0.012 rad:
the unfiltered start q_c(t₀) = 0 kicks the wrist through the coupling).
"""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike

from ..._validation import Vector
from ...models.base import RobotModel
from ...trajectories import Trajectory
from .base import BaselineController

__all__ = ["PAPER_GAINS_11", "DirtyDerivativeController"]

#: The gains of the paper's comparison (its authors' code) for the 2-link arm.
PAPER_GAINS_11: dict[str, Any] = {"a": 1.5, "b": 2.0, "k_p": 1.0, "k_d": 16.0}

_LAMBDA = 4.0  # the default triple pole −λ (1/s)


class DirtyDerivativeController(BaselineController):
    """Ref. [11] for any model and any n.

    Args:
        model, trajectory, q_ref: see :class:`BaselineController`.
        a: filter rate (1/s), default 3λ = 12; b: derivative gain, default 2 (the paper's).
        k_p: N·m/rad, default λ²/3 s⁻² × M(q_ref); k_d: N·m/rad, default
            (8λ²/3)/b s⁻² × M(q_ref) — a triple pole at −λ = −4 s⁻¹ per joint.
    """

    name = "dirty-derivative-11"
    citation = "[11]"
    label = "dirty derivative [11]"

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory | Any,
        *,
        a: ArrayLike | None = None,
        b: ArrayLike = 2.0,
        k_p: ArrayLike | None = None,
        k_d: ArrayLike | None = None,
        q_ref: ArrayLike | None = None,
    ) -> None:
        super().__init__(model, trajectory, q_ref)
        self.n_states = self.nv
        lam = _LAMBDA
        self.a = self._gain(3.0 * lam if a is None else a, 0.0, "a")
        self.b = self._gain(b, 0.0, "b")
        b_mean = float(self.b.trace()) / self.nv
        self.k_p = self._gain(k_p, lam**2 / 3.0, "k_p")
        self.k_d = self._gain(k_d, 8.0 * lam**2 / 3.0 / b_mean, "k_d")

    def law(
        self, q: Vector, q_tilde: Vector, qd_dot: Vector, qd_ddot: Vector, x_c: Vector
    ) -> tuple[Vector, Vector]:
        theta = x_c + self.b @ q_tilde  # the dirty derivative ϑ = q_c + bq̃
        tau = (
            -self.k_p @ q_tilde
            - self.k_d @ theta
            + self.feedforward(q, qd_dot, qd_ddot, damping=False)
        )
        return tau, -self.a @ theta
