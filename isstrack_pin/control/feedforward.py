"""The model-based feed-forward: the force M(q)a + C(q, v)v + ∇V(q) + D0(q)v that produces the
acceleration a at (q, v), from the model's inverse dynamics (Pinocchio's RNEA for URDF robots),
and the nominal input u_d of eq (57) built on it."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..models.base import RobotModel
from ..trajectories import Trajectory

__all__ = ["feedforward_force", "nominal_input"]


def feedforward_force(
    model: RobotModel, q: Vector, v: Vector, a: Vector, damping: bool = True
) -> Vector:
    """M(q)a + C(q, v)v + ∇V(q) (+ D0(q)v with ``damping``), shape (n,), N·m or N.

    The model's inverse dynamics at (q, v, a), which equals that sum for any Coriolis
    factorisation, since only C(q, v)v enters. ``q``, ``v``, ``a`` are finite vectors of
    shape (n,), validated by the caller (a simulator's measured q, a trajectory's samples)."""
    q, v, a = (np.asarray(x, dtype=np.float64) for x in (q, v, a))
    tau = model._inverse_dynamics(q, v, a)
    if damping:
        constant = model.constant_input_and_damping()
        tau = tau + (model.damping_matrix(q) if constant is None else constant[1]) @ v
    return tau


def nominal_input(model: RobotModel, trajectory: Trajectory, t: ArrayLike) -> np.ndarray:
    """u_d of eq (57) along q_d: G0⁻¹(q_d)[M q̈_d + C q̇_d + D0 q̇_d + ∇V(q_d)], shape (N, n):
    the input that makes q_d(t) a solution of (1) without disturbance
    (:func:`feedforward_force` at (q_d, q̇_d, q̈_d))."""
    constant = model.constant_input_and_damping()
    times = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if constant is not None:  # the inverse dynamics of all samples at once (batched where it can)
        n = model.nv
        samples = [trajectory.evaluate(s) for s in times]  # validated once by the trajectory
        Qd, Vd, Ad = (
            np.array([smp[i] for smp in samples]).reshape(times.size, n) for i in range(3)
        )
        tau = model._inverse_dynamics_rows(Qd, Vd, Ad) + Vd @ constant[1].T
        return np.linalg.solve(constant[0], tau.T).T
    rows = []
    for s in times:
        qd, qd_dot, qd_ddot = trajectory.evaluate(s)  # validated once by the trajectory
        tau = feedforward_force(model, qd, qd_dot, qd_ddot)
        rows.append(np.linalg.solve(model.input_matrix(qd), tau))
    return np.array(rows).reshape(times.size, model.nv)
