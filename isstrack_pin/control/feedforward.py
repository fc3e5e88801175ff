"""The nominal input u_d of eq (57): the input that makes q_d(t) a solution of (1) without
disturbance, G0⁻¹(q_d)[M q̈_d + C q̇_d + D0 q̇_d + ∇V(q_d)], from the model's inverse dynamics."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..models.base import RobotModel
from ..trajectories.base import Trajectory

__all__ = ["nominal_input"]


def nominal_input(model: RobotModel, trajectory: Trajectory, t: ArrayLike) -> np.ndarray:
    """u_d of eq (57) along q_d: G0⁻¹(q_d)[M q̈_d + C q̇_d + D0 q̇_d + ∇V(q_d)], shape (N, n)."""
    constant = model.constant_input_and_damping()
    times = np.atleast_1d(np.asarray(t, dtype=np.float64))
    rows = []
    for s in times:
        qd, qd_dot, qd_ddot = (np.asarray(x, dtype=np.float64) for x in trajectory.evaluate(s))
        if constant is None:
            tau = model.inverse_dynamics(qd, qd_dot, qd_ddot) + model.damping_matrix(qd) @ qd_dot
            rows.append(np.linalg.solve(model.input_matrix(qd), tau))
        else:  # validated once by the trajectory; the unchecked inverse dynamics
            rows.append(model._inverse_dynamics(qd, qd_dot, qd_ddot) + constant[1] @ qd_dot)
    out = np.array(rows).reshape(times.size, model.nv)
    return out if constant is None else np.linalg.solve(constant[0], out.T).T
