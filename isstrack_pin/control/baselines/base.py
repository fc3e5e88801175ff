"""What every baseline of the comparison study (section 5.4) shares: the reference, the
model-based feed-forward of eq (55) along it, gain parsing and the inertia-scaled defaults.

Notation (eq 55): M(q)q̈ + C(q, q̇)q̇ + D0(q)q̇ + ∇V(q) = G0(q)u − δ; q̃ = q − q_d is the
tracking error, τ = G0(q)u the generalised force a law computes, u = G0⁻¹τ.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import Matrix, Vector, as_spd_gain, as_vector
from ...exceptions import ControllerError
from ...models.base import RobotModel
from ...trajectories import Trajectory, as_trajectory
from ..feedforward import feedforward_force
from ..interface import PositionFeedbackController

__all__ = ["BaselineController", "gain", "inertia_scale"]


def gain(value: ArrayLike, n: int, name: str) -> Matrix:
    """A gain given as a scalar (times I), per-joint vector (diagonal) or SPD matrix: (n, n)."""
    return as_spd_gain(value, n, name, ControllerError)


def inertia_scale(model: RobotModel, q_ref: ArrayLike) -> Matrix:
    """M(q_ref), shape (n, n) (kg·m² or kg): the scale of the baselines' default gains.

    The default torque-level gains are an acceleration-level gain k (1/s², chosen once per law)
    times M(q_ref), so that near q_ref the error dynamics M q̃̈ = −k M q̃ + … are the same
    decoupled unit-inertia loop on every joint of any arm. The paper's gains are for the
    2-link arm (M eigenvalues 0.4 and 4.6 kg·m²); a Panda's M spans 0.0065 to 3.5 kg·m²
    (wrist to shoulder), so no scalar gain suits all its joints.
    """
    return model.mass_matrix(model.check_configuration(q_ref, "q_ref")).copy()


class BaselineController(PositionFeedbackController):
    """A position-feedback tracking law τ(t, q, x_c) with a filter state x_c (subclasses).

    Subclasses set :attr:`name` (the study's name), :attr:`citation` (the paper's reference
    number, e.g. ``"[17]"``), :attr:`label` (the legend's), :attr:`n_states` and implement
    :meth:`law`; :mod:`isstrack_pin.control.registry` enters them in the study.

    Args:
        model: the controller's model (M, C, D0, ∇V, G0 of eq 55).
        trajectory: the reference q_d(t) (a :class:`Trajectory` or a callable of t).
        q_ref: configuration where the inertia-scaled default gains are computed
            (default q_d(0)).
    """

    name: ClassVar[str] = ""
    citation: ClassVar[str] = ""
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
        self._inertia: Matrix | None = None

    @property
    def inertia(self) -> Matrix:
        """:func:`inertia_scale` at :attr:`q_ref` (computed once)."""
        if self._inertia is None:
            self._inertia = inertia_scale(self.model, self.q_ref)
        return self._inertia

    def _gain(self, value: ArrayLike | None, per_inertia: float, name: str) -> Matrix:
        """``value`` as a gain, or the default ``per_inertia`` × M(q_ref)."""
        if value is None:
            return gain(per_inertia * self.inertia, self.nv, name)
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
        """∇V(q) + M(q)q̈_d + C(q, q̇_d)q̇_d (+ D0(q)q̇_d), shape (n,): the model-based
        feed-forward of (55), :func:`~isstrack_pin.control.feedforward.feedforward_force` at
        (q, q̇_d, q̈_d)."""
        return feedforward_force(self.model, q, qd_dot, qd_ddot, damping)
