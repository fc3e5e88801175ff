"""What every baseline of the comparison study (section 5.4) shares: the reference, the
model-based feed-forward of eq (55) along it, gain parsing and the inertia-scaled defaults.

Notation (eq 55): M(q)q̈ + C(q, q̇)q̇ + D0(q)q̇ + ∇V(q) = G0(q)u − δ; q̃ = q − q_d is the
tracking error, τ = G0(q)u the generalised force a law computes, u = G0⁻¹τ.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Matrix, Vector, as_spd_gain, as_vector
from ..exceptions import ControllerError
from ..interface import PositionFeedbackController
from ..models.base import RobotModel
from ..trajectories import Trajectory, as_trajectory

__all__ = ["BaselineController", "gain", "joint_inertias"]


def gain(value: ArrayLike, n: int, name: str) -> Matrix:
    """A gain given as a scalar (times I), per-joint vector (diagonal) or SPD matrix: (n, n)."""
    return as_spd_gain(value, n, name, ControllerError)


def joint_inertias(model: RobotModel, q_ref: ArrayLike) -> Vector:
    """The diagonal of M(q_ref), shape (n,) (kg·m² or kg): each joint's own inertia.

    The baselines' default torque-level gains are an acceleration-level gain (1/s², chosen once)
    times these, so that every joint of any arm gets the same closed-loop bandwidth — the
    paper's gains are for the 2-link arm (inertias 4 and 1 kg·m²), while a Panda's wrist has
    M₇₇ ≈ 0.007 kg·m² and its shoulder ≈ 2.8 kg·m²: one scalar gain cannot suit both.
    """
    return np.diag(model.mass_matrix(model.check_configuration(q_ref, "q_ref"))).copy()


class BaselineController(PositionFeedbackController):
    """A position-feedback tracking law τ(t, q, x_c) with a filter state x_c (subclasses).

    Subclasses set :attr:`name` (the study's name), :attr:`reference` (the paper's reference
    number, e.g. ``"[17]"``), :attr:`n_states` and implement :meth:`law`.

    Args:
        model: the controller's model (M, C, D0, ∇V, G0 of eq 55).
        trajectory: the reference q_d(t) (a :class:`Trajectory` or a callable of t).
        q_ref: configuration where the inertia-scaled default gains are computed
            (default q_d(0)).
    """

    name: ClassVar[str] = ""
    reference: ClassVar[str] = ""
    label: ClassVar[str] = ""

    def __init__(
        self, model: RobotModel, trajectory: Trajectory | Any, q_ref: ArrayLike | None = None
    ) -> None:
        self.model = model
        self.nv = model.nv
        self.trajectory = as_trajectory(trajectory, model.nv)
        self.q_ref = (
            self.trajectory.evaluate(0.0)[0]
            if q_ref is None
            else model.check_configuration(q_ref, "q_ref")
        )
        self._inertia: Vector | None = None

    @property
    def inertias(self) -> Vector:
        """:func:`joint_inertias` at :attr:`q_ref` (computed once)."""
        if self._inertia is None:
            self._inertia = joint_inertias(self.model, self.q_ref)
        return self._inertia

    def _gain(self, value: ArrayLike | None, per_inertia: float, name: str) -> Matrix:
        """``value`` as a gain, or the default ``per_inertia`` × diag(M(q_ref))."""
        if value is None:
            return np.diag(per_inertia * self.inertias)
        return gain(value, self.nv, name)

    # -- PositionFeedbackController ---------------------------------------------------------
    def reset(self, t0: float, q0: ArrayLike, *, x0: ArrayLike | None = None) -> Vector:
        """x_c(t0) = 0 (every baseline's filter starts at rest), or ``x0``."""
        q0 = self.model.check_configuration(q0, "q0")
        x = np.zeros(self.n_states) if x0 is None else as_vector(x0, self.n_states, "x0")
        return self._begin_sampled(t0, q0, x)

    def evaluate(self, t: float, q: Vector, x_c: Vector) -> tuple[Vector, Vector]:
        qd, qd_dot, qd_ddot = self.trajectory.evaluate(t)
        tau, xc_dot = self.law(q, q - qd, qd_dot, qd_ddot, x_c)
        return np.linalg.solve(self.model.input_matrix(q), tau), xc_dot

    def diagnostics(self, t: float, q: Vector, x_c: Vector) -> dict[str, Any]:
        return {"u": self.evaluate(t, q, x_c)[0], "q_d": self.trajectory.evaluate(t)[0]}

    # -- the law ------------------------------------------------------------------------------
    def law(
        self, q: Vector, q_tilde: Vector, qd_dot: Vector, qd_ddot: Vector, x_c: Vector
    ) -> tuple[Vector, Vector]:
        """(τ, ẋ_c) at measured q with q̃ = q − q_d; shapes (n,), (n_states,)."""
        raise NotImplementedError

    def feedforward(
        self, q: Vector, qd_dot: Vector, qd_ddot: Vector, damping: bool = True
    ) -> Vector:
        """∇V(q) + M(q)q̈_d + C(q, q̇_d)q̇_d (+ D0(q)q̇_d), shape (n,).

        Computed as the model's inverse dynamics at (q, q̇_d, q̈_d) — Pinocchio's RNEA for URDF
        robots — which equals that sum for any Coriolis factorisation, since only C(q, q̇_d)q̇_d
        enters.
        """
        tau = self.model.inverse_dynamics(q, qd_dot, qd_ddot)
        if damping:
            tau = tau + self.model.damping_matrix(q) @ qd_dot
        return tau
