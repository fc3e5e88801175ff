"""A rest-to-rest quintic (minimum-jerk) move between two configurations."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_positive, as_vector
from ..exceptions import TrajectoryError
from .base import Trajectory, TrajectorySample

__all__ = ["QuinticTrajectory"]


class QuinticTrajectory(Trajectory):
    """Rest-to-rest quintic (minimum-jerk) move from ``q_start`` at ``t0`` to ``q_goal`` at ``t1``.

    Velocity and acceleration vanish at both ends; the trajectory holds its end points
    outside [t0, t1], so it is C² everywhere.
    """

    def __init__(self, q_start: ArrayLike, q_goal: ArrayLike, t0: float = 0.0, t1: float = 2.0):
        q_start = np.atleast_1d(np.asarray(q_start, dtype=np.float64))
        self.n = q_start.shape[0]
        self.q_start = as_vector(q_start, self.n, "q_start", TrajectoryError)
        self.q_goal = as_vector(q_goal, self.n, "q_goal", TrajectoryError)
        self.t0 = float(t0)
        self.duration = as_positive(float(t1) - self.t0, "t1 - t0", TrajectoryError)

    def evaluate(self, t: float) -> TrajectorySample:
        T = self.duration
        s = min(max((t - self.t0) / T, 0.0), 1.0)
        h = 10 * s**3 - 15 * s**4 + 6 * s**5
        dh = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        ddh = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        dq = self.q_goal - self.q_start
        return self.q_start + h * dq, dh * dq, ddh * dq
