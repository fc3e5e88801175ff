"""The velocity oracle: computed-torque PD *given the plant's true velocity* (not a
position-only controller; the comparison's yardstick for what measuring only q costs).

    τ = M(q)(q̈_d − K_v(q̇ − q̇_d) − K_p q̃) + C(q, q̇)q̇ + D0(q)q̇ + ∇V(q)

With an exact model the error obeys q̃̈ + K_v q̃̇ + K_p q̃ = 0 for any arm, so the defaults
are acceleration-level and need no scaling: K_p = 100 s⁻², K_v = 20 s⁻¹ (a double pole at
−10 s⁻¹).

The simulators pass q̇ only on the explicit opt-in ``oracle_velocity=True``
(:func:`~isstrack_pin.simulation.continuous.simulate`,
:func:`~isstrack_pin.simulation.sample_and_hold.simulate_sampled`),
which calls :meth:`observe_true_velocity` before every evaluation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import Vector, as_vector
from ...exceptions import ControllerError
from ...models.base import RobotModel
from ...trajectories import Trajectory
from .base import BaselineController

__all__ = ["VelocityOracleController"]


class VelocityOracleController(BaselineController):
    """Computed-torque PD with the true velocity (``uses_true_velocity = True``).

    Args:
        model, trajectory: see :class:`BaselineController`.
        K_p: 1/s², K_v: 1/s; scalar, per-joint vector or SPD matrix.
    """

    name = "oracle-velocity"
    citation = ""
    label = "oracle (uses true velocity)"
    uses_true_velocity = True

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory | Any,
        *,
        K_p: ArrayLike = 100.0,
        K_v: ArrayLike = 20.0,
    ) -> None:
        super().__init__(model, trajectory)
        self.n_states = 0
        self.K_p = self._gain(K_p, 0.0, "K_p")
        self.K_v = self._gain(K_v, 0.0, "K_v")
        self._v: Vector | None = None

    def reset(self, t0: float, q0: ArrayLike, *, x0: ArrayLike | None = None) -> Vector:
        """Forget the last velocity (a new run must pass its own before the first evaluation)."""
        self._v = None
        return super().reset(t0, q0, x0=x0)

    def observe_true_velocity(self, v: ArrayLike) -> None:
        """Receive the plant's velocity q̇ (shape (n,)) for the next evaluation."""
        self._v = as_vector(v, self.nv, "v", ControllerError)

    def law(
        self, q: Vector, q_tilde: Vector, qd_dot: Vector, qd_ddot: Vector, x_c: Vector
    ) -> tuple[Vector, Vector]:
        if self._v is None:
            raise ControllerError(
                "the velocity oracle has no velocity: simulate it with oracle_velocity=True"
            )
        v = self._v
        a = qd_ddot - self.K_v @ (v - qd_dot) - self.K_p @ q_tilde
        tau = self.feedforward(q, v, a)  # computed torque: (1)'s left side + D0 q̇ at (q, q̇, a)
        return tau, np.zeros(0)
