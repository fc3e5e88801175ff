"""The reference of the paper's section 5: q_d = [sin t, cos 2t] (eq 54)."""

from __future__ import annotations

import math

import numpy as np

from .base import Trajectory, TrajectorySample

__all__ = ["PaperTrajectory"]


class PaperTrajectory(Trajectory):
    """q_d = [sin t, cos 2t] of eq (54) (absolute link angles of the 2-link arm)."""

    n = 2

    def evaluate(self, t: float) -> TrajectorySample:
        q, qd, qdd = self.evaluate_stacked(t)
        return q, qd, qdd

    def evaluate_stacked(self, *times: float) -> np.ndarray:
        rows = []
        for t in times:
            s, c, s2, c2 = math.sin(t), math.cos(t), math.sin(2 * t), math.cos(2 * t)
            rows += [(s, c2), (c, -2 * s2), (-s, -4 * c2)]
        return np.array(rows)
