"""The reference interface: a trajectory q_d(t) with q̇_d(t) and q̈_d(t) (eq 7: twice
differentiable), and the check of a reference against a model's joint limits.

Every trajectory maps a time t in s to ``(q_d, qd_dot, qd_ddot)``, three arrays of
shape (n,) (rad, rad/s, rad/s² for revolute joints). The kinds live in their own modules
(:mod:`.paper`, :mod:`.sinusoid`, :mod:`.quintic`, :mod:`.spline`, :mod:`.callable`).
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..exceptions import TrajectoryLimitWarning
from ..models.base import RobotModel

__all__ = ["Trajectory", "TrajectorySample", "check_joint_limits"]

TrajectorySample = tuple[Vector, Vector, Vector]


class Trajectory(ABC):
    """A twice-differentiable reference q_d(t) ∈ ℝⁿ."""

    #: Dimension n.
    n: int

    @abstractmethod
    def evaluate(self, t: float) -> TrajectorySample:
        """(q_d(t), q̇_d(t), q̈_d(t)), each of shape (n,)."""

    def __call__(self, t: float) -> TrajectorySample:
        return self.evaluate(t)

    def evaluate_stacked(self, *times: float) -> np.ndarray:
        """:meth:`evaluate` at each time, stacked as the rows of one array of shape (3k, n)
        for k times: q_d(t1), q̇_d(t1), q̈_d(t1), q_d(t2), … (what the compiled law and the
        sampled step take, which needs the sample and the middle of the hold period;
        subclasses may share the work)."""
        return np.array([x for t in times for x in self.evaluate(t)], dtype=np.float64)

    def positions(self, t: ArrayLike) -> np.ndarray:
        """q_d at each time of ``t``, shape (len(t), n)."""
        return np.array([self.evaluate(float(s))[0] for s in np.atleast_1d(t)])


def check_joint_limits(
    traj: Trajectory, model: RobotModel, t0: float, t1: float, samples: int = 500
) -> list[tuple[str, float]]:
    """Warn (:class:`TrajectoryLimitWarning`) where q_d leaves the model's joint limits.

    Returns the (joint name, first time) pairs found on ``samples`` uniform times in [t0, t1].
    """
    found: dict[str, float] = {}
    for t in np.linspace(t0, t1, samples):
        for name in model.joints_outside_limits(traj.evaluate(float(t))[0]):
            found.setdefault(name, float(t))
    for name, t in found.items():
        warnings.warn(
            f"the reference leaves the position limits of joint {name!r} at t = {t:.3f} s",
            TrajectoryLimitWarning,
            stacklevel=2,
        )
    return list(found.items())
